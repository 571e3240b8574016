"""The Leap sensor's replay twin: a SHREC'21 sequence file or one of our recordings, played at the recorded rate,
at a multiple of it, or as fast as the consumer takes frames.

SHREC'21 files carry no timestamps; they were captured at 50 Hz, so frame i is stamped i x 20000 us. Our recordings
(edge.runtime.recording) carry the sensor's own timestamps and "no hand" markers, and replay follows them exactly.
Replay hands on every frame as the file holds it, tracking glitches too: the runtime loop drops those for every
source alike (edge.glitch), as the live sensor's.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field

from edge import shrec
from edge.config import Config
from edge.runtime import recording
from edge.runtime.base import Pacer, Sample
from edge.runtime.resample import ResampleConfig

log = logging.getLogger(__name__)
DEFAULT_MAX_GAP_S = ResampleConfig().max_gap_ms / 1e3  # a gap the resampler resets on is never slept through


class ReplayConfig(Config):
    type: Literal["replay"] = "replay"
    input: Path = Field(description="a SHREC'21 sequence file (<id>.txt) or a gesturelink recording (.jsonl)")
    speed: float = Field(
        1.0, ge=0, le=100, description="1 plays at the recorded rate, 2 twice as fast; 0 as fast as frames are taken"
    )
    frame_rate_hz: float = Field(
        shrec.FRAME_RATE_HZ, gt=0, le=1000, description="Hz; stamps SHREC'21 files, which carry no timestamps"
    )


class ReplaySource:
    """Plays a file. `clock` and `sleep` are injectable so tests check the schedule without waiting on it."""

    drops = 0  # a file never drops frames

    def __init__(self, cfg: ReplayConfig, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep, max_gap_s: float = DEFAULT_MAX_GAP_S):
        self.cfg = cfg
        self._clock, self._sleep, self._max_gap_s = clock, sleep, max_gap_s
        self.nominal_rate_hz: float | None = None
        self._times: np.ndarray | None = None

    def __enter__(self) -> "ReplaySource":
        self._times, self._joints, self._present, self._mirrored, self.nominal_rate_hz = load(self.cfg)
        pace = "as fast as possible" if self.cfg.speed == 0 else f"at {self.cfg.speed:g}x the recorded rate"
        span_s = (self._times[-1] - self._times[0]) / 1e6
        log.info("Opened replay %s: %d frames over %.1f s, playing %s", self.cfg.input, len(self._times), span_s, pace)
        return self

    def __exit__(self, *exc: Any) -> None:
        self._times = None

    def describe(self) -> dict[str, Any]:
        return {"type": "replay", "input": str(self.cfg.input)}

    def samples(self) -> Iterator[Sample]:
        assert self._times is not None, "use ReplaySource as a context manager"
        times, joints, present = self._times, self._joints, self._present
        pacer = Pacer(self.cfg.speed, self._max_gap_s, self._clock, self._sleep)
        for i in range(len(times)):
            due = pacer.wait(int(times[i]))  # the moment this frame would have left the sensor, on our clock
            yield Sample(int(times[i]), joints[i] if present[i] else None, due, bool(self._mirrored[i]))


def load(cfg: ReplayConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float | None]:
    """(times_us, joints, present, mirrored, nominal rate) of a SHREC'21 sequence or a recording, by content."""
    path = cfg.input
    if recording.is_recording(path):
        rec = recording.read_recording(path)
        return rec.times_us, rec.joints, rec.present, rec.mirrored, rec.header.get("frame_rate_hz")
    frames = shrec.read_sequence(path)  # an InputError naming the line and field if it is neither
    times = shrec.frame_times_us(len(frames), cfg.frame_rate_hz)
    return times, frames, np.ones(len(frames), dtype=bool), np.zeros(len(frames), dtype=bool), cfg.frame_rate_hz
