"""The statistics the synthetic hand is built from: the schema of `stats.json`, which `edge.rig.synth.calibrate` derives
from the real SHREC'21 training set. Only compact numbers live here (bone lengths, per-class mean poses and
joint-angle profiles, durations, amplitudes), never real frames.

Units are in the field names: `_mm`, `_deg`, `_frames` (at 50 Hz), `_s`. Quaternions are x, y, z, w.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
from pydantic import Field, ValidationError

from edge.config import Config, config_error
from edge.errors import InputError

STATS_PATH = Path(__file__).with_name("stats.json")
QUANTILES = tuple(range(0, 101, 10))  # percentiles at which distributions are stored; 0 and 100 are min and max
# The Leap's output has no tremor peak, only a 1/f² tail: the band above the hand's voluntary motion is called
# tremor, and the top of the 25 Hz Nyquist band, flat, measurement noise.
TREMOR_BAND_HZ = (6.0, 15.0)
SENSOR_BAND_HZ = (15.0, 25.0)


class Spread(Config):
    """A scalar's distribution across people or instances."""

    mean: float
    std: float
    min: float
    max: float


class HandStats(Config):
    bones_mm: list[float] = Field(description="mean length of the 19 bones, edge.skeleton.EDGES order (mm)")
    roots_mm: list[list[float]] = Field(description="index..pinky roots in the palm frame, at unit scale (mm)")
    palm_scale: Spread = Field(description="per-person factor on the metacarpals and roots (1 = the mean hand)")
    finger_ratio: Spread = Field(description="per-person factor on the phalanges, relative to the palm scale")
    limits_deg: list[list[float]] = Field(description="0.1 and 99.9 percentiles of each of the 26 joint angles")


class Wander(Config):
    """A smooth random motion: its RMS around its mean and the RMS of its rate, per axis or channel."""

    pos_mm: list[float] = Field(description="palm position RMS per world axis (mm)")
    pos_rate_mm_s: list[float] = Field(description="palm speed RMS per world axis (mm/s)")
    rot_deg: list[float] = Field(description="palm orientation RMS as a world rotation vector (deg)")
    rot_rate_deg_s: list[float] = Field(description="palm angular-rate RMS (deg/s)")
    angle_deg: float = Field(description="joint-angle RMS, mean over the 26 angles (deg)")
    angle_rate_deg_s: float = Field(description="joint-angle rate RMS, mean over the 26 angles (deg/s)")


class RestStats(Config):
    """The hand between gestures."""

    home_mm: list[float] = Field(description="mean palm position in the world between gestures (mm)")
    home_sd_mm: list[float] = Field(description="spread of that mean across sequences, per axis (mm)")
    orientation: list[float] = Field(description="mean palm orientation between gestures (quaternion)")
    orientation_sd_deg: float = Field(description="spread of the per-sequence orientation around it (deg)")
    shapes_deg: list[list[float]] = Field(description="k-means centres of the 26 angles between gestures (deg)")
    shape_weights: list[float] = Field(description="fraction of non-gesture time near each centre")
    dwell_frames: list[int] = Field(description="how long one shape lasts, QUANTILES (frames)")
    fidget_deg: float = Field(description="joint-angle RMS faster than 0.5 s (a 25-frame moving mean) at rest (deg)")
    fidget_rate_deg_s: float = Field(description="its rate RMS (deg/s)")
    wander: Wander


class NoiseStats(Config):
    """High-frequency content while a static shape is held (the Leap's output is already filtered)."""

    tremor_mm: float = Field(description="palm position RMS in the 6-15 Hz band, per axis (mm)")
    tremor_deg: float = Field(description="joint-angle RMS in the 6-15 Hz band (deg)")
    sensor_mm: float = Field(description="palm position RMS in the 15-25 Hz band, per axis (mm)")
    sensor_deg: float = Field(description="joint-angle RMS in the 15-25 Hz band (deg)")
    hold: Wander = Field(description="the slow drift while a static shape is held")


class LayoutStats(Config):
    """Where gestures fall in a sequence."""

    gestures_per_sequence: dict[int, int] = Field(description="how many sequences hold 2, 3, 4, 5 gestures")
    lead_frames: list[int] = Field(description="frames before the first gesture, QUANTILES")
    gap_frames: list[int] = Field(description="frames between gestures, QUANTILES")
    tail_frames: list[int] = Field(description="frames after the last gesture, QUANTILES")
    shape_ramp_frames: list[int] = Field(description="frames a change of hand shape takes, QUANTILES")
    palm_ramp_frames: list[int] = Field(description="frames a move of the palm to or from a gesture takes, QUANTILES")


class Oscillation(Config):
    """A repeated motion on top of the mean profile (a wag, a turn back and forth)."""

    freq_hz: list[float] = Field(description="dominant frequency per instance, QUANTILES (Hz)")
    vector: list[float] = Field(description="unit direction over the 32 channels (26 angles deg, 3 mm, 3 deg)")
    rms: float = Field(description="RMS along the vector (deg and mm)")


class GestureStats(Config):
    """One class: its durations, where and how the hand is held, and its mean time profile."""

    frames: list[int] = Field(description="annotated length, QUANTILES (frames)")
    orientation: list[float] = Field(description="mean palm orientation at the start (quaternion)")
    orientation_sd_deg: float = Field(description="spread of the start orientation across instances (deg)")
    offset_mm: list[float] = Field(description="palm position at the start relative to the sequence's home (mm)")
    form_frames: list[int] = Field(description="frames before the start at which the shape is half formed, QUANTILES")
    leave_frames: list[int] = Field(description="frames after the end at which the shape is half gone, QUANTILES "
                                    "(150: still held 3 s on)")  # fmt: skip
    approach_frames: list[int] = Field(description="frames before the start at which the palm is half-way there")
    retreat_frames: list[int] = Field(description="frames after the end at which the palm is half-way gone")
    angles_deg: list[list[float]] = Field(description="mean 26 angles at each knot over the gesture (deg)")
    angles_sd_deg: list[list[float]] = Field(description="per-instance spread of each angle about the mean (deg): "
                                             "one row for a held shape; at the start and at the end of a motion")
    pos_mm: list[list[float]] = Field(description="mean palm displacement from the start at each knot (mm)")
    rot_deg: list[list[float]] = Field(description="mean palm rotation from the start at each knot, world (deg)")
    amplitude_sd: float = Field(0.0, description="per-instance spread of the palm path's size, fraction of the mean")
    residual: Wander | None = Field(None, description="how instances stray from the mean profile (dynamic classes)")
    oscillation: Oscillation | None = None


class Stats(Config):
    version: int = 1
    source: str = Field(description="what the numbers were measured on")
    frame_rate_hz: float
    hand: HandStats
    rest: RestStats
    noise: NoiseStats
    layout: LayoutStats
    gestures: dict[str, GestureStats]


@lru_cache(maxsize=4)
def load(path: Path | str = STATS_PATH) -> Stats:
    """The statistics at `path` (the packaged stats.json by default), validated."""
    path = Path(path)
    try:
        return Stats.model_validate_json(path.read_bytes())
    except OSError as e:
        raise InputError(path, f"cannot read synthetic-hand statistics: {e.strerror or e}") from None
    except ValidationError as e:
        raise config_error(e, path) from None


def sample_quantiles(rng: np.random.Generator, quantiles: list[float] | list[int], n: int | None = None) -> np.ndarray:
    """Draws from the piecewise-linear distribution through `quantiles` (at QUANTILES): always within min..max."""
    return np.interp(rng.uniform(0, 100, n), QUANTILES, quantiles)
