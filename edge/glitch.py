"""Tracking glitches: frames of finite, in-range numbers that no hand can have made. A glitch is dropped like a
frame the sensor never sent, counted, and never a reason to refuse a file or stop a stream; only a file that is
mostly glitches is refused. The one place the rule lives: the SHREC'21 and recording readers count with it, and
`detect`, replay, the synthetic hand and the live Leap (the runtime loop) drop with it.

A frame is a glitch when
- reach: a joint is farther than REACH_M from the sensor (edge.frames' origin in the training frame);
- jump: the palm is farther from the last frame kept than MAX_PALM_SPEED_M_S x the time between them +
  JUMP_SLACK_M, and the stream comes back (a spike). A speed, not a distance per frame, so the rule is the same at
  15 and at 120 Hz. When the hand stays where it jumped to for CONFIRM_FRAMES frames, it was the tracker finding
  the hand again after holding a stale pose (SHREC'21's training files do this a few times): those frames are all
  kept, handed on late, not dropped.
The stream is the same after a dropped frame as after a lost one: the resampler interpolates across the hole or,
past its gap limit, resets the window. So the events found with glitches are those found with the glitch frames
deleted.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from edge import frames
from edge.errors import InputError
from edge.skeleton import JOINTS

# No Leap model tracks a hand farther than about 1.1 m, but a file's sensor is only where edge.frames guesses it
# (20 cm below the resting hand): the training hands reach 0.71 m from that guess, their uncorrected mirror image
# 1.29 m, and SHREC'21's world origin, where hand-made test sequences sit, is 2.24 m away. A tracker that lost the
# hand puts it metres off (14.8 m in a public SHREC'21 file).
REACH_M = 3.0
# Gestures peak near 4 m/s (training 99.99th percentile: 3.8 m/s); 10 m/s is a boxer's punch. It keeps a 1 m jump a
# glitch down to a Leap's slowest 15 fps (0.72 m allowed per frame there, 0.25 m at 50 Hz, 0.13 m at 120 Hz).
MAX_PALM_SPEED_M_S = 10.0
JUMP_SLACK_M = 0.05  # a tracker's re-fit of the hand, allowed on top of the speed between two close timestamps
CONFIRM_FRAMES = 3  # frames in a row at the new place that make a jump the hand found again, not a spike
# A working tracker glitches about twice in 120,000 frames; one frame in twenty is not a recording of a hand.
MAX_FILE_SHARE = 0.05
KEEP = 100  # glitches remembered for the summaries (all are counted)
SENSOR_ORIGIN_M = frames.sensor_frame().origin_m  # the same for every mounting and either hand

T = TypeVar("T")


@dataclass(frozen=True)
class Glitch:
    frame: int  # 1-based place in the stream: a SHREC'21 file's frame number, a recording's frame (its line - 1)
    time_us: float  # sensor time
    why: str

    def __str__(self) -> str:
        return f"frame {self.frame}: {self.why}"


def impossible(joints: np.ndarray) -> str | None:
    """Why one (20, >=3) frame has a joint beyond the sensor's reach, or None when it has none."""
    return _why(np.asarray(joints, dtype=np.float64)[:, :3]) if _flagged(joints[None]).any() else None


def _flagged(joints: np.ndarray) -> np.ndarray:
    """(T,) bool of (T, 20, >=3) frames that break the reach rule (squared distances: no roots)."""
    d = np.asarray(joints[..., :3], dtype=np.float64) - SENSOR_ORIGIN_M
    return np.einsum("tjk,tjk->tj", d, d).max(axis=1) > REACH_M**2


def _why(p: np.ndarray) -> str:
    far = np.linalg.norm(p - SENSOR_ORIGIN_M, axis=-1)
    j = 0 if far[0] > REACH_M else int(np.argmax(far))  # the palm when it is out: the hand, not one finger
    return f"{JOINTS[j]} {far[j]:.1f} m from the sensor (reach {REACH_M:g} m)"


def _excess(a: tuple[float, tuple[float, ...]], b: tuple[float, tuple[float, ...]]) -> float:
    """The palm's move from `a` to `b` (time us, position m) as a share of what the jump rule allows (> 1: a jump)."""
    dt_s = max(0.0, b[0] - a[0]) / 1e6
    return math.dist(a[1], b[1]) / (MAX_PALM_SPEED_M_S * dt_s + JUMP_SLACK_M)


