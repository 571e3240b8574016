"""The controller service on Zenoh: station inputs in, the cobot's commands, state and events out.

    gesturelink controller serve --cell cell1 --cobot arm1 --listen tcp/127.0.0.1:7447 --action-log runs/actions.jsonl

Subscribes:  for each of its stations: .../gesture (GestureEvent), .../hold (the hold lane: a hold GestureEvent or
             keyboard CobotCommand), .../keys (keyboard CobotCommand), .../heartbeat and .../keyboard_heartbeat
             (Heartbeat: the deadman);
             liveliness gesturelink/<cell>/*/alive (history: stations already up are seen at start).
Publishes:   gesturelink/<cell>/cobot/<id>/command, .../state (every state_period_s), .../event.
Queryable:   gesturelink/<cell>/cobot/<id>/status (StatusReply).
Liveliness:  gesturelink/<cell>/cobot/<id>/ready, declared once the loop runs (the runtime waits for it).

The robot (cfg.robot: the simulated cell, or the mock) runs in this process, behind the Robot Protocol, not as a
second process on the command key:
(1) a protective stop reaches the arm as a function call in the same loop iteration, with no network hop to lose
or delay; (2) the controller and the cell share one clock, so the sequencing (next task on "done") never races a
state message; (3) a replay is deterministic. The command key is still published, for observers, loggers and the
KPI scripts. A real arm would be one more robot type, a driver implementing the same Protocol (edge.cell.factory).

Callbacks only copy samples into the inbox (edge.controller.inbox: per-station bounded queues, holds first);
everything else runs on the loop thread. Heartbeats are read right before every deadman check, and the time since
the previous read is passed along: a controller that stalled says so in the hold's reason.
"""

from __future__ import annotations

import logging
import threading
import time
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import zenoh

from edge import bus, wire
from edge.cell.factory import open_robot
from edge.cellspec import deadman_problem
from edge.controller.config import ControllerConfig
from edge.controller.grammar import Output
from edge.controller.inbox import BEATS, Inbox, Item
from edge.controller.loop import ActionLog, ControlLoop
from edge.timing import StageTimer

log = logging.getLogger(__name__)

MAX_CATCH_UP_STEPS = 24  # after a stall, run at most 0.1 s of physics at once rather than spiral
STATUS_EVERY_S = 1.0  # refresh of the status reply (recent-window percentiles: a fraction of a millisecond)
MALFORMED_LOG_EVERY_S = 5.0  # a malformed heartbeat stream is said once in a while, not 20 times a second
# no station message comes near this: a larger one is dropped by Zenoh before it is reassembled in memory
MAX_MESSAGE_BYTES = 65_536


