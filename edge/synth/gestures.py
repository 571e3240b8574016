"""The 17 gestures, performed from their measured statistics, and blended into the hand's motion.

Every class is made the same way, from its own numbers in stats.json: the mean joint-angle profile (a held shape for
the six static classes), the mean palm path and rotation (the trajectories of LEFT, RIGHT, CIRCLE, V, CROSS, the
wrist motions of GRAB, PINCH, TAP, EXPAND), and for DENY and KNOB a repeated motion at the measured frequency on top.
Each instance varies as the real ones do: its duration drawn from the class's durations, its size, hand shape and
palm orientation spread by the measured per-instance spreads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import Field

from edge.config import Config
from edge.synth import motion
from edge.synth import rotations as rot
from edge.synth.hand import NUM_ANGLES
from edge.synth.stats import GestureStats, Stats, sample_quantiles
from edge.vocabulary import Category, category


class GestureConfig(Config):
    """How the gestures vary between instances, as multiples of the measured variation (1 = as measured)."""

    speed: float = Field(1.0, ge=0.25, le=4, description="speed factor; durations are divided by it, so only 1 "
                         "keeps every duration inside the real range")  # fmt: skip
    amplitude_spread: float = Field(1.0, ge=0, le=3, description="spread of a motion's size (real: 30-70 % sd)")
    shape_spread: float = Field(1.0, ge=0, le=3, description="spread of each joint angle across instances")
    orientation_spread: float = Field(1.0, ge=0, le=3, description="spread of the palm's orientation (real: 13-34 deg)")
    residual: float = Field(1.0, ge=0, le=3, description="how far a dynamic instance strays from its class's mean "
                            "motion, times the measured RMS")  # fmt: skip


@dataclass
class Performance:
    """One gesture as performed, relative to where it starts: n frames of angles (rad), palm displacement from its
    start (m), palm rotation (world), and where it starts relative to the resting hand (m)."""

    label: str
    angles: np.ndarray  # (n, 26)
    disp: np.ndarray  # (n, 3)
    rot: np.ndarray  # (n, 3, 3)
    offset: np.ndarray  # (3,)

    @property
    def frames(self) -> int:
        return len(self.angles)


def duration(rng: np.random.Generator, g: GestureStats, config: GestureConfig) -> int:
    """Frames of one instance: drawn from the class's measured durations, divided by the speed factor."""
    return max(2, int(round(sample_quantiles(rng, g.frames) / config.speed)))


def perform(rng: np.random.Generator, label: str, stats: Stats, config: GestureConfig, frames: int | None = None,
            hold_drift: float = 1.0) -> Performance:  # fmt: skip
    """One instance of `label`, `frames` long (default: a drawn duration); `hold_drift` scales a held shape's
    drift (MotionConfig.hold_drift)."""
    g = stats.gestures[label]
    n = frames if frames is not None else duration(rng, g, config)
    # The size clipped to 0.3-2: the normal's far tails would make a gesture nobody made (or its mirror image).
    amp = float(np.clip(1 + rng.normal() * g.amplitude_sd * config.amplitude_spread, 0.3, 2.0))
    # This instance's own hand: an offset from the mean shape, drawn at the start and at the end of a motion (a
    # GRAB starts from any open hand and ends in much the same fist) and moving from one to the other.
    offsets = rng.normal(0, np.radians(g.angles_sd_deg)) * config.shape_spread  # (1 or 2, 26)
    u = np.linspace(0, 1, n)[:, None]
    angles = motion.spline(np.radians(g.angles_deg), n) + (1 - u) * offsets[0] + u * offsets[-1]
    if category(label) is Category.STATIC:
        disp, rv, wobble = motion.wander_tracks(rng, n, stats.noise.hold, hold_drift)
        angles = angles + wobble
    else:
        disp = motion.spline(np.array(g.pos_mm), n) * 1e-3 * amp
        rv = np.radians(motion.spline(np.array(g.rot_deg), n)) * amp
        if g.residual is not None:  # what each real instance does beyond the mean, which the mean averages away
            d, r, a = motion.wander_tracks(rng, n, g.residual, config.residual)
            disp, rv, angles = disp + d - d[0], rv + r - r[0], angles + a  # from the start, as the profile is
    if g.oscillation is not None:
        angles, disp, rv = _oscillate(rng, g, n, amp, angles, disp, rv)
    spread = np.radians(g.orientation_sd_deg) / np.sqrt(3) * config.orientation_spread  # per axis, so RMS is sd
    start = rot.rotvec_to_matrix(rng.normal(0, spread, 3)) @ rot.quat_to_matrix(np.array(g.orientation))
    return Performance(label, angles, disp, rot.rotvec_to_matrix(rv) @ start, np.array(g.offset_mm) * 1e-3)


