"""The Leap sensor through Ultraleap's Python bindings (the `leap` module of leapc-python-bindings, on LeapC).

The bindings are imported only when this source is chosen: an edge box without a sensor never needs them. The SDK
polls the service on its own thread and calls our listener there, dispatched by event type; the listener only maps
the followed hand into the training frame (edge.frames: tracking mode, the rig's rotation, a left hand mirrored)
and queues it, so a slow loop drops the oldest frames (counted) instead of falling ever further behind the operator.

A lost device or connection queues the "no sensor" marker: the loop resets (an open gesture is closed, never left
hanging) and its status says so until frames come again, which is all a reconnection needs. One hand is followed by
its tracking id until it leaves; the frame it leaves in is "no hand", so two hands are never blended in one window.
A frame where the tracker lost the hand (metres away, or a jump no hand makes) is queued as the service sent it:
the loop drops such glitches for every source alike (edge.glitch) and counts them in its status.
"""

from __future__ import annotations

import importlib
import logging
import queue
import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack
from types import ModuleType
from typing import Any, Literal

from pydantic import Field, field_validator

from edge import frames
from edge.config import Config
from edge.errors import GesturelinkError
from edge.runtime.base import Sample

log = logging.getLogger(__name__)

INSTALL_HINT = (
    "the Leap source needs Ultraleap's Python bindings, which are not on PyPI (`pip install leap` is an unrelated "
    "package): install Ultraleap Hand Tracking (Gemini), clone github.com/ultraleap/leapc-python-bindings, then "
    "`pip install -r requirements.txt`, `python -m build leapc-cffi` and `pip install leapc-cffi/dist/*.tar.gz` "
    "(its prebuilt leapc_cffi covers only some Python versions) and `pip install -e leapc-python-api`"
)
_TRACKING_MODES = {"desktop": "Desktop", "head_mounted": "HMD", "screentop": "ScreenTop"}  # config -> SDK enum name
NO_FRAMES_WARN_S = 2.0  # the service streams even with no hand in view, so silence this long means trouble


