"""Offline evaluation: the published thresholds alpha(C), event-level scoring of decoded sequences, and the
search over decoder settings on validation probabilities."""

from __future__ import annotations

import logging

import numpy as np

from edge import scoring, vocabulary
from edge.decoder import DecodedGesture, DecoderConfig, decide_windows, decode_decisions, decode_windows
from edge.shrec import Annotations, Interval

log = logging.getLogger(__name__)
NO = vocabulary.NO_GESTURE_INDEX


def alpha_thresholds(probs: dict, labels: dict) -> np.ndarray:
    """alpha(C): the mean probability the classifier gives to windows it correctly predicts as C (the published
    rule). A class never correctly predicted gets 0.5. Index NO (no gesture) is unused and left at 0."""
    hits: dict[int, list[float]] = {c: [] for c in range(len(vocabulary.CLASSES))}
    for sid, (p, _) in probs.items():
        pred = p.argmax(1)
        for c in range(NO):
            ok = (pred == c) & (labels[sid] == c)
            hits[c].extend(p[ok, c].tolist())
    alpha = np.zeros(len(vocabulary.CLASSES), dtype=np.float32)
    for c in range(NO):
        alpha[c] = float(np.mean(hits[c])) if hits[c] else 0.5
    return alpha


def to_submission(decoded: dict[int, list[DecodedGesture]]) -> Annotations:
    seqs = {sid: tuple(sorted(Interval(g.start, g.end, g.label) for g in gs)) for sid, gs in decoded.items()}
    return Annotations("decoded", seqs)


def reported_frames(decoded: dict[int, list[DecodedGesture]]) -> dict:
    return {(sid, Interval(g.start, g.end, g.label)): g.reported_frame for sid, gs in decoded.items() for g in gs}


def score_decoded(decoded: dict[int, list[DecodedGesture]], truth: dict[int, tuple[Interval, ...]]) -> scoring.Report:
    return scoring.score(to_submission(decoded), Annotations("truth", dict(truth)), reported_frames(decoded))


def objective(rep: scoring.Report, decoded: dict, timed: bool = True) -> float:
    """What decoder tuning maximises: class-mean Jaccard (it already charges misses, mistakes and false alarms),
    less GOAL_WEIGHT per second of reaction past REACTION_GOALS_MS (the reactions of `decoded`, scored as `rep`);
    Jaccard alone where the set is not `timed`."""
    if not timed:
        return rep.jaccard
    r = reaction_ms(rep, decoded)
    over = sum(max(0.0, r[cat][q] - goal) for (cat, q), goal in REACTION_GOALS_MS.items() if r[cat]["n"])
    return rep.jaccard - GOAL_WEIGHT * over / 1000.0


def decode_all(probs: dict, thresholds: np.ndarray, window: int, cfg: DecoderConfig,
               decisions: dict | None = None) -> dict:
    """Every sequence decoded; from `decisions` (decide_all's, for the same thresholds, scale and smoothing) when
    given, which only runs the state machine."""
    if decisions is None:
        return {sid: decode_windows(p, e, thresholds, window, cfg) for sid, (p, e) in probs.items()}
    return {sid: decode_decisions(decisions[sid], e, thresholds, window, cfg) for sid, (_, e) in probs.items()}


def decide_all(probs: dict, thresholds: np.ndarray, cfg: DecoderConfig) -> dict:
    """Every sequence's window decisions (edge.decoder.decide_windows)."""
    return {sid: decide_windows(p, thresholds, cfg) for sid, (p, _) in probs.items()}


# The decoder's search space, in frames (a window count is frames / stride, at least 1), so the same space serves
# every stride. Coordinate ascent from START: each setting in turn takes its best value with the others held, until
# a round changes nothing (at most ROUNDS); every decoding is cached, so a revisit costs nothing.
SPACE = {
    "threshold_scale": [0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1],  # lambda x alpha(C): the plain mean sits on the correct pile-up
    "smoothing": [1, 5, 10, 15, 20],  # frames of causal moving average
    "open.static": [1, 3, 5, 8, 10, 15, 20],
    "open.coarse": [1, 3, 5, 10, 15, 20],
    "open.fine": [1, 3, 5, 10, 15, 20],
    "close": [5, 10, 15, 20, 30, 45, 60],  # a long gesture split in two costs a false positive: merging matters
    "shift.static": [-10, 0, 10, 20, 30],  # a static shape is reported from its window's last frames
    "shift.coarse": [-10, 0, 10, 20],
    "shift.fine": [-10, 0, 10, 20],
    "offset_shift": [-30, -15, -5, 0, 10],  # negative: extend past the last deciding window
    # one gesture's own open count, where its category's does not suit it (0: its category's)
    **{f"open.{g}": [0, 10, 15, 20, 25, 30] for g in vocabulary.GESTURE_NAMES},
}
START = {"threshold_scale": 0.9, "smoothing": 10, "open.static": 10, "open.coarse": 10, "open.fine": 10,
         "close": 15, "shift.static": 0, "shift.coarse": 0, "shift.fine": 0, "offset_shift": 0,
         **{f"open.{g}": 0 for g in vocabulary.GESTURE_NAMES}}