def _oscillate(rng, g: GestureStats, n: int, amp: float, angles, disp, rv):
    """Add the class's repeated motion: a sine along its measured direction, at a measured frequency, faded in and
    out over half a period so it starts and stops at rest."""
    osc = g.oscillation
    f = float(sample_quantiles(rng, osc.freq_hz))
    t = np.arange(n) / motion.FRAME_RATE_HZ
    fade = motion.smoothstep(2 * f * t) * motion.smoothstep(2 * f * (t[-1] - t))
    s = (np.sqrt(2) * osc.rms * amp * np.sin(2 * np.pi * f * t) * fade)[:, None]  # sine peak = sqrt(2) RMS
    u = np.array(osc.vector)
    return (angles + np.radians(s * u[:NUM_ANGLES]), disp + s * u[NUM_ANGLES : NUM_ANGLES + 3] * 1e-3,
            rv + np.radians(s * u[NUM_ANGLES + 3 :]))  # fmt: skip


@dataclass(frozen=True)
class Timing:
    """How a performance is joined to the hand around it, frames: the shape's and the palm's change (rise, fall)
    and how long before the start each has finished arriving (lead) and after the end it is still held (lag)."""

    shape_rise: int
    shape_lead: int
    shape_fall: int
    shape_lag: int
    palm_rise: int
    palm_lead: int
    palm_fall: int
    palm_lag: int


def timing(rng: np.random.Generator, label: str, stats: Stats) -> Timing:
    """Draw a `Timing` from the class's measured half-way times and the measured ramp lengths.

    A change of length L centred h frames from the boundary finishes h - L/2 before it (at least 0: the annotation
    starts on the formed shape); one centred h after the end starts h - L/2 after it.
    """
    g, lay = stats.gestures[label], stats.layout
    out = []
    for ramp_q, halves in ((lay.shape_ramp_frames, (g.form_frames, g.leave_frames)),
                           (lay.palm_ramp_frames, (g.approach_frames, g.retreat_frames))):  # fmt: skip
        for half_q in halves:
            length = max(motion.MIN_RAMP, int(sample_quantiles(rng, ramp_q)))
            out += [length, max(0, int(sample_quantiles(rng, half_q) - length / 2))]
    return Timing(*out)


def insert(tracks: motion.Tracks, perf: Performance, start: int, t: Timing) -> None:
    """Blend `perf` into `tracks` (in place) so that it occupies frames start .. start + frames - 1 exactly.

    Outside that span the performance is held at its first (or last) frame and faded against the resting hand: the
    shape forms before the start and goes after the end, as in the real annotations, and the palm travels to the
    start and drifts off after the end, each on its own measured times.
    """
    T = len(tracks.angles)
    end = start + perf.frames - 1
    w_shape = motion.ramp(T, start, end, t.shape_rise, t.shape_fall, t.shape_lead, t.shape_lag)[:, None]
    w_palm = motion.ramp(T, start, end, t.palm_rise, t.palm_fall, t.palm_lead, t.palm_lag)
    held = np.clip(np.arange(T) - start, 0, perf.frames - 1)  # frame of the performance shown at each t
    anchor = tracks.pos[start] + perf.offset  # where the resting hand was, moved to where this gesture is made
    tracks.angles = (1 - w_shape) * tracks.angles + w_shape * perf.angles[held]
    tracks.pos = (1 - w_palm[:, None]) * tracks.pos + w_palm[:, None] * (anchor + perf.disp[held])
    tracks.rot = motion.slerp(tracks.rot, perf.rot[held], w_palm)