class GlitchFilter(Generic[T]):
    """Push a stream's items in order with their time and joints (None: no hand, or no sensor); get back the items
    to hand on, in order. Glitch frames never come back; a jump's frames come back late if the hand stays there."""

    def __init__(self) -> None:
        self.count = 0
        self.glitches: list[Glitch] = []  # the first KEEP
        self._frame = 0
        self._ref: tuple[float, tuple[float, ...]] | None = None  # (time, palm) of the last frame handed on
        self._pending: list[tuple[T, Glitch, tuple[float, tuple[float, ...]]]] = []  # a jump's frames, not yet decided

    def push(self, item: T, time_us: float, joints: np.ndarray | None) -> list[T]:
        return self._push(item, time_us, joints, None if joints is None else impossible(joints))

    def _push(self, item: T, time_us: float, joints: np.ndarray | None, why: str | None) -> list[T]:
        self._frame += 1
        if joints is None:  # the hand (or the sensor) is gone: a jump not yet confirmed was the tracker failing
            self._drop_pending()
            self._ref = None
            return [item]
        if why is not None:
            self._count(Glitch(self._frame, time_us, why))
            return []
        here = (float(time_us), tuple(joints[0, :3].tolist()))
        if self._ref is None or (not self._pending and _excess(self._ref, here) <= 1.0):
            return self._keep(item, here)
        if not self._pending:
            return self._hold(item, here)
        back, stay = _excess(self._ref, here), _excess(self._pending[-1][2], here)
        if back <= 1.0 and back <= stay:  # back where it was: the held frames were a spike
            self._drop_pending()
            return self._keep(item, here)
        if stay > 1.0:  # jumped again: the held frames were a spike, this may start another
            self._drop_pending()
            return self._hold(item, here)
        self._pending.append((item, Glitch(self._frame, time_us, self._pending[0][1].why), here))
        if len(self._pending) < CONFIRM_FRAMES:
            return []
        out = [it for it, _, _ in self._pending]  # the hand is there: found again after a stale pose
        self._ref, self._pending = self._pending[-1][2], []
        return out

    def finish(self) -> None:
        """The stream ended: a jump not yet confirmed is counted as a glitch."""
        self._drop_pending()

    def _keep(self, item: T, here: tuple[float, tuple[float, ...]]) -> list[T]:
        self._ref = here
        return [item]

    def _hold(self, item: T, here: tuple[float, tuple[float, ...]]) -> list[T]:
        dist = math.dist(here[1], self._ref[1])
        dt_ms = max(0.0, here[0] - self._ref[0]) / 1e3
        speed = f", {dist / dt_ms * 1e3:.0f} m/s" if dt_ms > 0 else ""
        why = f"palm jumped {dist:.2f} m in {dt_ms:.0f} ms{speed} (limit {MAX_PALM_SPEED_M_S:g} m/s)"
        self._pending = [(item, Glitch(self._frame, here[0], why), here)]
        return []

    def _drop_pending(self) -> None:
        for _, g, _ in self._pending:
            self._count(g)
        self._pending = []

    def _count(self, g: Glitch) -> None:
        self.count += 1
        if len(self.glitches) < KEEP:
            self.glitches.append(g)


def summary(count: int, glitches: Sequence[object], show: int = 3) -> str:
    """'2 glitch frames dropped (frame 1203: palm 14.8 m from the sensor ...; frame 1204: ...)', or '' for none;
    `glitches` are the first ones, each shown as str() gives it."""
    if not count:
        return ""
    listed = "; ".join(map(str, glitches[:show])) + (f"; and {count - show} more" if count > show else "")
    return f"{count} glitch frame{'s' * (count != 1)} dropped ({listed})"


def check_file(path: object, times_us: np.ndarray, joints: np.ndarray, present: np.ndarray,
               line_of: Callable[[int], int] = lambda frame: frame) -> GlitchFilter[None]:
    """A whole file's glitches, counted by the streaming rule; more than MAX_FILE_SHARE of its frames with a hand
    is an InputError naming the count and the first one's line (`line_of` maps a frame number to its line)."""
    found: GlitchFilter[None] = GlitchFilter()
    bad = _flagged(joints) & present
    for t, frame, has, flagged in zip(times_us.tolist(), joints, present.tolist(), bad.tolist()):
        found._push(None, t, frame if has else None, _why(frame[:, :3].astype(np.float64)) if flagged else None)
    found.finish()
    hands = int(np.count_nonzero(present))
    if found.count > MAX_FILE_SHARE * hands:
        first = found.glitches[0]
        raise InputError(path, f"{found.count} of {hands} frames with a hand are tracking glitches, more than "
                               f"{MAX_FILE_SHARE:.0%}: not a recording of a hand (first: {first.why})",
                         line=line_of(first.frame))
    return found
