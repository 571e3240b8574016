"""The demo's observer: it reads the local cell's recorder (edge.rig.harness: a Zenoh client like any other on the
plant network, subscribed to everything under gesturelink/<cell>/ and to the stations' liveliness). It turns what it
sees into the timeline, in seconds since the replay started, and knows how far the story got.

t = 0 is the replay's first frame. The runtime announces no such moment, so it is estimated: first as the arrival of
the station's liveliness token (declared just before the first frame is read; it arrives a few tens of ms later),
then refined by every gesture event, whose publication time minus its frame's replay time is an upper bound on it
(the lag between is the runtime's processing, a few ms). Every other time is the message's own timestamp
(publication, issue, the cobot's clock), all on this machine's clock, so the observer's own delays do not count.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from edge import wire
from edge.captions import task as _task
from edge.rig.demo.config import DemoConfig
from edge.rig.demo.performance import Performance
from edge.rig.harness import Recorder

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Entry:
    t_us: int | None  # when, on this machine's clock (Unix us); None: at `replay_s` by definition
    kind: str  # performed | recognised | accepted | rejected | command | cobot | station
    text: str
    data: dict[str, Any] = field(default_factory=dict)
    replay_s: float | None = None  # the script's gestures happen at their replay time, whatever t0 turns out to be

    def t_s(self, t0_us: int) -> float:
        return self.replay_s if self.replay_s is not None else (self.t_us - t0_us) / 1e6  # type: ignore[operator]

    def line(self, t0_us: int) -> str:
        return f"{self.t_s(t0_us):7.2f}  {self.kind:<10}  {self.text}"

    def to_json(self, t0_us: int) -> dict[str, Any]:
        return {"t_s": round(self.t_s(t0_us), 3), "kind": self.kind, "text": self.text, **self.data}


class Observer:
    def __init__(self, cfg: DemoConfig, perf: Performance, echo: Callable[[str], None] = print):
        self.cfg, self.perf, self.echo = cfg, perf, echo
        self.t0_us: int | None = None
        self.entries: list[Entry] = []
        self.gestures: list[wire.GestureEvent] = []
        self.commands: list[wire.CobotCommand] = []
        self.events: list[wire.CobotEvent] = []
        self.state: wire.CobotState | None = None
        self._due = list(perf.gestures)
        self._shown: tuple | None = None
        self._printing = False

    def listen(self, recorder: Recorder) -> None:
        """Follow the cell's bus through its recorder: every message, the station's liveliness, and after each pump
        the gestures of the script now due."""
        recorder.listen(self.on_sample, self.on_alive, self._performed)

    def begin(self, header: str) -> None:
        """Print the header, what happened since t = 0, and from now on every entry as it comes."""
        self.echo(header)
        for entry in self.entries:
            self.echo(entry.line(self.t0_us or 0))
        self._printing = True

    # ---- input -----------------------------------------------------------------------------------------------------

    def on_sample(self, key: str, payload: bytes, arrival_us: int) -> None:
        try:
            self._message(key, payload)
        except wire.WireError as e:
            log.warning("observer skipped a message: %s", e)

    def on_alive(self, station: str, alive: bool, arrival_us: int) -> None:
        if station == self.cfg.station:
            self._liveliness(alive, arrival_us)

    def _liveliness(self, alive: bool, now_us: int) -> None:
        if alive and self.t0_us is None:
            self.t0_us = now_us  # the first estimate of t = 0; gesture events refine it
        elif self.t0_us is not None:
            self._add(now_us, "station", f"{self.cfg.station} {'alive' if alive else 'gone'}")

    def _message(self, key: str, payload: bytes) -> None:
        topic = key.rsplit("/", 1)[-1]
        if "/cobot/" in key:
            {"command": self._command, "event": self._event, "state": self._state}.get(topic, _ignore)(key, payload)
        elif topic == "gesture":
            self._gesture(key, payload)

    def _performed(self) -> None:
        while self.t0_us is not None and self._due and self.now_s() >= self._due[0].start_s:
            g = self._due.pop(0)
            self._add(None, "performed", f"{g.label:<7} (until {g.end_s:.2f} s)", replay_s=g.start_s,
                      label=g.label, end_s=g.end_s)

    def _gesture(self, key: str, payload: bytes) -> None:
        g = wire.decode(wire.GestureEvent, payload, key)
        self.gestures.append(g)
        if self.t0_us is not None:
            self.t0_us = min(self.t0_us, g.published_time_us - g.detection_time_us)
        self._add(g.published_time_us, "recognised",
                  f"{g.label:<7} #{g.seq} score {g.score:.3f} >= threshold {g.threshold:.3f}, onset at "
                  f"{g.onset_time_us / 1e6:.2f} s", label=g.label, seq=g.seq, score=g.score, threshold=g.threshold,
                  onset_s=g.onset_time_us / 1e6, detection_s=g.detection_time_us / 1e6, model_id=g.model_id)

    def _command(self, key: str, payload: bytes) -> None:
        c = wire.decode(wire.CobotCommand, payload, key)
        self.commands.append(c)
        # a hold the controller made itself (a lost or silent station) has no cause input: its "held" event says why
        after = f"after {self._cause(c.cause_seq)}" if c.cause_seq is not None else "by the controller"
        self._add(c.issued_time_us, "command", f"{_task(c)} ({after})", action=c.action,
                  tool=c.tool, station=c.station, seq=c.seq, cause_seq=c.cause_seq, origin=c.origin)

    def _event(self, key: str, payload: bytes) -> None:
        e = wire.decode(wire.CobotEvent, payload, key)
        self.events.append(e)
        cmd = next((c for c in self.commands if c.seq == e.command_seq), None)
        data = {"event": e.event, "reason": e.reason, "command_seq": e.command_seq, "cause_seq": e.cause_seq}
        if e.event in ("accepted", "rejected"):
            self._add(e.time_us, e.event, f"{self._cause(e.cause_seq)}: {e.reason}", **data)
        elif e.event == "delivered" and cmd is not None:
            self._add(e.time_us, "cobot", f"tool {cmd.tool} delivered to {cmd.station}", tool=cmd.tool, **data)
        elif e.event == "returned" and cmd is not None:
            self._add(e.time_us, "cobot", f"tool {cmd.tool} returned to its slot", tool=cmd.tool, **data)
        else:
            what = _task(cmd) if cmd is not None else "-"
            self._add(e.time_us, "cobot", f"{e.event} {what}" + (f": {e.reason}" if e.reason else ""), **data)

    def _state(self, key: str, payload: bytes) -> None:
        s = self.state = wire.decode(wire.CobotState, payload, key)
        shown = (s.mode, s.task)
        if shown != self._shown and self.t0_us is not None:
            self._add(s.time_us, "cobot", f"{s.mode}" + (f" ({s.task})" if s.task else ""), mode=s.mode, task=s.task,
                      tool_at=s.tool_at)
        self._shown = shown if self.t0_us is not None else None

    # ---- the story so far ------------------------------------------------------------------------------------------

    def now_s(self) -> float:
        return 0.0 if self.t0_us is None else time.time_ns() / 1e9 - self.t0_us / 1e6

    def recognised(self) -> list[str]:
        return [g.label for g in self.gestures]

    def command(self, action: str) -> wire.CobotCommand | None:
        return next((c for c in self.commands if c.action == action), None)

    def event(self, name: str, cmd: wire.CobotCommand | None) -> wire.CobotEvent | None:
        if cmd is None:
            return None
        return next((e for e in self.events if e.event == name and e.command_seq == cmd.seq), None)

    def problem(self) -> str | None:
        """What to tell the user when the story stops: the first hold since the last resume (its cause: a later
        one, such as the station lost after it fell silent, only follows from it), else the latest refusal or
        failure, with its reason."""
        resumed = max((i for i, e in enumerate(self.events) if e.event == "resumed"), default=-1)
        held = [e for e in self.events[resumed + 1:] if e.event == "held"]
        bad = held[:1] or [e for e in self.events if e.event in ("rejected", "failed")][-1:]
        return f"{bad[0].event}: {bad[0].reason}" if bad else None

    def _cause(self, seq: int | None) -> str:
        g = next((g for g in self.gestures if g.seq == seq), None)
        return f"{g.label} #{seq}" if g is not None else f"#{seq}"

    def timeline(self) -> list[dict[str, Any]]:
        """Every entry in time order, on the final estimate of t = 0."""
        t0 = self.t0_us or 0
        return [e.to_json(t0) for e in sorted(self.entries, key=lambda e: e.t_s(t0))]

    def _add(self, t_us: int | None, kind: str, text: str, replay_s: float | None = None, **data: Any) -> None:
        entry = Entry(t_us, kind, text, data, replay_s)
        self.entries.append(entry)
        if self._printing:
            self.echo(entry.line(self.t0_us or 0))


def _ignore(key: str, payload: bytes) -> None:
    pass
