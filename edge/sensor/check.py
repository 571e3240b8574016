"""`gesturelink sensor check`: a few seconds from any source compared with what the model was trained on, so an
integrator finds a mirrored, rotated or mis-scaled rig on day one instead of in a month of missed gestures.

    gesturelink sensor check --config /etc/gesturelink/edge-s1.toml --duration 20

The reference is the training data as edge/synth/stats.json summarises it (the statistics the synthetic hand is
built from) and the training frame's facts in edge.frames. Each check is one verdict line; the whole passes only if
every check does. Hold the hand over the sensor as an operator would, moving it a little, for the whole recording.
"""

from __future__ import annotations

import json
import math
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from edge import frames
from edge.runtime import recording
from edge.runtime.base import Sample
from edge.runtime.record import record
from edge.runtime.resample import Frame, Resampler
from edge.skeleton import EDGES, FINGERS, ROOT
from edge.synth import rotations as rot
from edge.synth import stats as synth_stats
from edge.synth.stats import SENSOR_BAND_HZ

MODEL_RATE_HZ = 50.0  # SHREC'21's rate: the resampler interpolates a slower sensor, so below this much it guesses
MIN_RATE_HZ = 40.0
MIN_HAND_FRAMES = 100  # 2 s of a hand at 50 Hz: enough for stable means
CHIRALITY_MIN = 0.5  # the training hands: 94 % of their decidable frames, 67 % in the worst of the 108 sequences;
# so a mirror image shows at most 33 %, and a majority vote separates the two
MAX_ANGLE_DEG = 60.0  # each training sequence's mean is within 40 deg (palm) and 31 deg (fingers) of the whole
# set's; a rig on its side (90 deg) or upside down is far outside (the model already loses up to 0.06 detection at
# 30 deg of yaw: models/README.md, Robustness)
SIZE_RANGE = (0.84, 1.15)  # the training's per-person palm scale (0.93-1.05) widened by 10 %; mm read as m: 1000
MAX_DROPPED = 0.01  # 1 % dropped frames is what the robustness table covers
MAX_JITTER_MM = 1.9  # 15-25 Hz band RMS of 3 mm white noise, the jitter the model was measured to hold under
CHUNK = 100  # frames per jitter window (2 s): the median over windows keeps the gestures' motion out


@dataclass(frozen=True)
class Verdict:
    name: str
    ok: bool
    value: float | None
    unit: str
    expected: str
    message: str

    def line(self) -> str:
        return f"{'ok  ' if self.ok else 'FAIL'}  {self.name:<16} {self.message}"


@dataclass(frozen=True)
class Report:
    ok: bool
    verdicts: list[Verdict]
    frames: int
    hand_frames: int
    source: dict

    def lines(self) -> list[str]:
        failed = [v.name for v in self.verdicts if not v.ok]
        head = (f"sensor check: {self.frames} frames, {self.hand_frames} with a hand, from "
                f"{json.dumps(self.source)}")
        tail = "PASS: the sensor delivers what the model was trained on" if self.ok else f"FAIL: {', '.join(failed)}"
        return [head, *(v.line() for v in self.verdicts), tail]

    def to_json(self) -> dict[str, Any]:
        return {"ok": self.ok, "frames": self.frames, "hand_frames": self.hand_frames, "source": self.source,
                "checks": [asdict(v) for v in self.verdicts]}


def band_rms(x: np.ndarray, band: tuple[float, float]) -> np.ndarray:
    """Per-column RMS of `x` (T, C), detrended, in a frequency band (Hz) at 50 Hz; the synthetic hand's calibration
    (edge.rig.synth.calibrate) measures its noise bands with it too."""
    t = np.arange(len(x))[:, None] / (len(x) - 1)
    x = x - (x[0] + (x[-1] - x[0]) * t)  # the line through the ends: the FFT then sees no step at the wrap
    spec = np.fft.rfft(x, axis=0)
    f = np.fft.rfftfreq(len(x), 1 / MODEL_RATE_HZ)
    spec[(f < band[0]) | (f >= band[1])] = 0
    return np.sqrt(np.mean(np.fft.irfft(spec, len(x), axis=0) ** 2, 0))


def reference() -> dict[str, Any]:
    """The training hands' numbers from stats.json: rest palm normal and finger direction, hand size, noise."""
    s = synth_stats.load()
    r = rot.quat_to_matrix(np.asarray(s.rest.orientation))  # SHREC'21 palm: local x fingers, -y the palm side
    bone = [child for _, child in EDGES].index(FINGERS["middle"][0])  # palm -> middleA, in EDGES order
    return {"finger_direction": r[:, 0], "palm_normal": -r[:, 1], "orientation_sd_deg": s.rest.orientation_sd_deg,
            "palm_to_middle_mm": s.hand.bones_mm[bone], "sensor_mm": s.noise.sensor_mm}


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def _model_rate_segments(rec: recording.Recording) -> list[np.ndarray]:
    """The hand stretches on the model's 50 Hz grid, through the runtime's own resampler."""
    rs, segments, cur = Resampler(MODEL_RATE_HZ), [], []
    for t, j, p in zip(rec.times_us, rec.joints, rec.present):
        for item in rs.push(Sample(int(t), j if p else None, 0.0)):
            if isinstance(item, Frame):
                cur.append(item.joints)
            elif cur:
                segments.append(np.stack(cur))
                cur = []
    return segments + ([np.stack(cur)] if cur else [])


