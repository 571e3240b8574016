"""Synthetic SHREC'21 sequences: an operator performs 2-5 gestures between stretches of natural non-gesture motion,
seen by a sensor with noise and dropped frames. One seed fixes every frame.

    from edge.synth.sequence import SynthConfig, scripted, sequence, stream
    s = sequence(SynthConfig(), seed=7)                      # s.frames (T, 20, 7) float32, s.intervals
    s = scripted(["TWO", "GRAB", "EXPAND"], gaps_s=[2, 1.5, 4, 2], seed=1)
    for frame, t_us in stream(SynthConfig(), seed=3): ...
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Literal, Sequence

import numpy as np
from pydantic import Field, field_validator, model_validator

from edge import vocabulary
from edge.config import Config
from edge.shrec import Interval
from edge.synth import gestures, hand, motion, sensor
from edge.synth import rotations as rot
from edge.synth.gestures import GestureConfig
from edge.synth.hand import HandConfig
from edge.synth.motion import MotionConfig
from edge.synth.sensor import SensorConfig
from edge.synth import stats as stats_mod
from edge.synth.stats import Stats, sample_quantiles

log = logging.getLogger(__name__)

FRAME_US = 20_000  # 50 Hz, the rate of the statistics and of SHREC'21
_FADE = 50  # frames (1 s) over which one streamed sequence hands over to the next


class SequenceConfig(Config):
    """What a generated sequence holds."""

    gestures_min: int = Field(2, ge=1, le=17, description="fewest gestures per sequence (SHREC'21: 2)")
    gestures_max: int = Field(5, ge=1, le=17, description="most gestures per sequence (SHREC'21: 5)")
    classes: list[str] = Field(default_factory=lambda: list(vocabulary.GESTURE_NAMES),
                               description="the classes to draw from; each at most once per sequence while "
                               "enough remain, as in SHREC'21")  # fmt: skip

    @field_validator("classes")
    @classmethod
    def _known(cls, v: list[str]) -> list[str]:
        unknown = [c for c in v if not vocabulary.is_gesture(c)]
        if unknown or not v:
            raise ValueError(f"unknown classes {unknown}; known: {', '.join(vocabulary.GESTURE_NAMES)}")
        return v

    @model_validator(mode="after")
    def _ordered(self) -> "SequenceConfig":
        if self.gestures_min > self.gestures_max:
            raise ValueError(f"gestures_min {self.gestures_min} > gestures_max {self.gestures_max}")
        return self


class SynthConfig(Config):
    """The synthetic Leap source: an operator, their gestures, their motion, the sensor."""

    type: Literal["synthetic"] = "synthetic"  # the source union's discriminator (leap | replay | synthetic)
    stats: Path | None = Field(None, description="statistics file; default: the packaged edge/synth/stats.json")
    hand: HandConfig = Field(default_factory=HandConfig)
    gestures: GestureConfig = Field(default_factory=GestureConfig)
    motion: MotionConfig = Field(default_factory=MotionConfig)
    sensor: SensorConfig = Field(default_factory=SensorConfig)
    sequence: SequenceConfig = Field(default_factory=SequenceConfig)

    def load_stats(self) -> Stats:
        return stats_mod.load(self.stats or stats_mod.STATS_PATH)


@dataclass(frozen=True)
class Operator:
    """One person at the sensor: their hand, and where and how they rest it."""

    shape: hand.HandShape
    home_pos: np.ndarray  # (3,) m, world
    home_rot: np.ndarray  # (3, 3)


@dataclass(frozen=True)
class Synthesized:
    """A generated sequence: frames as SHREC'21 files carry them, its gestures, and which frames the sensor dropped
    (each repeats the frame before)."""

    frames: np.ndarray  # (T, 20, 7) float32
    intervals: tuple[Interval, ...]  # frames 1-based, end inclusive
    dropped: np.ndarray  # (T,) bool


def operator(rng: np.random.Generator, stats: Stats, config: SynthConfig) -> Operator:
    rest = stats.rest
    home = (np.array(rest.home_mm) + rng.normal(0, rest.home_sd_mm)) * 1e-3
    spread = np.radians(rest.orientation_sd_deg) / np.sqrt(3)  # per axis, so the RMS angle is the measured sd
    home_rot = rot.rotvec_to_matrix(rng.normal(0, spread, 3)) @ rot.quat_to_matrix(np.array(rest.orientation))
    return Operator(hand.person(rng, stats.hand, config.hand), home, home_rot)


def _classes(rng: np.random.Generator, config: SequenceConfig, stats: Stats) -> list[str]:
    counts = {k: v for k, v in stats.layout.gestures_per_sequence.items()
              if config.gestures_min <= k <= config.gestures_max}  # fmt: skip
    if counts:
        n = int(rng.choice(list(counts), p=np.array(list(counts.values())) / sum(counts.values())))
    else:  # a range outside SHREC'21's 2-5: uniform over it
        n = int(rng.integers(config.gestures_min, config.gestures_max + 1))
    pool = config.classes
    return [str(c) for c in rng.choice(pool, n, replace=n > len(pool))]


def _gap_frames(rng: np.random.Generator, stats: Stats, n_gestures: int) -> list[int]:
    """Frames of non-gesture motion before each gesture and after the last, drawn as in SHREC'21."""
    lay = stats.layout
    between = [sample_quantiles(rng, lay.gap_frames) for _ in range(n_gestures - 1)]
    return [int(g) for g in [sample_quantiles(rng, lay.lead_frames), *between, sample_quantiles(rng, lay.tail_frames)]]


