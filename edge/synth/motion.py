"""Motion primitives for the synthetic hand: smooth random wander, band-limited tremor and sensor noise, splines
through profile knots, blend ramps, and the hand between gestures (resting shapes, a drifting palm).

All randomness comes from the numpy Generator passed in, so a seed fixes every frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import Field

from edge.config import Config
from edge.shrec import FRAME_RATE_HZ  # the statistics' rate: they are measured on SHREC'21
from edge.synth import rotations as rot
from edge.synth.stats import TREMOR_BAND_HZ, RestStats, Stats, Wander, sample_quantiles

MIN_RAMP = 6  # frames; a blend shorter than this reads as a jump, which no hand makes


class MotionConfig(Config):
    """How much the hand moves on its own, as multiples of what the real data shows (1 = as measured)."""

    wander: float = Field(1.0, ge=0, le=5, description="palm drift and finger fidget between gestures, times the "
                          "measured RMS")  # fmt: skip
    hold_drift: float = Field(1.0, ge=0, le=5, description="palm and finger drift while a gesture is held")
    tremor: float = Field(1.0, ge=0, le=20, description="6-15 Hz tremor, times the measured RMS (0.17 mm, 0.16 deg)")
    rest_shapes: bool = Field(True, description="change resting hand shape between gestures, as people do")


def smooth_noise(rng: np.random.Generator, n: int, rms, rate_rms) -> np.ndarray:
    """(n, C) Gaussian wander with per-channel RMS `rms` and rate RMS `rate_rms` (units/s), at 50 Hz.

    The spectrum is a second-order low-pass, |H(f)| = 1 / (1 + (f/fc)²), whose rate/value RMS ratio is 2 pi fc:
    so fc = rate / (2 pi rms) matches both measured numbers with one shape.
    """
    rms, rate = np.atleast_1d(np.asarray(rms, float)), np.atleast_1d(np.asarray(rate_rms, float))
    m = _fft_len(n)
    f = np.fft.rfftfreq(m, 1 / FRAME_RATE_HZ)[:, None]
    fc = np.maximum(rate / (2 * np.pi * np.maximum(rms, 1e-12)), 1e-3)
    gain = 1 / (1 + (f / fc) ** 2)
    return _shaped(rng, n, m, gain) * rms


def band_noise(rng: np.random.Generator, n: int, channels: int, rms: float, band: tuple[float, float]) -> np.ndarray:
    """(n, channels) Gaussian noise confined to a frequency band (Hz), RMS `rms` per channel."""
    m = _fft_len(n)
    f = np.fft.rfftfreq(m, 1 / FRAME_RATE_HZ)[:, None]
    gain = np.broadcast_to(((f >= band[0]) & (f < band[1])).astype(float), (len(f), channels))
    return _shaped(rng, n, m, gain) * rms


def _fft_len(n: int) -> int:
    return max(64, int(2 ** np.ceil(np.log2(n + 64))))  # padding: the circular FFT must not join the two ends


def _shaped(rng: np.random.Generator, n: int, m: int, gain: np.ndarray) -> np.ndarray:
    white = rng.standard_normal((m, gain.shape[1]))
    power = np.sum(gain**2, 0) / len(gain)  # the filter's variance gain, so the output RMS is 1 on average
    out = np.fft.irfft(np.fft.rfft(white, axis=0) * gain, m, axis=0)[:n]
    return out / np.sqrt(np.maximum(power, 1e-12))


def spline(knots, n: int) -> np.ndarray:
    """(n, C) Catmull-Rom curve through (K, C) knots spread evenly over n frames (K = 1: constant)."""
    knots = np.asarray(knots, dtype=np.float64)
    if len(knots) == 1 or n == 1:
        return np.repeat(knots[:1], n, axis=0)
    k = len(knots)
    p = np.concatenate([2 * knots[:1] - knots[1:2], knots, 2 * knots[-1:] - knots[-2:-1]])  # mirrored ends
    u = np.linspace(0, k - 1, n)
    i = np.minimum(u.astype(int), k - 2)
    t = (u - i)[:, None]
    p0, p1, p2, p3 = p[i], p[i + 1], p[i + 2], p[i + 3]
    return 0.5 * (2 * p1 + (p2 - p0) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t**2 + (3 * p1 - p0 - 3 * p2 + p3) * t**3)


def smoothstep(x: np.ndarray) -> np.ndarray:
    """0 to 1 with zero slope at both ends: a hand starts and stops moving smoothly."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def ramp(n: int, start: int, end: int, rise: int, fall: int, lead: int = 0, lag: int = 0) -> np.ndarray:
    """(n,) weight: 0, rising over `rise` frames to reach 1 `lead` frames before `start`, 1 through `lag` frames
    after `end`, then falling over `fall` frames."""
    t = np.arange(n, dtype=np.float64)
    up = smoothstep((t - (start - lead - rise)) / max(rise, 1))
    down = 1 - smoothstep((t - end - lag) / max(fall, 1))
    return np.minimum(up, down)


