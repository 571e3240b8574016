"""Offline evaluation: the published thresholds alpha(C), event-level scoring of decoded sequences, and the
search over decoder settings on validation probabilities."""

from __future__ import annotations

import itertools
import logging

import numpy as np

from edge import scoring, vocabulary
from edge.decoder import DecodedGesture, DecoderConfig, decode_windows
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


def objective(rep: scoring.Report) -> float:
    """What decoder tuning maximises: class-mean Jaccard (it already charges misses, mistakes and false alarms)."""
    return rep.jaccard


def decode_all(probs: dict, thresholds: np.ndarray, window: int, cfg: DecoderConfig) -> dict:
    return {sid: decode_windows(p, e, thresholds, window, cfg) for sid, (p, e) in probs.items()}


GRID = {
    "threshold_scale": [0.8, 0.9, 1.0],  # lambda x alpha(C): the plain mean sits on the edge of the correct pile-up
    "smoothing": [2, 3, 4],
    "static_open": [2, 3],
    "dynamic_open": [2, 3],
    "close_windows": [3, 4],  # a long gesture split in two costs a false positive: merging matters
    "onset_shift": [-10, 0, 10],
    "offset_shift": [-15, 0],  # negative: extend past the last deciding window
}


def grid_configs():
    keys = list(GRID)
    for values in itertools.product(*(GRID[k] for k in keys)):
        v = dict(zip(keys, values))
        yield DecoderConfig(
            threshold_scale=v["threshold_scale"], smoothing=v["smoothing"], close_windows=v["close_windows"],
            open_windows={"static": v["static_open"], "coarse": v["dynamic_open"], "fine": v["dynamic_open"]},
            onset_shift=v["onset_shift"], offset_shift=v["offset_shift"],
        )


def tune(prob_sets: list[tuple[dict, dict, np.ndarray]], window: int) -> tuple[DecoderConfig, list[dict]]:
    """Pick the decoder settings that maximise the mean objective over several (probs, truth, thresholds) sets
    (folds). Returns the best config and every trial's scores."""
    trials = []
    for cfg in grid_configs():
        scores = [objective(score_decoded(decode_all(p, thr, window, cfg), truth)) for p, truth, thr in prob_sets]
        trials.append({"config": cfg.model_dump(), "objective": float(np.mean(scores)), "per_set": scores})
    trials.sort(key=lambda t: -t["objective"])
    return DecoderConfig(**trials[0]["config"]), trials
