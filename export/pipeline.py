"""From trained runs to shipped models: validation probabilities and thresholds per stride, decoder settings by
cross-validation, the shipped pipeline over validation splits (export.ship exports, quantizes and checks parity,
and is the command that runs all of it).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import torch

from edge.decoder import DecoderConfig
from edge.detect import detect_sequence
from edge.model import OnnxModel, OrtConfig
from export import dataset, evaluate
from export.model import GestureNet, ModelConfig
from export.train import window_probs

log = logging.getLogger("export.pipeline")
STRIDE = 5  # the published stride: the window models'
STREAM_STRIDE = 1  # the stream models': a decision every frame (20 ms at 50 Hz)
# The published method: thresholds alpha(C) alone; every run of windows deciding C is one gesture.
PUBLISHED = DecoderConfig(threshold_scale=1.0, smoothing=1, open_windows={"static": 1, "coarse": 1, "fine": 1},
                          close_windows=1, onset_shift=0, offset_shift=0)


def load_run(run: Path) -> tuple[GestureNet, dict]:
    info = json.loads((run / "train.json").read_text())
    mcfg = info["config"]["model"]
    net = GestureNet(ModelConfig(**{**mcfg, "gcn_channels": tuple(mcfg["gcn_channels"])}))
    net.load_state_dict(torch.load(run / "model.pt", map_location="cpu"))
    return net.eval(), info


def fold_set(net: GestureNet, info: dict, seqs: dict[int, dataset.Sequence], rule, stride: int = STRIDE) -> dict:
    """Validation probabilities at `stride`, window labels, alpha(C) and truth of one cross-validation run."""
    val = [seqs[i] for i in info["val_ids"]]
    probs = {s.id: window_probs(net, s.frames, stride) for s in val}
    labels = {s.id: dataset.window_labels(s.intervals, len(s.frames), probs[s.id][1], net.cfg.window, rule)
              for s in val}
    return {"probs": probs, "labels": labels, "alpha": evaluate.alpha_thresholds(probs, labels),
            "truth": {s.id: s.intervals for s in val}, "val_ids": info["val_ids"]}


def report_dict(rep) -> dict:
    return rep.to_json()


# Synthetic operators performing the demo's task (TWO, GRAB, EXPAND with the demo's gaps) join the decoder search:
# the long non-gesture motion between gestures is where a decoder tuned on SHREC'21 alone reports gestures nobody
# made. Their seeds are their own: never a training run's (those are [3000, i]), never the 40 operators the demo's
# task is scored on (100-139).
TUNING_OPERATORS = range(200, 220)


def operator_set(net: GestureNet, alpha, stride: int, seeds=TUNING_OPERATORS) -> tuple[dict, dict, object]:
    """(probabilities, truth, thresholds) of synthetic operators doing the demo's task, for evaluate.tune."""
    from edge.synth.sequence import scripted
    from edge.rig.demo.config import ScriptConfig

    script = ScriptConfig()
    probs, truth = {}, {}
    for seed in seeds:
        s = scripted(script.labels, gaps_s=script.gaps_s, seed=seed)
        probs[seed], truth[seed] = window_probs(net, s.frames, stride), s.intervals
    return probs, truth, alpha


def cross_validate(folds: list[dict], window: int, stride: int = STRIDE, extra_sets: list | None = None) -> dict:
    """Published decoding vs ours, per fold; ours tuned on all folds (and `extra_sets`, e.g. operator_set) and,
    for an honest figure, on the other fold (and the extra sets). Reaction times per category come with every
    figure (export.evaluate.reaction_ms)."""
    def scored(f: dict, cfg: DecoderConfig) -> dict:  # one fold decoded with `cfg`: its report and reactions
        decoded = evaluate.decode_all(f["probs"], f["alpha"], window, cfg)
        rep = evaluate.score_decoded(decoded, f["truth"])
        return report_dict(rep) | {"reaction_ms": evaluate.reaction_ms(rep, decoded)}

    extra = list(extra_sets or [])
    out = {"stride": stride, "published": [scored(f, PUBLISHED) for f in folds], "tuned_on_other_fold": [],
           "extra_sets": len(extra)}
    sets = [(f["probs"], f["truth"], f["alpha"]) for f in folds]
    # reactions are charged on the real folds only (export.evaluate: REACTION_GOALS_MS)
    timed = lambda n: [True] * n + [False] * len(extra)  # noqa: E731
    best, trials = evaluate.tune(sets + extra, window, stride, timed(len(sets)))
    out["decoder"] = best.model_dump()
    out["top_trials"] = trials[:10]
    out["trials"] = len(trials)
    if len(folds) > 1:
        for k, f in enumerate(folds):
            others = [s for j, s in enumerate(sets) if j != k]
            cfg_k, _ = evaluate.tune(others + extra, window, stride, timed(len(others)))
            out["tuned_on_other_fold"].append(scored(f, cfg_k) | {"decoder": cfg_k.model_dump()})
    return out


def detect_all(model_path: Path, seqs: list[dataset.Sequence]) -> dict:
    """The shipped pipeline (Recognizer, frame by frame) over sequences: {id: [DecodedGesture]}."""
    model = OnnxModel(model_path, OrtConfig())
    return {s.id: detect_sequence(model, s.frames) for s in seqs}


def event_agreement(a: dict, b: dict) -> float:
    """Fraction of events (label, start, end) that two decodings share, over the union."""
    ea = {(sid, g.label, g.start, g.end) for sid, gs in a.items() for g in gs}
    eb = {(sid, g.label, g.start, g.end) for sid, gs in b.items() for g in gs}
    return len(ea & eb) / max(len(ea | eb), 1)