def slerp(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotations from a (T, 3, 3) to b (T, 3, 3) by weights w (T,), along the shortest arc."""
    rel = rot.matrix_to_rotvec(np.swapaxes(a, -1, -2) @ b)
    return a @ rot.rotvec_to_matrix(rel * w[:, None])


@dataclass
class Tracks:
    """The hand over time before the sensor: angles (T, 26) rad, palm positions (T, 3) m, rotations (T, 3, 3)."""

    angles: np.ndarray
    pos: np.ndarray
    rot: np.ndarray


def wander_tracks(rng: np.random.Generator, n: int, w: Wander, scale: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Palm displacement (n, 3) m, palm rotation vectors (n, 3) rad and angle offsets (n, 26) rad of a `Wander`."""
    pos = smooth_noise(rng, n, np.array(w.pos_mm) * 1e-3 * scale, np.array(w.pos_rate_mm_s) * 1e-3 * scale)
    rv = smooth_noise(rng, n, np.radians(w.rot_deg) * scale, np.radians(w.rot_rate_deg_s) * scale)
    ang = smooth_noise(rng, n, np.full(26, np.radians(w.angle_deg) * scale), np.radians(w.angle_rate_deg_s) * scale)
    return pos, rv, ang


def rest_angles(rng: np.random.Generator, n: int, rest: RestStats, transition: list[int], change: bool) -> np.ndarray:
    """(n, 26) rad: the resting hand moving between the measured resting shapes, dwelling as long as people do;
    `transition`: the quantiles of a change's length (frames); `change` False keeps one shape throughout."""
    shapes = np.radians(np.array(rest.shapes_deg))
    weights = np.array(rest.shape_weights) / np.sum(rest.shape_weights)
    out = np.empty((n, shapes.shape[1]))
    current = rng.choice(len(shapes), p=weights)
    t = 0
    while t < n:
        dwell = int(sample_quantiles(rng, rest.dwell_frames)) if change else n
        out[t : t + dwell] = shapes[current]
        t += dwell
        if t >= n:
            break
        others = np.flatnonzero(np.arange(len(shapes)) != current)
        nxt = rng.choice(others, p=weights[others] / weights[others].sum())
        length = min(max(int(sample_quantiles(rng, transition)), MIN_RAMP), n - t)
        w = smoothstep(np.arange(1, length + 1) / length)[:, None]
        out[t : t + length] = (1 - w) * shapes[current] + w * shapes[nxt]
        t, current = t + length, nxt
    return out


def rest_tracks(rng: np.random.Generator, n: int, home_pos: np.ndarray, home_rot: np.ndarray, stats: Stats,
                config: MotionConfig) -> Tracks:  # fmt: skip
    """The hand between gestures for n frames: resting shapes, fidgeting fingers, and a palm wandering about its
    home pose. The shape changes make the slow part of the measured finger motion, the fidget its fast part."""
    rest = stats.rest
    angles = rest_angles(rng, n, rest, stats.layout.shape_ramp_frames, config.rest_shapes)
    fidget = smooth_noise(rng, n, np.full(angles.shape[1], np.radians(rest.fidget_deg) * config.wander),
                          np.radians(rest.fidget_rate_deg_s) * config.wander)  # fmt: skip
    pos, rv, _ = wander_tracks(rng, n, rest.wander, config.wander)
    rots = rot.rotvec_to_matrix(rv) @ home_rot  # world-frame wander, as measured
    return Tracks(angles + fidget, home_pos + pos, rots)


def add_tremor(rng: np.random.Generator, tracks: Tracks, stats: Stats, scale: float) -> Tracks:
    """`tracks` with physiological tremor: 6-15 Hz on the palm position, orientation and every joint angle."""
    n = len(tracks.angles)
    mm, deg = stats.noise.tremor_mm * 1e-3 * scale, np.radians(stats.noise.tremor_deg) * scale
    pos = tracks.pos + band_noise(rng, n, 3, mm, TREMOR_BAND_HZ)
    rots = rot.rotvec_to_matrix(band_noise(rng, n, 3, deg, TREMOR_BAND_HZ)) @ tracks.rot
    return Tracks(tracks.angles + band_noise(rng, n, tracks.angles.shape[1], deg, TREMOR_BAND_HZ), pos, rots)
