"""Measuring real sequences for `edge.rig.synth.calibrate`: the sequences decomposed by the kinematic hand, and the
summaries every statistic is made of (quantiles, spreads, mean rotations, wander RMS), rounded for stats.json."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from edge import shrec
from edge.synth import hand
from edge.synth import rotations as rot
from edge.synth.stats import QUANTILES

log = logging.getLogger(__name__)

MARGIN = 25  # frames kept clear of a gesture when measuring the hand at rest (the transitions last 10-30)
HOLD_TRIM = 10  # frames trimmed from each end of a static hold, to measure the hold and not its transitions
RATE = shrec.FRAME_RATE_HZ


@dataclass
class Recording:
    """One real sequence decomposed by the kinematic model."""

    angles: np.ndarray  # (T, 26) rad
    pos: np.ndarray  # (T, 3) m
    rot: np.ndarray  # (T, 3, 3)
    shape: hand.HandShape
    intervals: tuple[shrec.Interval, ...]

    def rest_mask(self) -> np.ndarray:
        """(T,) frames at least MARGIN frames away from every gesture."""
        keep = np.ones(len(self.angles), bool)
        for iv in self.intervals:
            keep[max(0, iv.start - 1 - MARGIN) : iv.end + MARGIN] = False
        return keep


def load(folder: Path) -> list[Recording]:
    """Every sequence of a SHREC'21-format folder, decomposed, with its annotated gestures."""
    truth = shrec.read_annotations(shrec.find_annotations(folder))
    recs = []
    for seq, path in shrec.sequence_files(folder).items():
        frames = shrec.read_sequence(path)
        angles, pos, rots = hand.inverse(frames)
        recs.append(Recording(angles, pos, rots, hand.measure_shape(frames), truth.sequences.get(seq, ())))
    log.info("read %d sequences, %d gestures from %s", len(recs), sum(len(r.intervals) for r in recs), folder)
    return recs


def quantiles(values) -> list[int]:
    """The QUANTILES of `values`, whole numbers (frames)."""
    return [int(round(v)) for v in np.percentile(np.asarray(values, dtype=np.float64), QUANTILES)]


def spread(v: np.ndarray) -> dict:
    return {"mean": round(float(v.mean()), 4), "std": round(float(v.std()), 4),
            "min": round(float(v.min()), 4), "max": round(float(v.max()), 4)}  # fmt: skip


def rounded(a, digits: int = 1):
    """Rounded lists for JSON; whole numbers when `digits` is 0, so the file stays small."""
    a = np.round(np.asarray(a, dtype=np.float64), digits)
    return (a.astype(int) if digits == 0 else a).tolist()


def mean_rotation(mats: np.ndarray, inlier_deg: float = 180.0) -> tuple[np.ndarray, float]:
    """The mean of rotations (N, 3, 3) as a quaternion, and their RMS angle from it (deg).

    With `inlier_deg`, only rotations within that angle of the medoid count: a few instances of a static shape are
    shown with the back of the hand turned (TWO: 5 of 24), and averaging them in gives an orientation nobody used.
    """
    q = rot.matrix_to_quat(mats)
    gap = 2 * np.degrees(np.arccos(np.clip(np.abs(q @ q.T), 0, 1)))  # (N, N) angles between the rotations
    medoid = int(np.argmin(gap.sum(1)))
    near = gap[medoid] <= inlier_deg
    q = np.where((q @ q[medoid])[:, None] < 0, -q, q)[near]  # one hemisphere, so the sum does not cancel
    mean = q.sum(0) / np.linalg.norm(q.sum(0))
    rel = rot.matrix_to_rotvec(np.swapaxes(rot.quat_to_matrix(mean), -1, -2) @ mats[near])
    return mean, float(np.degrees(np.sqrt(np.mean(np.sum(rel**2, -1)))))


def wander(segments: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> dict:
    """A `Wander`: the median over (angles, pos, rot) segments of each one's RMS and rate RMS."""
    rows = []
    for angles, pos, rots in segments:
        centre = rot.quat_to_matrix(mean_rotation(rots)[0])
        rv = np.degrees(rot.matrix_to_rotvec(rots @ centre.T))  # world-frame rotation from the segment's mean
        rows.append(rms_row(np.degrees(angles), pos * 1e3, rv))
    return wander_doc(np.median(rows, 0))


def rms_row(angles_deg: np.ndarray, pos_mm: np.ndarray, rot_deg: np.ndarray) -> np.ndarray:
    """(14,) RMS about the mean and rate RMS: position and rotation per axis, angles averaged over the 26."""

    def rate(x):
        return np.sqrt(np.mean(np.diff(x, axis=0) ** 2, 0)) * RATE

    a = angles_deg - angles_deg.mean(0)
    return np.concatenate([pos_mm.std(0), rate(pos_mm), rot_deg.std(0), rate(rot_deg),
                           [np.sqrt(np.mean(a**2, 0)).mean(), rate(a).mean()]])  # fmt: skip


def wander_doc(m: np.ndarray) -> dict:
    return {"pos_mm": rounded(m[0:3]), "pos_rate_mm_s": rounded(m[3:6]), "rot_deg": rounded(m[6:9]),
            "rot_rate_deg_s": rounded(m[9:12]), "angle_deg": round(float(m[12]), 1),
            "angle_rate_deg_s": round(float(m[13]), 1)}  # fmt: skip


def runs(mask: np.ndarray, min_len: int) -> list[slice]:
    """The stretches of True in `mask` at least `min_len` long."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return [slice(a, b) for a, b in zip(edges[::2], edges[1::2]) if b - a >= min_len]


def resample(x: np.ndarray, n: int) -> np.ndarray:
    """(n, C) `x` (T, C) linearly resampled over the same span: time normalised to the gesture."""
    t, tk = np.linspace(0, 1, len(x)), np.linspace(0, 1, n)
    return np.stack([np.interp(tk, t, x[:, c]) for c in range(x.shape[1])], 1)


def smooth(x: np.ndarray, width: int = 25) -> np.ndarray:
    """(n, C) moving mean over `width` frames (0.5 s), edges padded: what it leaves out is the fast part."""
    pad = np.pad(x, ((width // 2, width - 1 - width // 2), (0, 0)), mode="edge")
    return np.stack([np.convolve(pad[:, c], np.ones(width) / width, "valid") for c in range(x.shape[1])], 1)
