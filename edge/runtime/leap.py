"""The Leap sensor through Ultraleap's Python bindings (the `leap` module of leapc-python-bindings, on LeapC).

The bindings are imported only when this source is chosen: an edge box without a sensor never needs them. The SDK
polls the service on its own thread and calls our listener there; the listener only maps the chosen hand onto the
20 joints (edge.skeleton.leap_hand_to_joints, mm -> m) and queues it, so a slow loop drops the oldest frames (counted)
instead of falling ever further behind the operator.
"""

from __future__ import annotations

import importlib
import logging
import queue
import time
from collections.abc import Iterator
from contextlib import ExitStack
from types import ModuleType
from typing import Any, Literal

from pydantic import Field

from edge.config import Config
from edge.errors import GesturelinkError
from edge.runtime.base import Sample
from edge.skeleton import leap_hand_to_joints

log = logging.getLogger(__name__)

INSTALL_HINT = (
    "the Leap source needs Ultraleap's Python bindings: install Ultraleap Hand Tracking (Gemini), then "
    "`pip install` leapc-python-bindings from github.com/ultraleap/leapc-python-bindings"
)
_TRACKING_MODES = {"desktop": "Desktop", "head_mounted": "HMD", "screentop": "ScreenTop"}  # config -> SDK enum name
NO_FRAMES_WARN_S = 2.0  # the service streams even with no hand in view, so silence this long means trouble


class LeapConfig(Config):
    type: Literal["leap"] = "leap"
    hand: Literal["left", "right", "first"] = Field(
        "first", description="which hand drives the recognizer; 'first' is the SDK's first tracked hand"
    )
    tracking_mode: Literal["desktop", "head_mounted", "screentop"] = Field(
        "desktop", description="the sensor's mounting: desktop (facing up), head_mounted, screentop (facing the user)"
    )
    queue_frames: int = Field(
        8, ge=1, le=1024, description="frames buffered between the SDK thread and the loop (8 is ~70 ms at 120 fps)"
    )


def import_leap() -> ModuleType:
    """The `leap` module, or one GesturelinkError saying how to install it."""
    try:
        return importlib.import_module("leap")
    except Exception as e:  # the bindings raise a bare Exception when the SDK's leapc_cffi is missing
        raise GesturelinkError(f"{INSTALL_HINT} ({type(e).__name__}: {e})") from None


def pick_hand(hands: list[Any], which: str) -> Any | None:
    """The configured hand from an SDK frame's hands, or None ("no hand")."""
    if which == "first":
        return hands[0] if hands else None
    for h in hands:
        if str(getattr(h.type, "name", h.type)).lower().endswith(which):  # leap.HandType.Left / .Right
            return h
    return None


def sample_from_event(event: Any, which: str, arrival_s: float) -> Sample:
    """A Sample from an SDK tracking event: `event.timestamp` is LeapC's clock in microseconds."""
    hand = pick_hand(list(event.hands), which)
    joints = None if hand is None else leap_hand_to_joints(hand)
    return Sample(int(event.timestamp), joints, arrival_s)


class LeapSource:
    """Live frames from the Leap service. `module` replaces the real bindings (tests build an SDK-shaped fake)."""

    nominal_rate_hz = None  # the service varies it, 15 to 120 fps, with the tracking load and power mode

    def __init__(self, cfg: LeapConfig, module: ModuleType | None = None):
        self.cfg = cfg
        self._module = module
        self._queue: queue.Queue[Sample] = queue.Queue(maxsize=cfg.queue_frames)
        self._stack: ExitStack | None = None
        self.drops = 0

    def __enter__(self) -> "LeapSource":
        leap = self._module or import_leap()
        source = self

        class _Listener(leap.Listener):  # runs on the SDK's poll thread: map, queue, return
            def on_tracking_event(self, event: Any) -> None:
                source._offer(sample_from_event(event, source.cfg.hand, time.monotonic()))

        self._connection = leap.Connection()
        self._connection.add_listener(_Listener())
        log.info("Opening Leap connection (hand=%s, tracking mode=%s)", self.cfg.hand, self.cfg.tracking_mode)
        stack = ExitStack()
        try:
            stack.enter_context(self._connection.open())
            self._connection.set_tracking_mode(getattr(leap.TrackingMode, _TRACKING_MODES[self.cfg.tracking_mode]))
        except Exception as e:  # no service running, no device: one line, not an SDK traceback
            stack.close()
            raise GesturelinkError(f"cannot open the Leap service: {type(e).__name__}: {e}") from None
        self._stack = stack
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._stack is not None:
            self._stack.close()  # stops the SDK's poll thread and closes the connection
            self._stack = None
            log.info("Closed Leap connection (%d frames dropped)", self.drops)

    def describe(self) -> dict[str, Any]:
        return {"type": "leap", "hand": self.cfg.hand, "tracking_mode": self.cfg.tracking_mode}

    def _offer(self, sample: Sample) -> None:
        """Queue a sample; when the loop is behind, drop the oldest, so what it sees next is the freshest."""
        while True:
            try:
                self._queue.put_nowait(sample)
                return
            except queue.Full:
                try:
                    self._queue.get_nowait()
                    self.drops += 1
                except queue.Empty:
                    pass

    def samples(self) -> Iterator[Sample]:
        silent_since = time.monotonic()
        while True:
            try:
                sample = self._queue.get(timeout=0.25)  # wakes up regularly so Ctrl-C is never stuck here
            except queue.Empty:
                if time.monotonic() - silent_since > NO_FRAMES_WARN_S:
                    log.warning("No frames from the Leap service for %.0f s (sensor unplugged?)", NO_FRAMES_WARN_S)
                    silent_since = time.monotonic()
                continue
            silent_since = time.monotonic()
            yield sample