def evaluate(rec: recording.Recording, source_drops: int = 0) -> Report:
    """Every check on one recording (our format: training-frame joints, sensor timestamps)."""
    ref, pos = reference(), rec.joints[rec.present][..., :3].astype(np.float64)
    n, hands = len(rec.times_us), int(rec.present.sum())
    out: list[Verdict] = []
    ok_hands = hands >= MIN_HAND_FRAMES
    out.append(Verdict("hand in view", ok_hands, hands, "frames", f">= {MIN_HAND_FRAMES}",
                       f"{hands} of {n} frames have a hand (need {MIN_HAND_FRAMES}: hold it over the sensor)"))
    dt = np.diff(rec.times_us) / 1e6
    rate = 1.0 / float(np.median(dt)) if len(dt) else 0.0
    out.append(Verdict("frame rate", rate >= MIN_RATE_HZ, round(rate, 1), "Hz", f">= {MIN_RATE_HZ:g}",
                       f"{rate:.1f} Hz median (the model runs at {MODEL_RATE_HZ:g} Hz; need {MIN_RATE_HZ:g})"))
    skipped = int(np.sum(np.maximum(np.round(dt / np.median(dt)) - 1, 0))) if len(dt) else 0
    dropped = (skipped + source_drops) / max(n + skipped + source_drops, 1)
    out.append(Verdict("dropped frames", dropped <= MAX_DROPPED, round(dropped, 4), "fraction",
                       f"<= {MAX_DROPPED}", f"{dropped:.2%} ({skipped} missing from the timestamps, {source_drops} "
                       f"dropped by a full queue; the model was measured with 1 %)"))
    if not ok_hands:
        return Report(False, out, n, hands, rec.header.get("source", {}))
    signs = frames.chirality(pos)
    decided = signs[signs != 0]
    same = float(np.mean(decided < 0)) if len(decided) else 0.0
    mirrored = same < 0.5
    out.append(Verdict("chirality", same >= CHIRALITY_MIN, round(same, 3), "fraction", f">= {CHIRALITY_MIN}",
                       f"{same:.1%} of the frames have the training hands' handedness (need {CHIRALITY_MIN:.0%})"
                       + (": the hands arrive MIRRORED (a frame flipped somewhere: tracking_mode, a left hand read "
                          "as right, a driver in left-handed coordinates)" if mirrored else "")))
    normal = -frames.back_of_hand(pos).mean(axis=0)  # the palm side, given the training handedness
    middle = pos[:, FINGERS["middle"][0]] - pos[:, ROOT]
    fingers = (middle / np.linalg.norm(middle, axis=1, keepdims=True)).mean(axis=0)
    for name, v, r in (("palm normal", normal, ref["palm_normal"]), ("finger direction", fingers,
                                                                       ref["finger_direction"])):
        a = _angle_deg(v, r)
        if a <= MAX_ANGLE_DEG:
            hint = ""
        elif mirrored:
            hint = ": follows from the mirror (a mirror image turns the hand's directions too)"
        else:
            hint = (": the sensor is rotated against its configuration (tracking_mode, rotation_deg)"
                    + (", gravity points the wrong way" if v[1] * r[1] < 0 else ""))
        out.append(Verdict(name, a <= MAX_ANGLE_DEG, round(a, 1), "deg", f"<= {MAX_ANGLE_DEG:g}",
                           f"{a:.0f} deg from the training hands' mean ({_fmt(v)} vs {_fmt(r)}; need "
                           f"{MAX_ANGLE_DEG:g})" + hint))
    size = float(np.median(np.linalg.norm(middle, axis=1))) * 1e3
    ratio = size / ref["palm_to_middle_mm"]
    out.append(Verdict("hand size", SIZE_RANGE[0] <= ratio <= SIZE_RANGE[1], round(size, 1), "mm",
                       f"{SIZE_RANGE[0]}-{SIZE_RANGE[1]} x {ref['palm_to_middle_mm']:.1f}",
                       f"palm to middle knuckle {size:.1f} mm, {ratio:.2f} x the training hands' "
                       f"{ref['palm_to_middle_mm']:.1f} mm" + ("" if SIZE_RANGE[0] <= ratio <= SIZE_RANGE[1]
                                                                else ": wrong units or a wrong joint mapping")))
    chunks = [s[k:k + CHUNK] for s in _model_rate_segments(rec) for k in range(0, len(s) - CHUNK + 1, CHUNK)]
    jitter = float(np.median([band_rms(c[:, 0, :3], SENSOR_BAND_HZ).mean() for c in chunks])) * 1e3 if chunks \
        else float("nan")
    out.append(Verdict("jitter", bool(jitter <= MAX_JITTER_MM), round(jitter, 3), "mm", f"<= {MAX_JITTER_MM}",
                       f"{jitter:.3f} mm palm RMS at 15-25 Hz (training {ref['sensor_mm']:.3f} mm; need "
                       f"{MAX_JITTER_MM} mm)"))
    return Report(all(v.ok for v in out), out, n, hands, rec.header.get("source", {}))


def _fmt(v: np.ndarray) -> str:
    u = v / np.linalg.norm(v)
    return "(" + ", ".join(f"{x:+.2f}" for x in u) + ")"


def check(source_cfg, duration_s: float = 10.0, keep: str | Path | None = None) -> Report:
    """Record `duration_s` of sensor time from `source_cfg` (to `keep`, or a temporary file) and evaluate it."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(keep) if keep else Path(tmp) / "check.jsonl"
        counts = record(source_cfg, path, duration_s=duration_s)
        return evaluate(recording.read_recording(path), counts["drops"])
