"""The synthetic hand (edge.synth) as a source: a synthetic operator performing the 17 gestures between stretches of
natural motion, seen by a noisy sensor, for demos and tests with no sensor and no recording at hand. Same seed, same
frames, same timestamps.

The config is edge.synth's own SynthConfig (the operator, gestures, motion, sensor: its knobs stay in one place)
plus what only a live source needs: the seed, the pace, and how long to stream.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator
from typing import Any

from pydantic import Field

from edge.synth.sequence import FRAME_US, SynthConfig, stream
from edge.runtime.base import Pacer, Sample, check_frame
from edge.runtime.replay import DEFAULT_MAX_GAP_S

log = logging.getLogger(__name__)


class SyntheticConfig(SynthConfig):  # carries type = "synthetic", the source union's discriminator
    seed: int = Field(0, ge=0, description="the operator's and the stream's seed: the same seed gives the same frames")
    speed: float = Field(1.0, ge=0, le=100, description="1 at the generator's 50 Hz, 0 as fast as frames are taken")
    duration_s: float | None = Field(None, gt=0, description="s of sensor time to stream; None streams until stopped")


class SyntheticSource:
    drops = 0
    nominal_rate_hz = 1e6 / FRAME_US  # 50 Hz, the rate of the statistics the hand is built from

    def __init__(self, cfg: SyntheticConfig, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep, max_gap_s: float = DEFAULT_MAX_GAP_S):
        self.cfg = cfg
        self._clock, self._sleep, self._max_gap_s = clock, sleep, max_gap_s

    def __enter__(self) -> "SyntheticSource":
        pace = "as fast as possible" if self.cfg.speed == 0 else f"at {self.cfg.speed:g}x real time"
        log.info("Opened synthetic operator stream (seed %d, %s, %s)", self.cfg.seed,
                 "endless" if self.cfg.duration_s is None else f"{self.cfg.duration_s:g} s", pace)
        return self

    def __exit__(self, *exc: Any) -> None:
        pass

    def describe(self) -> dict[str, Any]:
        return {"type": "synthetic", "seed": self.cfg.seed}

    def samples(self) -> Iterator[Sample]:
        pacer = Pacer(self.cfg.speed, self._max_gap_s, self._clock, self._sleep)
        limit_us = None if self.cfg.duration_s is None else self.cfg.duration_s * 1e6
        for joints, t_us in stream(self.cfg, seed=self.cfg.seed):
            if limit_us is not None and t_us > limit_us:
                return
            due = pacer.wait(int(t_us))
            yield Sample(int(t_us), check_frame(joints, "edge.synth.stream"), due)