def compose(rng: np.random.Generator, op: Operator, labels: Sequence[str], gaps: Sequence[int], stats: Stats,
            config: SynthConfig, frames: Sequence[int | None] | None = None
            ) -> tuple[motion.Tracks, list[Interval]]:  # fmt: skip
    """The hand's motion (before the sensor) for `labels` performed in order, `gaps[i]` frames of non-gesture motion
    before gesture i and `gaps[-1]` after the last."""
    perfs = [gestures.perform(rng, lab, stats, config.gestures, n, config.motion.hold_drift)
             for lab, n in zip(labels, frames or [None] * len(labels))]  # fmt: skip
    starts, t = [], 0
    for gap, p in zip(gaps, perfs):
        starts.append(t + gap)
        t += gap + p.frames
    total = t + gaps[-1]
    tracks = motion.rest_tracks(rng, total, op.home_pos, op.home_rot, stats, config.motion)
    for start, p in zip(starts, perfs):
        gestures.insert(tracks, p, start, gestures.timing(rng, p.label, stats))
    intervals = [Interval(s + 1, s + p.frames, p.label) for s, p in zip(starts, perfs)]
    return motion.add_tremor(rng, tracks, stats, config.motion.tremor), intervals


def observe(rng: np.random.Generator, op: Operator, tracks: motion.Tracks, stats: Stats, config: SynthConfig
            ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Frames (T, 20, 7) float32 the sensor delivers for `tracks`, and which of them it dropped."""
    seen = sensor.measure(rng, tracks, stats, config.sensor)
    frames = hand.forward(op.shape, seen.angles, seen.pos, seen.rot)
    dropped = sensor.dropouts(rng, len(frames), config.sensor)
    return sensor.repeat_dropped(frames, dropped), dropped


def sequence(config: SynthConfig | None = None, seed: int | Sequence[int] = 0) -> Synthesized:
    """One SHREC'21-like sequence: a new operator, 2-5 gestures, gaps and durations drawn as in the real data."""
    config = config or SynthConfig()
    stats = config.load_stats()
    rng = np.random.default_rng(seed)
    op = operator(rng, stats, config)
    labels = _classes(rng, config.sequence, stats)
    tracks, intervals = compose(rng, op, labels, _gap_frames(rng, stats, len(labels)), stats, config)
    frames, dropped = observe(rng, op, tracks, stats, config)
    log.debug("sequence seed %s: %d frames, %s", seed, len(frames), " ".join(iv.label for iv in intervals))
    return Synthesized(frames, tuple(intervals), dropped)


def scripted(labels: Sequence[str], gaps_s: float | Sequence[float] = 2.0, seed: int = 0,
             config: SynthConfig | None = None, durations_s: Sequence[float | None] | None = None
             ) -> Synthesized:  # fmt: skip
    """`labels` performed in this order by one synthetic operator: `gaps_s` seconds of non-gesture motion before
    each gesture and after the last (one number for all, or len(labels) + 1 of them); durations drawn from the
    real ones unless `durations_s` names them (None: drawn)."""
    for lab in labels:
        vocabulary.gesture(lab)  # KeyError naming the known classes
    gaps = [float(gaps_s)] * (len(labels) + 1) if np.isscalar(gaps_s) else [float(g) for g in gaps_s]  # type: ignore
    if len(gaps) != len(labels) + 1:
        raise ValueError(f"gaps_s: {len(labels) + 1} gaps for {len(labels)} gestures (before each, after the last)")
    config = config or SynthConfig()
    stats = config.load_stats()
    rng = np.random.default_rng(seed)
    op = operator(rng, stats, config)
    rate = motion.FRAME_RATE_HZ
    frames = [None if d is None else max(2, round(d * rate)) for d in (durations_s or [None] * len(labels))]
    tracks, intervals = compose(rng, op, labels, [round(g * rate) for g in gaps], stats, config, frames)
    out, dropped = observe(rng, op, tracks, stats, config)
    return Synthesized(out, tuple(intervals), dropped)


def stream_labelled(config: SynthConfig | None = None, seed: int = 0, start_us: int = 0
                    ) -> Iterator[tuple[np.ndarray, int, str]]:  # fmt: skip
    """Endless frames from one operator: (frame (20, 7) float32, timestamp in us, true label or NO_GESTURE).

    Made a sequence at a time; consecutive sequences are cross-faded over `_FADE` frames of rest, so the hand
    never jumps.
    """
    config = config or SynthConfig()
    stats = config.load_stats()
    rng = np.random.default_rng(seed)
    op = operator(rng, stats, config)
    carry: motion.Tracks | None = None
    t = 0
    while True:
        labels = _classes(rng, config.sequence, stats)
        gaps = [max(g, 2 * _FADE) for g in _gap_frames(rng, stats, len(labels))]  # both ends at rest for the fade
        tracks, intervals = compose(rng, op, labels, gaps, stats, config)
        if carry is not None:
            tracks = _crossfade(carry, tracks)
        carry = _tail(tracks, _FADE)
        body = motion.Tracks(tracks.angles[:-_FADE], tracks.pos[:-_FADE], tracks.rot[:-_FADE])
        frames, _ = observe(rng, op, body, stats, config)
        labels_per_frame = np.full(len(frames), vocabulary.NO_GESTURE, dtype=object)
        for iv in intervals:
            labels_per_frame[iv.start - 1 : iv.end] = iv.label
        for frame, label in zip(frames, labels_per_frame):
            yield frame, start_us + t * FRAME_US, str(label)
            t += 1


def stream(config: SynthConfig | None = None, seed: int = 0, start_us: int = 0) -> Iterator[tuple[np.ndarray, int]]:
    """Endless (frame (20, 7) float32, timestamp in us) from one synthetic operator at 50 Hz: a live source."""
    for frame, t_us, _ in stream_labelled(config, seed, start_us):
        yield frame, t_us


def _tail(tracks: motion.Tracks, n: int) -> motion.Tracks:
    return motion.Tracks(tracks.angles[-n:], tracks.pos[-n:], tracks.rot[-n:])


def _crossfade(before: motion.Tracks, after: motion.Tracks) -> motion.Tracks:
    n = len(before.angles)
    w = motion.smoothstep(np.arange(1, n + 1) / n)
    head = motion.Tracks(
        (1 - w[:, None]) * before.angles + w[:, None] * after.angles[:n],
        (1 - w[:, None]) * before.pos + w[:, None] * after.pos[:n],
        motion.slerp(before.rot, after.rot[:n], w),
    )
    return motion.Tracks(*(np.concatenate([h, a[n:]]) for h, a in
                           zip((head.angles, head.pos, head.rot), (after.angles, after.pos, after.rot))))  # fmt: skip
