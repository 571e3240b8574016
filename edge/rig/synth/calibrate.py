"""Derive the synthetic hand's statistics from the real SHREC'21 training set, and write them as stats.json.

    gesturelink rig calibrate --data data/training_set --out edge/synth/stats.json

What is kept is compact: means, spreads and quantiles over many frames and instances (bone lengths, per-class mean
poses, per-class joint-angle profiles at a few knots, durations, amplitudes). No real frame is stored. The run is
deterministic (the one k-means has a fixed seed), so a recalibration on the same data rewrites the same file.
"""

from __future__ import annotations

import json
import logging
import re
from pathlib import Path

import numpy as np

from edge import shrec, vocabulary
from edge.skeleton import EDGES
from edge.synth import rotations as rot
from edge.rig.synth.measure import (
    HOLD_TRIM,
    RATE,
    Recording,
    load,
    mean_rotation,
    quantiles,
    rounded,
    runs,
    smooth,
    spread,
    wander,
)
from edge.sensor.check import band_rms
from edge.rig.synth.profiles import boundary_stats, gesture_stats, layout_stats
from edge.synth.stats import SENSOR_BAND_HZ, STATS_PATH, TREMOR_BAND_HZ
from edge.vocabulary import Category

log = logging.getLogger(__name__)

REST_SHAPES = 5  # k-means centres of the resting hand: relaxed, half-curled, curled, pinky-curled, flat


def hand_stats(recs: list[Recording]) -> dict:
    """Mean bones, finger roots and limits; per-person palm scale and finger/palm ratio (two scales: across the
    data the phalanges vary 3 % beyond what the palm's size explains)."""
    bones = np.array([r.shape.bones for r in recs])  # (S, 19)
    palm_edges = [i for i, (p, _) in enumerate(EDGES) if p == 0]
    phalanges = [i for i in range(len(EDGES)) if i not in palm_edges]
    mean = bones.mean(0)
    palm = (bones[:, palm_edges] / mean[palm_edges]).mean(1)
    fingers = (bones[:, phalanges] / mean[phalanges]).mean(1) / palm
    roots = np.mean([r.shape.roots / s for r, s in zip(recs, palm)], 0)
    limits = np.percentile(np.degrees(np.concatenate([r.angles for r in recs])), [0.1, 99.9], axis=0).T
    log.info("hand: palm scale %.3f-%.3f, finger ratio %.3f-%.3f", palm.min(), palm.max(), fingers.min(), fingers.max())
    return {"bones_mm": rounded(mean * 1e3, 2), "roots_mm": rounded(roots * 1e3, 2), "palm_scale": spread(palm),
            "finger_ratio": spread(fingers), "limits_deg": rounded(limits, 0)}  # fmt: skip


def _kmeans(x: np.ndarray, k: int, rng: np.random.Generator, iters: int = 40) -> np.ndarray:
    centres = x[rng.choice(len(x), k, replace=False)]
    for _ in range(iters):
        label = ((x[:, None] - centres[None]) ** 2).sum(-1).argmin(1)
        centres = np.array([x[label == j].mean(0) if np.any(label == j) else centres[j] for j in range(k)])
    return centres


def _nearest(x: np.ndarray, centres: np.ndarray) -> np.ndarray:
    return ((x[:, None] - centres[None]) ** 2).sum(-1).argmin(1)


def rest_stats(recs: list[Recording]) -> dict:
    """The hand between gestures: home pose, resting shapes and how long each lasts, fidget, palm wander."""
    homes, orients, segments, shapes = [], [], [], []
    for r in recs:
        keep = r.rest_mask()
        homes.append(r.pos[keep].mean(0))
        orients.append(rot.quat_to_matrix(mean_rotation(r.rot[keep])[0]))
        segments += [(r.angles[s], r.pos[s], r.rot[s]) for s in runs(keep, 100)]
        shapes.append(np.degrees(r.angles[keep]))
    orientation, orientation_sd = mean_rotation(np.array(orients))
    x = np.concatenate(shapes)
    centres = _kmeans(x[::5], REST_SHAPES, np.random.default_rng(0))  # a fixed seed: stats.json is reproducible
    dwell = []
    for angles, _, _ in segments:
        label = _nearest(np.degrees(angles), centres)
        label = np.array([np.bincount(label[max(0, t - 12) : t + 13]).argmax() for t in range(len(label))])  # 0.5 s
        dwell += [s.stop - s.start for j in range(REST_SHAPES) for s in runs(label == j, 5)]  # 1-4 frames: flicker
    fast = [np.degrees(a - smooth(a)) for a, _, _ in segments]  # the fidget, above the shape changes
    fidget = np.median([[np.sqrt(np.mean(f**2)), np.sqrt(np.mean(np.diff(f, axis=0) ** 2)) * RATE] for f in fast], 0)
    homes = np.array(homes)
    return {"home_mm": rounded(homes.mean(0) * 1e3), "home_sd_mm": rounded(homes.std(0) * 1e3),
            "orientation": rounded(orientation, 4), "orientation_sd_deg": round(orientation_sd, 1),
            "shapes_deg": rounded(centres, 0),
            "shape_weights": rounded(np.bincount(_nearest(x, centres), minlength=REST_SHAPES) / len(x), 3),
            "dwell_frames": quantiles(dwell), "fidget_deg": round(float(fidget[0]), 2),
            "fidget_rate_deg_s": round(float(fidget[1]), 1), "wander": wander(segments)}  # fmt: skip


def noise_stats(recs: list[Recording]) -> dict:
    """Tremor and sensor noise bands, and the slow drift, while static shapes are held."""
    holds = [(r.angles[s], r.pos[s], r.rot[s]) for r in recs for iv in r.intervals
             if vocabulary.category(iv.label) is Category.STATIC
             for s in [slice(iv.start - 1 + HOLD_TRIM, iv.end - HOLD_TRIM)] if s.stop - s.start >= 40]  # fmt: skip
    out = {}
    for name, band in (("tremor", TREMOR_BAND_HZ), ("sensor", SENSOR_BAND_HZ)):
        out[f"{name}_mm"] = round(float(np.median([band_rms(p, band).mean() for _, p, _ in holds]) * 1e3), 3)
        out[f"{name}_deg"] = round(float(np.median([np.degrees(band_rms(a, band)).mean() for a, _, _ in holds])), 3)
    return out | {"hold": wander(holds)}


def calibrate(folder: Path) -> dict:
    """The full statistics document for the SHREC'21-format folder `folder`."""
    recs = load(folder)
    homes = [r.pos[r.rest_mask()].mean(0) for r in recs]
    boundaries, ramps = boundary_stats(recs)
    gestures = {g: gesture_stats(recs, homes, g, boundaries[g]) for g in vocabulary.GESTURE_NAMES}
    n = sum(len(r.intervals) for r in recs)
    return {"version": 1, "source": f"SHREC'21 training set: {len(recs)} sequences, {n} gestures",
            "frame_rate_hz": RATE, "hand": hand_stats(recs), "rest": rest_stats(recs), "noise": noise_stats(recs),
            "layout": layout_stats(recs, ramps), "gestures": gestures}  # fmt: skip


def dumps(doc: dict) -> str:
    """JSON with one line per list of numbers: small, and a diff of a recalibration still reads."""
    text = json.dumps(doc, indent=1)
    return re.sub(r"\[[-0-9.,\se]*\]", lambda m: re.sub(r"\s+", "", m.group(0)), text) + "\n"
