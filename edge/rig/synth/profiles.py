"""Per-class measurements for `edge.rig.synth.calibrate`: each gesture's mean profile (a held shape, or joint angles
and palm path at knots over normalised time), its spreads, its repeated motion, and how it joins the hand around it.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from edge import shrec, vocabulary
from edge.synth import rotations as rot
from edge.rig.synth.measure import (
    HOLD_TRIM,
    RATE,
    Recording,
    mean_rotation,
    quantiles,
    resample,
    rms_row,
    rounded,
    smooth,
    wander_doc,
)
from edge.synth.stats import QUANTILES
from edge.vocabulary import Category

PATH_KNOTS = 12  # palm-path samples over a gesture: enough for a circle's shape, few enough to stay a summary
ANGLE_KNOTS = 7  # joint-angle samples: a fine gesture is one or two strokes (open-close, down-up)
OSCILLATING = ("DENY", "KNOB")  # repeated motions (a wag, turns back and forth) whose mean profile averages out
BOUNDARY_WINDOW = 150  # frames (3 s) looked at beyond a gesture's start or end; the shortest real gap is 113
SHAPE_MOVED, PALM_MOVED = np.radians(8), 0.03  # RMS angle change, palm travel (m): below these, nothing changed
SMOOTHSTEP_25_75 = 0.347  # the fraction of a smoothstep's length between its 25 % and 75 % points


# ---- how gestures join the hand around them ------------------------------------------------------------------------


def _boundary_times(x: np.ndarray, edge: int, step: int, limit: int, threshold: float
                    ) -> tuple[int, int | None]:  # fmt: skip
    """Frames from `edge` to where `x` (T, C) is half-way to where it ends up within the window, and the 25-75 %
    time of that change (None when there is no clear, quick change to time). The window runs from `edge` in
    direction `step` and stops at `limit`, the neighbouring gesture's boundary or the sequence's end."""
    if step > 0:
        idx = np.arange(edge, min(edge + BOUNDARY_WINDOW, limit) + 1)
    else:
        idx = np.arange(edge, max(edge - BOUNDARY_WINDOW, limit) - 1, -1)
    d = np.linalg.norm(x[idx] - x[edge], axis=-1)
    far = np.median(d[-10:])
    if len(d) < 10 or far < threshold:
        return len(d), None  # no change in the window: held at least this long
    t25, t50, t75 = (int(np.argmax(d > f * far)) for f in (0.25, 0.5, 0.75))
    if far < 2 * threshold or t75 > len(d) / 2:
        return t50, None  # a small or slow drift: it says when, but not how fast a deliberate change is
    return t50, max(t75 - t25, 0)


def boundary_stats(recs: list[Recording]) -> tuple[dict[str, dict], dict]:
    """Per class, how long before its start the hand has half formed it (form) and the palm half arrived
    (approach), and how long after its end they are half gone (leave, retreat): QUANTILES of frames. A GRAB's fist
    is mostly still held 3 s on; a static shape goes in 5-10 frames. Also how long such a change takes (ramps)."""
    kinds = {"form": ("angles", -1, "shape"), "approach": ("pos", -1, "palm"),
             "leave": ("angles", 1, "shape"), "retreat": ("pos", 1, "palm")}  # fmt: skip
    per_class = {g: {k: [] for k in kinds} for g in vocabulary.GESTURE_NAMES}
    ramps: dict[str, list[float]] = {"shape": [], "palm": []}
    for r in recs:
        # RMS over the 26 angles (rad), Euclidean for the palm (m), against SHAPE_MOVED and PALM_MOVED
        signal = {"angles": (r.angles / np.sqrt(r.angles.shape[1]), SHAPE_MOVED), "pos": (r.pos, PALM_MOVED)}
        bounds = [0] + [x for iv in r.intervals for x in (iv.start - 1, iv.end - 1)] + [len(r.pos) - 1]
        for i, iv in enumerate(r.intervals):
            limits = {-1: bounds[2 * i], 1: bounds[2 * i + 3]}  # the previous gesture's end, the next one's start
            for kind, (name, step, ramp) in kinds.items():
                x, threshold = signal[name]
                edge = iv.start - 1 if step < 0 else iv.end - 1
                half, width = _boundary_times(x, edge, step, limits[step], threshold)
                per_class[iv.label][kind].append(half)
                if width is not None:
                    ramps[ramp].append(width / SMOOTHSTEP_25_75)
    return ({g: {f"{k}_frames": quantiles(v) for k, v in found.items()} for g, found in per_class.items()},
            {"shape_ramp_frames": quantiles(ramps["shape"]), "palm_ramp_frames": quantiles(ramps["palm"])})  # fmt: skip


def layout_stats(recs: list[Recording], ramps: dict) -> dict:
    """Where gestures fall in a sequence, and (from `boundary_stats`) how long the joins take."""
    lead = [r.intervals[0].start - 1 for r in recs if r.intervals]
    tail = [len(r.pos) - r.intervals[-1].end for r in recs if r.intervals]
    gaps = [b.start - a.end - 1 for r in recs for a, b in zip(r.intervals, r.intervals[1:])]
    counts = Counter(len(r.intervals) for r in recs)
    return {"gestures_per_sequence": dict(sorted(counts.items())), "lead_frames": quantiles(lead),
            "gap_frames": quantiles(gaps), "tail_frames": quantiles(tail)} | ramps  # fmt: skip


# ---- the gestures themselves ---------------------------------------------------------------------------------------


def _channels(r: Recording, iv: shrec.Interval) -> np.ndarray:
    """(n, 32) one gesture: 26 angles (deg), palm displacement from its start (mm), palm rotation from it (deg)."""
    s = slice(iv.start - 1, iv.end)
    rv = rot.matrix_to_rotvec(r.rot[s] @ r.rot[iv.start - 1].T)  # world frame: a turn about the forearm stays one
    return np.concatenate([np.degrees(r.angles[s]), (r.pos[s] - r.pos[iv.start - 1]) * 1e3, np.degrees(rv)], 1)


def gesture_stats(recs: list[Recording], homes: list[np.ndarray], label: str, boundaries: dict) -> dict:
    """Everything stats.json holds about one class (see `edge.synth.stats.GestureStats`)."""
    found = [(r, h, iv) for r, h in zip(recs, homes) for iv in r.intervals if iv.label == label]
    series = [_channels(r, iv) for r, _, iv in found]
    orientation, sd = mean_rotation(np.array([r.rot[iv.start - 1] for r, _, iv in found]), inlier_deg=60)
    offset = np.mean([r.pos[iv.start - 1] - h for r, h, iv in found], 0)
    out = {"frames": quantiles([iv.frames for _, _, iv in found]), "orientation": rounded(orientation, 4),
           "orientation_sd_deg": round(sd, 1), "offset_mm": rounded(offset * 1e3)} | boundaries  # fmt: skip
    if vocabulary.category(label) is Category.STATIC:
        return out | _static_profile(series)
    return out | _dynamic_profile(series, label in OSCILLATING)


def _static_profile(series: list[np.ndarray]) -> dict:
    """The held shape: the mean over instances of each one's mean angles, trimmed of its transitions."""
    held = np.array([(x[HOLD_TRIM : len(x) - HOLD_TRIM] if len(x) > 3 * HOLD_TRIM else x)[:, :26].mean(0)
                     for x in series])  # fmt: skip
    return {"angles_sd_deg": [rounded(held.std(0), 0)], "angles_deg": [rounded(held.mean(0), 0)], "pos_mm": [],
            "rot_deg": []}  # fmt: skip