class ControllerService:
    def __init__(self, cfg: ControllerConfig, action_log: str | Path | None = None):
        self.cfg = cfg
        self.keys = {t: wire.cobot_key(cfg.cell, cfg.cobot, t) for t in (*wire.COBOT_TOPICS, wire.READY)}
        self.inbox = Inbox(cfg.cell, cfg.robot.stations, cfg.inbox_size, cfg.lane_budget, cfg.hold_budget,
                           cfg.max_payload_bytes)
        self.timer = StageTimer()
        # the grammar counts what it decided (accepted, rejected, stale, duplicate, malformed, ...); these count traffic
        self.counters: dict[str, int] = {"gestures": 0, "holds": 0, "keys": 0, "heartbeats": 0, "commands": 0, "events": 0,
                                         "late_steps": 0, "malformed_heartbeats": 0}
        self._malformed_logged = 0.0
        # (station, source) -> (the heartbeat period it promised, ms, what is wrong with the deadman for it, or None)
        self._periods: dict[tuple[str, str], tuple[str, str | None]] = {}
        self._alog = ActionLog(action_log)
        self.status = bus.PreparedReply(self.keys["status"])
        self._stack: ExitStack | None = None
        self._t0 = time.monotonic()
        self._beats_read = time.monotonic()  # when the heartbeats were last read (Grammar.tick's stalled_us)

    def __enter__(self) -> ControllerService:
        with ExitStack() as stack:
            # the size bound first, so that a config's own cfg entries (applied after) may still change it
            zcfg = self.cfg.zenoh.model_copy(update={"cfg": [f"transport/link/rx/max_message_size:{MAX_MESSAGE_BYTES}",
                                                             *self.cfg.zenoh.cfg]})
            session = stack.enter_context(bus.open_session(zcfg))
            self.session = session
            self.inbox.declare(session, stack, log)
            self.pub = {}
            for topic in ("command", "state", "event"):
                log.info("Declaring publisher on '%s'", self.keys[topic])
                # commands and events are rare and each matters: reliable, high priority, sent at once, and never
                # dropped under congestion (a 10-minute soak on a starved box lost one command with DROP)
                urgent = topic != "state"
                self.pub[topic] = stack.enter_context(session.declare_publisher(
                    self.keys[topic], encoding=bus.JSON, reliability=zenoh.Reliability.RELIABLE, express=urgent,
                    priority=zenoh.Priority.INTERACTIVE_HIGH if urgent else zenoh.Priority.DATA,
                    congestion_control=zenoh.CongestionControl.BLOCK if urgent else zenoh.CongestionControl.DROP))
            stack.enter_context(self.status.declare(session))
            self.cell = open_robot(self.cfg.robot)
            stack.callback(self.cell.close)
            stack.callback(self._alog.close)
            self.loop = ControlLoop(self.cfg, self.cell, self._alog)
            self._stack = stack.pop_all()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._stack is not None:
            log.info("Undeclaring %s and closing the Zenoh session", ", ".join(self.keys.values()))
            self._stack.close()
            self._stack = None

    # ---- the loop --------------------------------------------------------------------------------------------------

    def run(self, duration_s: float | None = None, stop: threading.Event | None = None) -> dict[str, Any]:
        """Serve until `stop` is set, `duration_s` has passed or Ctrl-C; the physics keeps pace with the wall
        clock. Returns the counters and the per-stage latency summary (also when interrupted)."""
        dt, steps, t0 = self.cfg.robot.time_step_s, 0, time.monotonic()
        next_state = next_status = t0
        end = float("inf") if duration_s is None else t0 + duration_s
        # only now, with the cell loaded and the loop about to read the inbox: an input sent on seeing the token is
        # taken fresh, where one sent on seeing the subscribers (declared seconds earlier) would wait and go stale
        log.info("Declaring liveliness token on '%s' (the controller is ready)", self.keys[wire.READY])
        ready = self.session.liveliness().declare_token(self.keys[wire.READY])
        try:
            while not (stop is not None and stop.is_set()) and time.monotonic() < end:
                started = time.perf_counter()
                if self._drain():  # timed when there was something: most looks find the inbox empty
                    self.timer.add("receive", time.perf_counter() - started)
                due = int((time.monotonic() - t0) / dt) - steps
                if due > MAX_CATCH_UP_STEPS:  # fell behind the wall clock: let the simulation run slower instead
                    t0 += (due - MAX_CATCH_UP_STEPS) * dt
                    self.counters["late_steps"] += due - MAX_CATCH_UP_STEPS
                    due = MAX_CATCH_UP_STEPS
                if due > 0:
                    with self.timer.section("act"):
                        for _ in range(due):
                            self._urgent()
                            stalled_us = self._read_beats()  # the deadman checks heartbeats read just now
                            self._publish(self.loop.step(_now_us(), stalled_us))
                            steps += 1
                if time.monotonic() >= next_state:
                    next_state += self.cfg.state_period_s
                    self.pub["state"].put(self.loop.state_message(_now_us()).to_bytes())
                if time.monotonic() >= next_status:
                    next_status += STATUS_EVERY_S
                    self._prepare_status()
                # until the next physics step, but no longer than input_poll_s: what arrives meanwhile is taken
                # (and a command issued) on the next iteration, not a whole step late
                time.sleep(max(0.0, min(self.cfg.input_poll_s, t0 + (steps + 1) * dt - time.monotonic())))
        except KeyboardInterrupt:
            log.info("interrupted")
        finally:
            ready.undeclare()
            log.info("served %.1f s; stage latency:\n%s", time.monotonic() - t0, self.timer.format())
        return self.summary()

    def summary(self) -> dict[str, Any]:
        oversize = {f"oversize_{q}": n for q, n in self.inbox.oversize.items()}
        return {**self.counters, "oversize": sum(self.inbox.oversize.values()), **oversize,
                **self.loop.snapshot().counters, "latency_ms": self.timer.summary_ms()}

    def _drain(self) -> int:
        """Holds and liveliness first, then each station's inputs in turn; how many. (Heartbeats: `_read_beats`.)"""
        first, rest = self.inbox.take()
        for item in first:
            self._item(item)
        for item in rest:
            self._urgent()
            self._item(item)
        return len(first) + len(rest)

    def _read_beats(self) -> int:
        """Read the heartbeats waiting now; how long since they were last read, us (a stall of this loop)."""
        for item in self.inbox.beats():
            self._heartbeat(item)
        now = time.monotonic()
        gap, self._beats_read = now - self._beats_read, now
        return round(gap * 1e6)

    def _urgent(self) -> None:
        """Holds (and liveliness changes) that arrived while this iteration was busy: now, not next iteration."""
        for item in self.inbox.take_urgent():
            self._item(item)

    def _item(self, item: Item) -> None:
        if item.refused is not None:
            self.counters["keys" if item.topic == "keys" else "gestures" if item.topic == "gesture" else "holds"] += 1
            log.warning("rejected oversized message: %s", item.refused)
            self._publish(self.loop.on_malformed(item.key, item.refused, _now_us()))
        elif item.topic == "alive":
            self._liveliness(item.key, item.kind, _now_us())
        else:
            self._input(item.topic, item.key, item.payload, _now_us(), item.arrival_us)

    def _heartbeat(self, item: Item) -> None:
        self.counters["heartbeats"] += 1
        source = BEATS[item.topic]
        try:
            _, station, _ = wire.parse_station_key(item.key)
            if item.refused is not None:
                raise wire.WireError(item.refused)
            hb = wire.decode(wire.Heartbeat, item.payload, item.key)
            if hb.station != station or hb.cell != self.cfg.cell or hb.source != source:
                raise wire.WireError(f"{item.key}: Heartbeat of the {hb.source} for {hb.cell}/{hb.station} on this key")
        except wire.WireError as e:
            self.counters["malformed_heartbeats"] += 1
            if time.monotonic() - self._malformed_logged > MALFORMED_LOG_EVERY_S:
                self._malformed_logged = time.monotonic()
                log.warning("ignored malformed heartbeat (%d so far): %s", self.counters["malformed_heartbeats"], e)
            return
        self._check_period(station, source, hb.period_ms)
        self._publish(self.loop.on_heartbeat(station, hb.sensor != "no_sensor", item.arrival_us, source))

    def _check_period(self, station: str, source: str, period_ms: float) -> None:
        """The deadman against the period each heartbeat promises: too few periods, and one late heartbeat holds
        the arm. Said loudly once per station, source and period (and in the status while it lasts)."""
        who = (station, source)
        key = f"{period_ms:g}"
        if self._periods.get(who, (None,))[0] == key:
            return
        problem = deadman_problem(self.cfg.grammar.deadman_ms, period_ms)
        self._periods[who] = (key, problem)
        if problem:
            log.warning("DEADMAN TOO SHORT for station %s's %s (heartbeat every %g ms): %s", station, source,
                        period_ms, problem)

    def _input(self, topic: str, key: str, payload: bytes, now_us: int, arrival_us: int | None = None) -> None:
        self.counters["keys" if topic == "keys" else "gestures" if topic == "gesture" else "holds"] += 1
        try:
            msg = self._decode(topic, key, payload)
        except wire.WireError as e:
            log.warning("rejected malformed message: %s", e)
            self._publish(self.loop.on_malformed(key, str(e), now_us))
            return
        gesture = isinstance(msg, wire.GestureEvent)
        sent = msg.published_time_us if gesture else msg.issued_time_us
        self.timer.add("input_age", max(0, now_us - sent) / 1e6)
        out = self.loop.on_gesture(msg, now_us, arrival_us) if gesture else self.loop.on_request(msg, now_us, arrival_us)
        self._publish(out)

    def _decode(self, topic: str, key: str, payload: bytes) -> wire.GestureEvent | wire.CobotCommand:
        """The message on a station key: a GestureEvent on .../gesture, a keyboard CobotCommand on .../keys, and on
        the hold lane (.../hold) either, provided it is a hold; its station must be the key's."""
        _, station, _ = wire.parse_station_key(key)
        msg: wire.GestureEvent | wire.CobotCommand
        if topic == "hold":
            msg = wire.decode_hold(payload, key)
        elif topic == "gesture":
            msg = wire.decode(wire.GestureEvent, payload, key)
        else:
            msg = wire.decode(wire.CobotCommand, payload, key)
        if isinstance(msg, wire.GestureEvent):
            is_hold = self.cfg.grammar.meaning(msg.label) == "hold"
        else:
            is_hold = msg.action == "hold"
            if msg.origin != "keyboard":
                raise wire.WireError(f"{key}: CobotCommand: origin: {msg.origin!r} on a keyboard key")
        if key.endswith("/hold") and not is_hold:
            raise wire.WireError(f"{key}: only holds travel on the hold lane, not {getattr(msg, 'label', None) or msg.action}")
        if msg.station != station:
            raise wire.WireError(f"{key}: station {msg.station!r} in the payload, {station!r} in the key")
        return msg

    def _liveliness(self, key: str, kind: zenoh.SampleKind, now_us: int) -> None:
        try:
            _, station, _ = wire.parse_station_key(key)
        except wire.WireError as e:
            log.warning("ignored liveliness token: %s", e)
            return
        self._publish(self.loop.on_liveliness(station, kind == zenoh.SampleKind.PUT, now_us))

    def _publish(self, out: list[Output]) -> None:
        with self.timer.section("publish"):
            for msg in out:
                topic = "command" if isinstance(msg, wire.CobotCommand) else "event"
                self.counters["commands" if topic == "command" else "events"] += 1
                self.pub[topic].put(msg.to_bytes())

    # ---- status ----------------------------------------------------------------------------------------------------

    def _prepare_status(self) -> None:
        g = self.loop.snapshot()
        summary = {**self.counters, "oversize": sum(self.inbox.oversize.values()), **g.counters}
        warnings = [f"deadman: {why}" for why in g.silent.values()]
        warnings += [f"deadman too short for {s}'s {src}: {p}" for (s, src), (_, p) in self._periods.items() if p]
        warnings += [f"held: {why}" for why in g.hold_reasons]
        reply = wire.StatusReply(component="controller", cell=self.cfg.cell, id=self.cfg.cobot,
                                 uptime_s=time.monotonic() - self._t0, counters=summary,
                                 latency_ms=self.timer.recent_ms(), warnings=warnings[:16])
        self.status.set(reply.to_bytes())


def _now_us() -> int:
    return time.time_ns() // 1000


def serve(cfg: ControllerConfig, duration_s: float | None = None, action_log: str | Path | None = None,
          stop: threading.Event | None = None) -> dict[str, Any]:
    with ControllerService(cfg, action_log) as service:
        return service.run(duration_s, stop)