ROUNDS = 4
# Reaction counts too, as the operator's goals: a static gesture reported within 400 ms (median) of its start, a
# dynamic one within 150 ms (median) and 300 ms (p90) of its end. A setting past a goal pays GOAL_WEIGHT Jaccard
# per second it is over (100 ms over: 0.05), so the search gives up accuracy for speed only past the goals.
# The goals are charged on the real validation folds, where they were set and are reported; not on the synthetic
# operators (export.pipeline.operator_set), which join the search for their long non-gesture motion and whose
# 0.2-0.4 s EXPANDs would otherwise hold every fine gesture to a reaction no real fold asks for.
REACTION_GOALS_MS = {("static", "p50"): 400.0, ("dynamic", "p50"): 150.0, ("dynamic", "p90"): 300.0}
GOAL_WEIGHT = 0.5
SEARCH_VERSION = 7  # part of the cached cross-validation's stamp: a changed search is not served from the cache


def decoder_config(v: dict, stride: int) -> DecoderConfig:
    n = lambda frames: max(1, int(round(frames / stride)))  # noqa: E731
    cats = ("static", "coarse", "fine")
    own = {g: n(v[f"open.{g}"]) for g in vocabulary.GESTURE_NAMES if v.get(f"open.{g}")}
    return DecoderConfig(threshold_scale=v["threshold_scale"], smoothing=n(v["smoothing"]), close_windows=n(v["close"]),
                         open_windows={c: n(v[f"open.{c}"]) for c in cats} | own,
                         onset_shift={c: v[f"shift.{c}"] for c in cats}, offset_shift=v["offset_shift"])


def reaction_ms(rep: scoring.Report, decoded: dict[int, list[DecodedGesture]], frame_rate_hz: float = 50.0) -> dict:
    """Reaction of the correct detections, per category: a static gesture from its start to its report, a dynamic
    one (coarse, fine; and both as "dynamic") from its end to its report (negative: reported before it ended)."""
    reported = reported_frames(decoded)
    out: dict[str, list[float]] = {"static": [], "coarse": [], "fine": [], "dynamic": []}
    for m in rep.matches:
        gt, frame = m["truth"], reported.get((m["sequence"], m["prediction"]))
        if frame is None:
            continue
        cat = vocabulary.category(gt.label).value
        ms = (frame - (gt.start if cat == "static" else gt.end)) * 1000.0 / frame_rate_hz
        out[cat].append(ms)
        if cat != "static":
            out["dynamic"].append(ms)
    return {k: {"n": len(v), "p50": float(np.median(v)), "p90": float(np.percentile(v, 90))} if v else {"n": 0}
            for k, v in out.items()}


def tune(prob_sets: list[tuple[dict, dict, np.ndarray]], window: int, stride: int,
         timed: list[bool] | None = None) -> tuple[DecoderConfig, list[dict]]:
    """The decoder settings that maximise the mean objective over several (probs, truth, thresholds) sets (folds)
    of windows at `stride`, by coordinate ascent over SPACE. `timed` says, per set, whether its reactions are charged
    against the goals (default: every set's). Returns the best config and every trial, best first."""
    cache: dict[tuple, dict] = {}
    decisions: dict[tuple, dict] = {}  # (set, scale, smoothing) -> its decisions: most trials change neither
    timed = [True] * len(prob_sets) if timed is None else list(timed)
    if len(timed) != len(prob_sets):
        raise ValueError(f"timed: {len(timed)} flags for {len(prob_sets)} sets")

    def trial(v: dict) -> dict:
        key = tuple(sorted(v.items()))
        if key not in cache:
            cfg = decoder_config(v, stride)
            scores = []
            for k, ((p, truth, thr), t) in enumerate(zip(prob_sets, timed)):
                dk = (k, cfg.threshold_scale, cfg.smoothing)
                if dk not in decisions:
                    if len(decisions) >= 8 * len(prob_sets):  # a sweep of scale or smoothing is over: keep memory flat
                        del decisions[next(iter(decisions))]
                    decisions[dk] = decide_all(p, thr, cfg)
                decoded = decode_all(p, thr, window, cfg, decisions[dk])
                scores.append(objective(score_decoded(decoded, truth), decoded, t))
            cache[key] = {"config": cfg.model_dump(), "frames": dict(v), "objective": float(np.mean(scores)),
                          "per_set": scores}
        return cache[key]

    best = dict(START)
    for _ in range(ROUNDS):
        before = dict(best)
        for k, values in SPACE.items():
            scored = [(trial(best | {k: x})["objective"], -abs(values.index(x) - values.index(best[k])), x)
                      for x in values]
            best[k] = max(scored)[2]  # ties keep the value nearest the current one
        if best == before:
            break
    trials = sorted(cache.values(), key=lambda t: -t["objective"])
    return decoder_config(best, stride), trials