def _sizes(delta: np.ndarray) -> np.ndarray:
    """(N,) each instance's size along the mean of motions (N, K, C): the least-squares factor on the mean."""
    ref = delta.mean(0).ravel()
    return delta.reshape(len(delta), -1) @ ref / (ref @ ref)


def _dynamic_profile(series: list[np.ndarray], oscillating: bool) -> dict:
    """The mean motion at knots and how instances differ from it. The synthetic model, fitted here:

    angles(t) = mean(t) + offset, the offset moving from a start offset to an end offset (spreads measured at the
    first and last knot: a GRAB starts from any open hand but ends in much the same fist); palm path and rotation
    = size * mean(t), the size measured per instance; and each instance's own strays on top (`residual`).
    """
    knots = np.array([resample(x, PATH_KNOTS) for x in series])  # (N, K, 32)
    mean = knots.mean(0)
    amp = _sizes(knots[:, :, 26:])  # (N,) the palm path's size
    angles = np.array([resample(x[:, :26], ANGLE_KNOTS) for x in series])  # (N, ANGLE_KNOTS, 26)
    mean_angles = angles.mean(0)
    ends = angles[:, [0, -1]] - mean_angles[[0, -1]]  # (N, 2, 26) each instance's start and end offsets
    out = {"angles_sd_deg": rounded(ends.std(0), 0), "angles_deg": rounded(mean_angles, 0),
           "pos_mm": rounded(mean[:, 26:29], 0), "rot_deg": rounded(mean[:, 29:], 0),
           "amplitude_sd": round(float(amp.std() / amp.mean()), 3),
           "residual": residual(series, mean_angles, ends, mean[:, 26:], amp, oscillating)}  # fmt: skip
    if oscillating:
        out["oscillation"] = oscillation(series)
    return out


def residual(series: list[np.ndarray], mean_angles: np.ndarray, ends: np.ndarray, mean_path: np.ndarray,
             amp: np.ndarray, oscillating: bool) -> dict:  # fmt: skip
    """How instances stray from the model of `_dynamic_profile`, as a `Wander`: the part of a real gesture that
    differs every time (an extra dip, a wrist turn), which a mean averages away."""
    rows = []
    for x, offsets, a in zip(series, ends, amp):
        if oscillating:
            x = smooth(x)  # the repeated motion is modelled on its own
        u = np.linspace(0, 1, len(x))[:, None]
        angles = x[:, :26] - resample(mean_angles, len(x)) - ((1 - u) * offsets[0] + u * offsets[1])
        path = x[:, 26:] - a * resample(mean_path, len(x))
        rows.append(rms_row(angles, path[:, :3], path[:, 3:]))
    return wander_doc(np.median(rows, 0))


def oscillation(series: list[np.ndarray]) -> dict:
    """The main direction (first principal component), RMS and frequency of the fast part of (n, 32) channels."""
    fast = [x - smooth(x) for x in series]
    pooled = np.concatenate(fast)
    _, sv, vt = np.linalg.svd(pooled - pooled.mean(0), full_matrices=False)
    u = vt[0] * np.sign(vt[0][np.argmax(np.abs(vt[0]))])  # the sign of its largest component, for a stable file
    freqs = []
    for f in fast:
        p = f @ u
        crossings = np.count_nonzero(np.diff(np.sign(p - p.mean())) != 0)
        freqs.append(crossings / 2 / (len(p) / RATE))
    return {"freq_hz": rounded(np.percentile(freqs, QUANTILES), 2), "vector": rounded(u, 2),
            "rms": round(float(sv[0] / np.sqrt(len(pooled))), 2)}  # fmt: skip
