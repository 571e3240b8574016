"""A realism self-check (not a test): per-class statistics of synthetic and real gestures, side by side.

    gesturelink rig realism --data data/training_set --sequences 100 --seed 0

Per class, medians over instances of: duration (s); palm speed (m/s); finger spread (the fingertips' mean distance
from their centroid, cm); finger speed (the fingertips' speed relative to the palm, m/s). Computed from the frames
alone, the same way for both, so nothing of the generator's own bookkeeping is trusted.
"""

from __future__ import annotations

import logging
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from edge import shrec, vocabulary
from edge.skeleton import TIPS
from edge.synth.sequence import SynthConfig, sequence

log = logging.getLogger(__name__)

METRICS = ("duration_s", "palm_m_s", "spread_cm", "finger_m_s")


def instance_metrics(frames: np.ndarray) -> dict[str, float]:
    """The metrics of one gesture's frames (n, 20, 7)."""
    pos = frames[..., :3].astype(np.float64)
    rate = shrec.FRAME_RATE_HZ
    palm = np.linalg.norm(np.diff(pos[:, 0], axis=0), axis=-1).mean() * rate if len(pos) > 1 else 0.0
    tips = pos[:, list(TIPS)]
    spread = np.linalg.norm(tips - tips.mean(1, keepdims=True), axis=-1).mean() * 100
    rel = tips - pos[:, :1]
    finger = np.linalg.norm(np.diff(rel, axis=0), axis=-1).mean() * rate if len(pos) > 1 else 0.0
    return {"duration_s": len(frames) / rate, "palm_m_s": palm, "spread_cm": spread, "finger_m_s": finger}


def class_metrics(pairs: Iterable[tuple[np.ndarray, Iterable[shrec.Interval]]]) -> dict[str, dict[str, float]]:
    """Per class (and NO_GESTURE, the frames outside gestures), the median of each metric over instances."""
    found: dict[str, list[dict[str, float]]] = defaultdict(list)
    for frames, intervals in pairs:
        rest = np.ones(len(frames), bool)
        for iv in intervals:
            found[iv.label].append(instance_metrics(frames[iv.start - 1 : iv.end]))
            rest[iv.start - 1 : iv.end] = False
        edges = np.flatnonzero(np.diff(np.concatenate([[0], rest.astype(int), [0]])))
        for a, b in zip(edges[::2], edges[1::2]):
            if b - a >= 50:  # a second or more of non-gesture motion
                found[vocabulary.NO_GESTURE].append(instance_metrics(frames[a:b]))
    return {label: {m: float(np.median([x[m] for x in rows])) for m in METRICS} for label, rows in found.items()}


def real_pairs(folder: Path) -> Iterable[tuple[np.ndarray, tuple[shrec.Interval, ...]]]:
    truth = shrec.read_annotations(shrec.find_annotations(folder))
    for seq, path in shrec.sequence_files(folder).items():
        yield shrec.read_sequence(path), truth.sequences.get(seq, ())


def synthetic_pairs(n: int, seed: int, config: SynthConfig) -> Iterable[tuple[np.ndarray, tuple[shrec.Interval, ...]]]:
    for i in range(n):
        s = sequence(config, seed=[seed, i])
        yield s.frames, s.intervals


def report(real: dict[str, dict[str, float]], synth: dict[str, dict[str, float]]) -> str:
    """The side-by-side table: each metric as real / synthetic."""
    head = f"{'class':<11}" + "".join(f"{m:>20}" for m in METRICS)
    lines = [head, f"{'':<11}" + f"{'real / synth':>20}" * len(METRICS)]
    for label in vocabulary.CLASSES:
        r, s = real.get(label), synth.get(label)
        if r is None or s is None:
            continue
        cells = "".join(f"{r[m]:>11.2f} / {s[m]:<6.2f}" for m in METRICS)
        lines.append(f"{label:<11}{cells}")
    return "\n".join(lines)
