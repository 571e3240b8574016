"""The synthetic sensor: it turns the hand's motion into the frames a Leap delivers, with its measurement noise and
its dropped frames.

Noise goes onto the hand model's parameters (angles, palm pose), not onto each joint: a Leap fits a hand model to
what it sees, so its bones keep their lengths however noisy the fit; so do these. A dropped frame repeats the frame
before it, as a client polling a Leap at a fixed rate sees when no new frame came (SHREC'21 itself has none:
set `drop_rate` to 0 to match it exactly).
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from edge.config import Config
from edge.synth import hand, motion
from edge.synth import rotations as rot
from edge.synth.stats import SENSOR_BAND_HZ, Stats


class SensorConfig(Config):
    """The sensor's imperfections."""

    noise: float = Field(1.0, ge=0, le=50, description="15-25 Hz measurement noise, times the measured RMS "
                         "(0.04 mm palm, 0.04 deg joint angles)")  # fmt: skip
    drop_rate: float = Field(0.002, ge=0, le=0.2, description="probability per frame that a dropout starts "
                             "(the frame before is repeated); 0.002 at 50 Hz is one every 10 s")  # fmt: skip
    drop_max_frames: int = Field(3, ge=1, le=25, description="longest dropout, frames (3 = 60 ms at 50 Hz)")


def measure(rng: np.random.Generator, tracks: motion.Tracks, stats: Stats, config: SensorConfig) -> motion.Tracks:
    """`tracks` as the sensor's fit sees them: with band-limited measurement noise."""
    n = len(tracks.angles)
    mm, deg = stats.noise.sensor_mm * 1e-3 * config.noise, np.radians(stats.noise.sensor_deg) * config.noise
    pos = tracks.pos + motion.band_noise(rng, n, 3, mm, SENSOR_BAND_HZ)
    rots = rot.rotvec_to_matrix(motion.band_noise(rng, n, 3, deg, SENSOR_BAND_HZ)) @ tracks.rot
    angles = tracks.angles + motion.band_noise(rng, n, hand.NUM_ANGLES, deg, SENSOR_BAND_HZ)
    return motion.Tracks(angles, pos, rots)


def dropouts(rng: np.random.Generator, n: int, config: SensorConfig) -> np.ndarray:
    """(n,) bool: frames the sensor drops (each then repeats the one before). Frame 0 is never dropped."""
    dropped = np.zeros(n, bool)
    starts = np.flatnonzero(rng.random(n) < config.drop_rate)
    lengths = rng.integers(1, config.drop_max_frames + 1, len(starts))
    for s, k in zip(starts, lengths):
        dropped[max(s, 1) : s + k] = True
    return dropped


def repeat_dropped(frames: np.ndarray, dropped: np.ndarray) -> np.ndarray:
    """`frames` (T, 20, 7) with each dropped frame replaced by the last delivered one."""
    out = frames.copy()
    for t in np.flatnonzero(dropped):
        out[t] = out[t - 1]  # in time order, so a run of drops repeats the last frame delivered
    return out
