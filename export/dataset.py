"""Training data: SHREC'21 sequences, the window labelling rule, augmentation, and the validation split.

Window labelling (a window is W consecutive frames): it is gesture C when C's frames inside it are at least
`cover` of the gesture (the window holds nearly all of a short gesture) or at least `fill` of the window (a long
gesture fills it). It is "no gesture" when no gesture reaches `ambiguous` of either measure. In between it is left
out of training: a window holding a third of a TAP is neither a TAP nor clearly not one.

A static gesture is a hand shape, visible in a few frames: a window is also static C once its last `static_tail`
frames are all inside C, so a held shape is learned (and reported) about 0.25 s after it starts instead of once it
fills half the window; a window with half that many of its last frames in C is left out. The rule looks at the
window's end only: a static gesture that has ended still needs `fill` of the window, as before.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from edge import shrec, vocabulary

log = logging.getLogger(__name__)
IGNORE = -1


@dataclass(frozen=True)
class Sequence:
    id: int
    frames: np.ndarray  # (T, 20, 7)
    intervals: tuple[shrec.Interval, ...]


@dataclass(frozen=True)
class LabelRule:
    cover: float = 0.7  # fraction of the gesture inside the window
    fill: float = 0.5  # fraction of the window inside the gesture
    ambiguous: float = 0.25  # below this on both measures, the window is clearly "no gesture"
    static_tail: int = 12  # frames: a window whose last 12 frames (0.24 s) are inside a static gesture is that gesture


def load(folder: str | Path) -> list[Sequence]:
    folder = Path(folder)
    truth = shrec.read_annotations(shrec.find_annotations(folder))
    seqs = []
    for sid, path in shrec.sequence_files(folder).items():
        if sid not in truth.sequences:
            raise ValueError(f"{path}: sequence {sid} has no annotation line")
        seqs.append(Sequence(sid, shrec.read_sequence(path), truth.sequences[sid]))
    log.info("loaded %d sequences, %d frames from %s", len(seqs), sum(len(s.frames) for s in seqs), folder)
    return seqs


def split(ids: list[int], folds: int, fold: int) -> tuple[list[int], list[int]]:
    """(train, validation) ids: validation is every sequence with id % folds == fold (whole sequences)."""
    val = [i for i in ids if i % folds == fold]
    return [i for i in ids if i % folds != fold], val


def window_labels(intervals, num_frames: int, ends: np.ndarray, window: int, rule: LabelRule) -> np.ndarray:
    """Class index per window (IGNORE for ambiguous ones); `ends` are 1-based last frames."""
    labels = np.full(len(ends), vocabulary.NO_GESTURE_INDEX, dtype=np.int64)
    best = np.zeros(len(ends))
    starts = ends - window + 1
    for iv in intervals:
        inside = np.clip(np.minimum(ends, iv.end) - np.maximum(starts, iv.start) + 1, 0, None)
        measure = np.maximum(inside / iv.frames, inside / window)
        strong = (inside / iv.frames >= rule.cover) | (inside / window >= rule.fill)
        weak = measure >= rule.ambiguous
        if rule.static_tail and vocabulary.category(iv.label) is vocabulary.Category.STATIC:
            tail = np.clip(ends - np.maximum(starts, iv.start) + 1, 0, None) * (ends <= iv.end)  # last frames in C
            strong |= tail >= rule.static_tail
            weak |= tail >= rule.static_tail // 2
        take = strong & (measure > best)
        labels[take] = vocabulary.class_index(iv.label)
        best = np.where(take, measure, best)
        weak = ~strong & weak & (labels == vocabulary.NO_GESTURE_INDEX)
        labels[weak] = IGNORE
    return labels


@dataclass(frozen=True)
class AugmentConfig:
    yaw_deg: float = 35.0  # rotation about the vertical: operators stand at different angles to the sensor
    tilt_deg: float = 25.0  # pitch and roll: a sensor pitched on its mount (the card checks +-30 yaw, +-20 tilt)
    speed: tuple[float, float] = (0.8, 1.25)  # time scaling: people perform at different speeds
    noise_m: float = 0.0035  # per-joint sensor jitter, metres: each copy draws its sd from 0 to this
    scale: tuple[float, float] = (0.85, 1.15)  # hand size, about the palm


def _rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    rz = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]])
    return (ry @ rx @ rz).astype(np.float32)


def augment(seq: Sequence, rng: np.random.Generator, cfg: AugmentConfig) -> tuple[np.ndarray, tuple]:
    """Positions (T', 20, 3) and intervals of a randomly rotated, rescaled, re-timed and jittered copy."""
    pos = seq.frames[..., :3].astype(np.float32)
    d = np.deg2rad
    rot = _rotation(rng.uniform(-d(cfg.yaw_deg), d(cfg.yaw_deg)), rng.uniform(-d(cfg.tilt_deg), d(cfg.tilt_deg)),
                    rng.uniform(-d(cfg.tilt_deg), d(cfg.tilt_deg)))
    centre = pos[:, 0].mean(axis=0)
    palm = pos[:, :1]
    pos = (palm - centre) @ rot.T + centre + ((pos - palm) @ rot.T) * rng.uniform(*cfg.scale)
    factor = rng.uniform(*cfg.speed)  # >1: faster, fewer frames
    T = len(pos)
    new_T = max(2, int(round(T / factor)))
    t = np.linspace(0, T - 1, new_T)
    i0 = np.floor(t).astype(int)
    i1 = np.minimum(i0 + 1, T - 1)
    w = (t - i0)[:, None, None].astype(np.float32)
    pos = pos[i0] * (1 - w) + pos[i1] * w
    pos += rng.normal(0, rng.uniform(0, cfg.noise_m), pos.shape).astype(np.float32)
    scale = (new_T - 1) / max(T - 1, 1)
    intervals = tuple(
        shrec.Interval(max(1, int(round((iv.start - 1) * scale)) + 1), max(1, int(round((iv.end - 1) * scale)) + 1),
                       iv.label)
        for iv in seq.intervals
    )
    return pos.astype(np.float32), intervals


def write_split_folder(data: str | Path, ids: list[int], out: str | Path) -> Path:
    """A SHREC'21-format folder holding only `ids` (sequences linked, not copied), so `gesturelink detect` and
    `gesturelink score` run on a validation split unchanged. Lives under data/, which git ignores."""
    data, out = Path(data), Path(out)
    (out / "sequences").mkdir(parents=True, exist_ok=True)
    truth = shrec.read_annotations(shrec.find_annotations(data))
    for i in ids:
        link = out / "sequences" / f"{i}.txt"
        if not link.exists():
            link.symlink_to((data / "sequences" / f"{i}.txt").resolve())
    shrec.write_submission(out / "annotations.txt", {i: truth.sequences[i] for i in ids})
    return out