class LeapConfig(Config):
    """The Leap source: how the sensor is mounted and which hand drives the recognizer (edge.frames)."""

    type: Literal["leap"] = "leap"
    hand: Literal["right", "left", "any"] = Field(
        "any", description="the operator's hand: right, left (mirrored into the training hand; LEFT and RIGHT "
        "mapped back), or any (the first one seen, followed by id until it leaves); 'first' is read as 'any'",
    )
    tracking_mode: Literal["desktop", "head_mounted", "screentop"] = Field(
        "desktop", description="the mounting: desktop (on the bench, looking up), head_mounted (on a headset, "
        "looking forward), screentop (above a screen, looking down); sets the SDK's tracking mode too",
    )
    rotation_deg: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="deg yaw, pitch, roll of the sensor on its mount, for rigs that are not "
        "square to the operator (edge.frames.rig_rotation); `gesturelink sensor check` says when this is off",
    )
    queue_frames: int = Field(
        8, ge=1, le=100_000, description="frames buffered between the SDK thread and the loop (8 is ~70 ms at 120 "
        "fps); a slower loop drops the oldest",
    )
    background_frames: bool = Field(
        True, description="ask the service for frames while another application has the focus (a headless edge "
        "box never has it)",
    )
    open_timeout_s: float = Field(10.0, gt=0, le=120, description="s to wait for the service when connecting")
    duration_s: float | None = Field(None, gt=0, description="s of sensor time to stream; None streams until stopped")

    @field_validator("hand", mode="before")
    @classmethod
    def _first_is_any(cls, v: Any) -> Any:
        return "any" if v == "first" else v  # the old name; 'any' now follows the hand by id

    @field_validator("rotation_deg")
    @classmethod
    def _small_angles(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if any(abs(a) > 180 for a in v):
            raise ValueError("each angle must be within -180..180 deg")
        return v


def import_leap() -> ModuleType:
    """Ultraleap's `leap` module, or one GesturelinkError saying how to install it (or what is in its place)."""
    try:
        mod = importlib.import_module("leap")
    except Exception as e:  # the bindings raise a bare Exception when the SDK's leapc_cffi is missing
        raise GesturelinkError(f"{INSTALL_HINT} ({type(e).__name__}: {e})") from None
    missing = [a for a in ("Connection", "Listener", "TrackingMode", "HandType") if not hasattr(mod, a)]
    if missing:
        where = getattr(mod, "__file__", None) or "?"
        raise GesturelinkError(f"the `leap` module at {where} is not Ultraleap's bindings (no {', '.join(missing)}); "
                               f"`pip uninstall leap`, then: {INSTALL_HINT}")
    return mod


def hand_side(hand: Any) -> str:
    """"left" or "right" from an SDK hand's type (leap.HandType.Left / .Right)."""
    return "left" if str(getattr(hand.type, "name", hand.type)).lower().endswith("left") else "right"


class HandFollower:
    """Which of a frame's hands drives the recognizer: one hand, by its tracking id, until it leaves."""

    def __init__(self, which: str):
        self.which = which
        self.followed: int | None = None

    def pick(self, hands: list[Any]) -> Any | None:
        if self.followed is not None:
            same = [h for h in hands if h.id == self.followed]
            if same:
                return same[0]
            log.info("Hand %d left the view", self.followed)
            self.followed = None
            return None  # a frame of "no hand" between two hands: the window never mixes them
        fits = [h for h in hands if self.which == "any" or hand_side(h) == self.which]
        if not fits:
            return None
        self.followed = fits[0].id
        log.info("Following the %s hand, id %d", hand_side(fits[0]), self.followed)
        return fits[0]


class LeapSource:
    """Live frames from the Leap service. `module` replaces the real bindings (tests pass a LeapC double)."""

    nominal_rate_hz = None  # the service varies it, 15 to 120 fps, with the tracking load and power mode

    def __init__(self, cfg: LeapConfig, module: ModuleType | None = None):
        self.cfg = cfg
        self._module = module
        self._queue: queue.Queue[Sample] = queue.Queue(maxsize=cfg.queue_frames)
        self._stack: ExitStack | None = None
        self._follower = HandFollower(cfg.hand)
        self._frames = {side: frames.sensor_frame(cfg.tracking_mode, side, cfg.rotation_deg)
                        for side in ("right", "left")}
        self._last_t = 0
        self._lock = threading.Lock()
        self.drops = 0

    def __enter__(self) -> "LeapSource":
        leap = self._module or import_leap()
        self._leap = leap
        source = self

        class _Listener(leap.Listener):  # runs on the SDK's poll thread: map, queue, return
            def on_tracking_event(self, event: Any) -> None:
                source._offer(source.sample(event, time.monotonic()))

            def on_device_lost_event(self, event: Any) -> None:
                source._lost("device lost")

            def on_device_failure_event(self, event: Any) -> None:
                source._lost("device failure")

            def on_connection_lost_event(self, event: Any) -> None:
                source._lost("connection lost")

            def on_device_event(self, event: Any) -> None:
                log.info("Leap device attached")

        self._connection = leap.Connection()
        self._connection.add_listener(_Listener())
        log.info("Opening Leap connection (hand=%s, tracking mode=%s, rotation %s deg)", self.cfg.hand,
                 self.cfg.tracking_mode, self.cfg.rotation_deg)
        stack = ExitStack()
        try:
            stack.enter_context(self._connection.open(auto_poll=True, timeout=self.cfg.open_timeout_s))
            self._connection.set_tracking_mode(getattr(leap.TrackingMode, _TRACKING_MODES[self.cfg.tracking_mode]))
            if self.cfg.background_frames:
                self._set_background_policy(leap)
        except Exception as e:  # no service running, no device: one line, not an SDK traceback
            stack.close()
            raise GesturelinkError(f"cannot open the Leap service: {type(e).__name__}: {e}") from None
        self._stack = stack
        return self

    def _set_background_policy(self, leap: ModuleType) -> None:
        flags = getattr(leap, "PolicyFlag", None) or leap.enums.PolicyFlag
        try:
            self._connection.set_policy_flags([flags.BackgroundFrames], [])
            log.info("Leap policy: background frames on")
        except Exception as e:  # noqa: BLE001 - an old service: frames may stop when another app has the focus
            log.warning("Could not set the Leap background-frames policy (%s: %s)", type(e).__name__, e)

    def __exit__(self, *exc: Any) -> None:
        if self._stack is not None:
            self._stack.close()  # stops the SDK's poll thread and closes the connection
            self._stack = None
            log.info("Closed Leap connection (%d frames dropped)", self.drops)

    def describe(self) -> dict[str, Any]:
        return {"type": "leap", "hand": self.cfg.hand, "tracking_mode": self.cfg.tracking_mode,
                "rotation_deg": list(self.cfg.rotation_deg), "frame": "training (edge.frames)"}

    def sample(self, event: Any, arrival_s: float) -> Sample:
        """A Sample from an SDK tracking event: `event.timestamp` is LeapC's host clock (LeapGetNow), microseconds."""
        hand = self._follower.pick(list(event.hands))
        t = int(event.timestamp)
        with self._lock:
            self._last_t = max(self._last_t, t)
        if hand is None:
            return Sample(t, None, arrival_s)
        side = hand_side(hand)
        return Sample(t, frames.leap_hand_to_joints(hand, self._frames[side]), arrival_s, mirrored=side == "left")

    def _lost(self, why: str) -> None:
        """The "no sensor" marker, stamped on LeapC's clock just after the last frame."""
        now = getattr(self._leap, "get_now", None)
        with self._lock:
            t = self._last_t = max(self._last_t + 1, int(now()) if now else 0)
        self._follower.followed = None
        log.warning("Leap %s: no sensor until frames come again", why)
        self._offer(Sample(t, None, time.monotonic(), lost=why))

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
        first_t: int | None = None
        limit_us = None if self.cfg.duration_s is None else round(self.cfg.duration_s * 1e6)
        while True:
            try:
                sample = self._queue.get(timeout=0.25)  # wakes up regularly so Ctrl-C is never stuck here
            except queue.Empty:
                if time.monotonic() - silent_since > NO_FRAMES_WARN_S:
                    log.warning("No frames from the Leap service for %.0f s (sensor unplugged?)", NO_FRAMES_WARN_S)
                    silent_since = time.monotonic()
                continue
            silent_since = time.monotonic()
            first_t = sample.time_us if first_t is None else first_t
            yield sample
            if limit_us is not None and sample.time_us - first_t >= limit_us:
                return
