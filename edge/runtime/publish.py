"""The station's face on the plant network: gesture events, a heartbeat, optional window scores and hand frames, a
liveliness token and a status queryable, all under gesturelink/<cell>/<station>/ (edge.wire owns the keys and the messages).

Nothing here may stall the loop: the gesture, score and hand publishers drop under congestion rather than block, and the
status queryable's callback, which runs on a Zenoh thread, only copies the reply the loop last prepared. Two things
are different on purpose:

- a hold gesture (`urgent`, CROSS by default) goes out on the hold lane, its own key (.../hold) and publisher:
  Zenoh priority REAL_TIME, express, and blocking rather than dropping under congestion, so no other traffic of
  this box or of the network delays or drops the one message that stops the arm, and the controller reads it from
  a queue that no gesture traffic can fill;
- the heartbeat is sent by its own thread at a fixed rate, as long as the loop is not stuck inside a frame: the
  controller's deadman holds this station's task when the heartbeat falls silent (a frozen box, a hung process, a
  pulled cable), so silence must mean trouble and nothing else.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from contextlib import ExitStack
from typing import Any

import zenoh
from pydantic import Field, field_validator

from edge import bus, vocabulary, wire
from edge.config import Config

log = logging.getLogger(__name__)

NO_SENSOR_S = 0.5  # no frame for this long: the heartbeat says "no_sensor" (a Leap streams 60-120 frames a second)
UNMATCHED_WARN_EVERY_S = 5.0  # while no controller subscribes, say so this often


class PublishConfig(Config):
    scores: bool = Field(False, description="also publish every window's 18 probabilities on .../scores")
    hand: bool = Field(False, description="also publish the sensor's hand, downsampled, on .../hand (the operator "
                                          "display's 'what the sensor sees'); off: an edge box sends only what it must")
    hand_rate_hz: float = Field(25.0, gt=0, le=120, description="hand frames per second of sensor time on .../hand: "
                                                                "25 Hz draws smoothly at a fifth of the bytes of 120")
    status_every_s: float = Field(
        1.0, gt=0, le=60, description="s between refreshes of the status reply (percentiles cost ~0.3 ms to compute)"
    )
    wait_for_subscriber_s: float = Field(
        0.0, ge=0, le=600,
        description="s to wait for a ready controller (its token gesturelink/<cell>/cobot/*/ready) subscribed to the "
                    "gestures before reading the source (replays: lose no early event, and send none it takes stale)",
    )
    heartbeat_period_s: float = Field(
        0.05, ge=0.01, le=1.0,
        description="s between heartbeats on .../heartbeat. Safety: the controller's deadman limit (250 ms by "
                    "default) must be several periods, so one lost heartbeat never holds the arm")
    stall_s: float = Field(
        1.0, gt=0, le=30,
        description="s the loop may spend on one frame before the heartbeat stops (a hung model or a deadlock "
                    "then looks like a frozen box to the controller, which holds)")
    urgent: list[str] = Field(
        default_factory=lambda: ["CROSS"],
        description="gestures sent on the hold lane (Zenoh priority REAL_TIME, express, never dropped): must include "
                    "the controller's hold gesture (its grammar.hold)")

    @field_validator("urgent")
    @classmethod
    def _known(cls, v: list[str]) -> list[str]:
        return [vocabulary.check_gesture(name) for name in v]


class Health:
    """What the loop tells the heartbeat thread: when it last got a frame, whether it had a hand, and whether it is
    inside a frame now. Plain attribute writes from the loop, reads from the heartbeat thread (GIL-atomic)."""

    def __init__(self) -> None:
        self.started = time.monotonic()
        self.last_frame: float | None = None
        self.hand = False
        self.busy_since: float | None = None
        self._frames: deque[float] = deque(maxlen=1024)

    def frame(self, has_hand: bool) -> None:
        now = time.monotonic()
        self.last_frame, self.hand, self.busy_since = now, has_hand, now
        self._frames.append(now)

    def done(self) -> None:
        self.busy_since = None

    def sensor(self, now: float) -> str:
        if self.last_frame is None:
            return "starting" if now - self.started < NO_SENSOR_S else "no_sensor"
        if now - self.last_frame > NO_SENSOR_S:
            return "no_sensor"
        return "ok" if self.hand else "no_hand"

    def frame_rate(self, now: float) -> float:
        return float(sum(1 for t in list(self._frames) if now - t <= 1.0))

    def stalled(self, now: float, limit_s: float) -> bool:
        busy = self.busy_since
        return busy is not None and now - busy > limit_s


class StationBus:
    """Declares everything on enter and undeclares it, in reverse, on exit (then closes the session)."""

    def __init__(self, zenoh_cfg: bus.ZenohConfig, cell: str, station: str, cfg: PublishConfig):
        self.zenoh_cfg, self.cell, self.station, self.cfg = zenoh_cfg, cell, station, cfg
        self.keys = {t: wire.station_key(cell, station, t) for t in wire.RUNTIME_TOPICS}
        self.health = Health()
        self.counters = {"heartbeats": 0, "unmatched_events": 0}
        self.status = bus.PreparedReply(self.keys["status"])
        self._stack: ExitStack | None = None
        self._scores: zenoh.Publisher | None = None
        self._hand: zenoh.Publisher | None = None
        self._stop = threading.Event()
        self._matched = False
        self._unmatched_warned = 0.0
        self.model_check: str | None = None  # the loaded model's check (edge.model.ModelCheck.short), for heartbeats

    def __enter__(self) -> "StationBus":
        with ExitStack() as stack:
            session = self.session = stack.enter_context(bus.open_session(self.zenoh_cfg))
            log.info("Declaring publisher on '%s'", self.keys["gesture"])
            # Reliable, high priority, sent at once: events are rare and each is an operator's command.
            self._gesture = stack.enter_context(session.declare_publisher(
                self.keys["gesture"], encoding=bus.JSON, congestion_control=zenoh.CongestionControl.DROP,
                priority=zenoh.Priority.INTERACTIVE_HIGH, express=True, reliability=zenoh.Reliability.RELIABLE))
            log.info("Declaring hold-lane publisher on '%s' (REAL_TIME, express, blocking) for %s",
                     self.keys["hold"], ", ".join(self.cfg.urgent) or "nothing")
            self._hold = stack.enter_context(session.declare_publisher(
                self.keys["hold"], encoding=bus.JSON, congestion_control=zenoh.CongestionControl.BLOCK,
                priority=zenoh.Priority.REAL_TIME, express=True, reliability=zenoh.Reliability.RELIABLE))
            stack.enter_context(self._gesture.declare_matching_listener(self._on_matching))
            log.info("Declaring publisher on '%s' (every %.0f ms)", self.keys["heartbeat"],
                     self.cfg.heartbeat_period_s * 1e3)
            # the deadman's evidence: a heartbeat dropped under congestion would look like a frozen box, so it
            # travels like a hold (REAL_TIME, blocking its own thread, never the loop, rather than dropping)
            self._heartbeat = stack.enter_context(session.declare_publisher(
                self.keys["heartbeat"], encoding=bus.JSON, congestion_control=zenoh.CongestionControl.BLOCK,
                priority=zenoh.Priority.REAL_TIME, express=True, reliability=zenoh.Reliability.RELIABLE))
            if self.cfg.scores:
                log.info("Declaring publisher on '%s'", self.keys["scores"])
                self._scores = stack.enter_context(session.declare_publisher(
                    self.keys["scores"], encoding=bus.JSON, congestion_control=zenoh.CongestionControl.DROP,
                    priority=zenoh.Priority.DATA_LOW))
            if self.cfg.hand:
                log.info("Declaring publisher on '%s' (%.0f Hz)", self.keys["hand"], self.cfg.hand_rate_hz)
                # a picture for people: the newest frame matters, a late one is worthless, so drop and never block
                self._hand = stack.enter_context(session.declare_publisher(
                    self.keys["hand"], encoding=bus.JSON, congestion_control=zenoh.CongestionControl.DROP,
                    priority=zenoh.Priority.DATA_LOW, reliability=zenoh.Reliability.BEST_EFFORT))
            stack.enter_context(self.status.declare(session))
            log.info("Declaring liveliness token on '%s'", self.keys["alive"])
            stack.enter_context(session.liveliness().declare_token(self.keys["alive"]))
            beat = threading.Thread(target=self._beat, name="heartbeat", daemon=True)
            beat.start()
            stack.callback(beat.join, 2.0)
            stack.callback(self._stop.set)
            self._stack = stack.pop_all()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._stack is not None:
            optional = {"scores": self._scores, "hand": self._hand}
            declared = [k for t, k in self.keys.items() if optional.get(t, True) is not None]
            log.info("Undeclaring %s and closing the Zenoh session", ", ".join(f"'{k}'" for k in declared))
            self._stack.close()
            self._stack = None

    # ---- the heartbeat (its own thread) ----------------------------------------------------------------------------

    def _beat(self) -> None:
        period, seq = self.cfg.heartbeat_period_s, 0
        next_at = time.monotonic()
        stalled = False
        while not self._stop.wait(max(0.0, next_at - time.monotonic())):
            next_at += period
            now = time.monotonic()
            if now > next_at + period:  # woke late (the box was frozen): keep the rate, don't burst to catch up
                next_at = now + period
            if self.health.stalled(now, self.cfg.stall_s):
                if not stalled:
                    log.error("Loop stuck on one frame for over %.1f s: heartbeats stop, the controller will hold",
                              self.cfg.stall_s)
                stalled = True
                continue
            stalled = False
            msg = wire.Heartbeat(seq=seq, cell=self.cell, station=self.station, period_ms=period * 1e3,
                                 sensor=self.health.sensor(now), frame_rate_hz=min(1000.0, self.health.frame_rate(now)),
                                 subscribers=self.matched, model_check=self.model_check,
                                 time_us=time.time_ns() // 1000)
            self._heartbeat.put(msg.to_bytes())
            seq += 1
            self.counters["heartbeats"] = seq

    # ---- who listens -----------------------------------------------------------------------------------------------

    def _on_matching(self, status: zenoh.MatchingStatus) -> None:
        """On a Zenoh thread: note and narrate the change; nothing else."""
        self._matched = bool(status.matching)
        if self._matched:
            log.info("A subscriber (the controller) now matches '%s'", self.keys["gesture"])
        else:
            log.warning("NO SUBSCRIBER on '%s': recognised gestures go nowhere until a controller subscribes",
                        self.keys["gesture"])

    @property
    def matched(self) -> bool:
        return self._matched or bool(self._gesture.matching_status.matching)

    def warnings(self) -> list[str]:
        if self.matched:
            return []
        return [f"no subscriber on {self.keys['gesture']}: gestures reach no controller"]

    # ---- status ----------------------------------------------------------------------------------------------------

    def set_status(self, reply: wire.StatusReply) -> None:
        self.status.set(reply.to_bytes())

    # ---- publishing ------------------------------------------------------------------------------------------------

    def publish_gesture(self, event: wire.GestureEvent) -> bool:
        """Put the event (on the hold lane when it is urgent); returns whether a subscriber matched. Unmatched
        events are counted and, every few seconds, said out loud: nobody hearing a gesture is never silent."""
        urgent = event.label in self.cfg.urgent
        pub, key = (self._hold, self.keys["hold"]) if urgent else (self._gesture, self.keys["gesture"])
        matched = bool(pub.matching_status.matching) if urgent else self.matched
        pub.put(event.to_bytes())
        if not matched:
            self.counters["unmatched_events"] += 1
            now = time.monotonic()
            if now - self._unmatched_warned >= UNMATCHED_WARN_EVERY_S:
                self._unmatched_warned = now
                log.warning("Published %s #%d but NO SUBSCRIBER matches '%s' (%d unheard so far)", event.label,
                            event.seq, key, self.counters["unmatched_events"])
        return matched

    def publish_scores(self, scores: wire.WindowScores) -> None:
        if self._scores is not None:
            self._scores.put(scores.to_bytes())

    def publish_hand(self, frame: wire.HandFrame) -> None:
        if self._hand is not None:
            self._hand.put(frame.to_bytes())

    def wait_for_subscriber(self) -> bool:
        """Block up to `wait_for_subscriber_s` until a controller is ready (its liveliness token
        gesturelink/<cell>/cobot/*/ready) and subscribes to the gesture key and to the hold lane. The token, not the
        subscription, says its loop runs: it subscribes seconds before, while its cell loads, and an event sent then
        waits in its queue and arrives stale. Each publisher learns of its subscribers on its own: one that has not
        yet would drop the first event it sends."""
        timeout = self.cfg.wait_for_subscriber_s
        if timeout <= 0:
            return True
        ready_key = wire.cobot_key(self.cell, "*", wire.READY)
        log.info("Waiting up to %.0f s for a ready controller ('%s') subscribed to '%s' and '%s'", timeout, ready_key,
                 self.keys["gesture"], self.keys["hold"])
        ready = threading.Event()

        def on_token(sample: zenoh.Sample) -> None:  # a Zenoh thread: note it, nothing else
            if sample.kind == zenoh.SampleKind.PUT:
                ready.set()

        deadline = time.monotonic() + timeout
        with self.session.liveliness().declare_subscriber(ready_key, on_token, history=True):
            while time.monotonic() < deadline:
                if ready.is_set() and self.matched and self._hold.matching_status.matching:
                    log.info("Controller ready and subscribed to '%s' and '%s'", self.keys["gesture"],
                             self.keys["hold"])
                    return True
                time.sleep(0.02)
        log.warning("No ready controller subscribed to '%s' after %.0f s (token seen: %s); starting anyway",
                    self.keys["gesture"], timeout, ready.is_set())
        return False
