"""The command grammar: operator inputs per station in, CobotCommand and CobotEvent messages out. Pure and
deterministic: no transport, no robot, no clock of its own (every call takes `now_us`).

    ONE..FOUR select a tool; GRAB fetches it to the station that asked; EXPAND returns the tool at that station;
    DENY cancels a pending selection; CROSS holds the cobot; OK resumes (the mapping is GrammarConfig's).

Tasks (fetch, return, home) run one at a time: the next is issued when the cobot reports the running one done.
Hold and resume bypass the queue. A hold is always applied: a hold that is stale, from a skewed clock or a
duplicate is applied all the same, and logged as such (refusing a stop for its timestamp is never the safe side).
A hold belongs to its station and only that station's OK or resume releases it (whoever stops the arm is the one
who knows it is safe again), whatever happens to the station's processes meanwhile: a station lost or silent adds
its own reason to the station's holds and never replaces an operator's; that reason ends with the station's
resume once the station is back.

The deadman: each heartbeat source of a station (its runtime, its keyboard) is watched once heard; when one has
been silent (or has reported no sensor) for longer than `deadman_ms`, the task running for the station is held,
whatever else happens. Silence is measured on heartbeats the service read just before the check, so a controller
that stalled is not mistaken for a silent station; when it did stall, the hold's reason says so.
Every refusal is a CobotEvent "rejected" whose reason says why.
"""

from __future__ import annotations

import logging
from collections import Counter, deque
from dataclasses import dataclass
from typing import Iterable

from edge import captions, wire
from edge.controller.config import GrammarConfig
from edge.controller.gate import Gate, Input, Selection

log = logging.getLogger(__name__)

Output = wire.CobotCommand | wire.CobotEvent
LOST = "lost"  # hold reason: the station's liveliness token went away
DEADMAN = "deadman"  # hold reason: the station's heartbeat fell silent, or it reported no sensor
AUTOMATIC = (LOST, DEADMAN)  # holds the controller made itself; the station's resume ends them once cleared
STALL_NOTE_US = 100_000  # a controller gap this long before a deadman check is named in the hold's reason
NO_STATION = "?"  # a keyboard command that names no station: refused by the gate, reported without one


@dataclass(frozen=True)
class Snapshot:
    """The grammar's state at one moment, for status, the CobotState and the display: copies, never live views."""

    selections: dict[str, wire.PendingSelection]  # station -> its pending tool selection, with when it expires
    holds: dict[str, tuple[str, ...]]  # station -> what holds the cobot for it, first cause first
    hold_reasons: tuple[str, ...]  # the same, one line per station, as a person reads it
    queue: tuple[wire.CobotCommand, ...]  # tasks waiting, next first
    running: wire.CobotCommand | None
    counters: dict[str, int]  # what the grammar decided: accepted, rejected, stale, duplicate, deadman, ...
    silent: dict[str, str]  # station -> why the deadman counts it as silent now
    alive: frozenset[str]  # stations whose liveliness token is up

    @property
    def busy(self) -> bool:
        """A task runs or waits (holding counts: the task is only paused)."""
        return self.running is not None or bool(self.queue)

    def holds_wire(self) -> dict[str, str]:
        """station -> its hold reasons joined by '+', the first cause first (CobotState.holds)."""
        return {s: "+".join(whys) for s, whys in self.holds.items()}


class Grammar:
    def __init__(self, cfg: GrammarConfig, cell: str, cobot: str, stations: Iterable[str]):
        self.cfg, self.cell, self.cobot = cfg, cell, cobot
        self.gate = Gate(cfg, cell, set(stations))
        self.selection: dict[str, Selection] = {}
        self.queue: deque[wire.CobotCommand] = deque()
        self.running: wire.CobotCommand | None = None
        self.holds: dict[str, list[str]] = {}  # station -> what holds it, oldest first: hold inputs, LOST, DEADMAN
        self.alive: set[str] = set()
        # stations whose token went away: a heartbeat read after that (sent before the exit, read late) arms no
        # deadman until the station is back, or it would hold the cell for a station already known to be gone
        self.gone: set[str] = set()
        # (station, source) -> when its last heartbeat with a working sensor / of any kind was read (us)
        self.heard: dict[tuple[str, str], int] = {}
        self.heard_any: dict[tuple[str, str], int] = {}
        self.silent: dict[str, str] = {}  # station -> why the deadman counts it as silent now
        self.tool_at: dict[str, str] = {str(t): "slot" for t in wire.TOOLS}
        self.counters: Counter[str] = Counter()
        self._seq = 0
        self._out: list[Output] = []
        self._override: str | None = None  # the refusal a hold passed despite, for its "held" event

    # ---- inputs ----------------------------------------------------------------------------------------------------

    def gesture(self, ev: wire.GestureEvent, now_us: int) -> list[Output]:
        item = Input("gesture", ev.station, ev.seq, ev.label, ev.published_time_us)
        meaning = self.cfg.meaning(ev.label)
        if self._admit(ev.cell, item, now_us, hold=meaning == "hold"):
            if meaning is None:
                self._reject(item, now_us, f"{ev.label} is not in the grammar")
            elif meaning == "select":
                self._select(item, self.cfg.tools[ev.label], now_us)
            else:
                self._act(item, meaning, now_us)
        return self._flush()

    def request(self, cmd: wire.CobotCommand, now_us: int) -> list[Output]:
        """A keyboard command (origin "keyboard"): the selection was made at the keyboard, the rest is the same."""
        item = Input(cmd.origin, cmd.station or NO_STATION, cmd.seq, cmd.action, cmd.issued_time_us, cmd.tool)
        if cmd.cobot != self.cobot:
            self._reject(item, now_us, f"command for cobot {cmd.cobot!r}, this is {self.cobot!r}")
        elif self._admit(cmd.cell, item, now_us, hold=cmd.action == "hold"):
            if cmd.action == "fetch" and cmd.tool is None:
                self._reject(item, now_us, "fetch without a tool")
            else:
                self._act(item, cmd.action, now_us)
        return self._flush()

    def malformed(self, reason: str, now_us: int) -> list[Output]:
        self.counters["malformed"] += 1
        self._event("rejected", now_us, reason=reason[:256])
        return self._flush()

    def heartbeat(self, station: str, sensor_ok: bool, now_us: int, source: str = "runtime") -> list[Output]:
        """A heartbeat of `station`'s `source` (runtime | keyboard) was read now (the controller's clock: the
        sender's is never trusted here)."""
        if station not in self.gate.stations or station in self.gone:
            return self._flush()
        who = (station, source)
        if who not in self.heard_any:
            log.info("deadman armed for station %s%s: its task holds after %g ms without a heartbeat", station,
                     _of(source), self.cfg.deadman_ms)
            self.heard.setdefault(who, now_us)
        self.heard_any[who] = now_us
        if sensor_ok:
            self.heard[who] = now_us
            if station in self.silent and not self._silent_sources(station, now_us):
                del self.silent[station]
                log.warning("station %s heard again (a hold it caused stays until its operator resumes)", station)
        return self._flush()

    def liveliness(self, station: str, alive: bool, now_us: int) -> list[Output]:
        if alive:
            self.alive.add(station)
            self.gone.discard(station)
            self.gate.forget(station)
            log.info("station %s alive", station)
            return self._flush()
        # a clean exit undeclares the token: the deadman stops watching (the LOST rule below takes over)
        for who in [w for w in self.heard if w[0] == station]:
            self.heard.pop(who, None)
            self.heard_any.pop(who, None)
        self.silent.pop(station, None)
        self.alive.discard(station)
        self.gone.add(station)
        self.selection.pop(station, None)
        log.warning("station %s lost", station)
        for cmd in [c for c in self.queue if c.station == station]:
            self.queue.remove(cmd)
            self._event("rejected", now_us, cmd, reason=f"station {station} lost before {captions.task(cmd)} started")
        if self.running is not None and self.running.station == station:
            self._hold(station, LOST, f"station {station} lost", self.running.origin, None, now_us)
        return self._flush()

    def robot(self, kind: str, now_us: int, reason: str | None = None) -> list[Output]:
        """Progress of the running task as the cobot reports it: started, delivered, returned, done, failed."""
        cmd = self.running
        if cmd is None:
            log.warning("robot reported %s with no task running", kind)
            return self._flush()
        self._event(kind, now_us, cmd, reason=reason)
        if kind in ("done", "failed"):
            self.running = None
            if kind == "failed":
                # later tasks were planned on a state that no longer holds: drop them, the operators ask again
                for queued in list(self.queue):
                    self._event("rejected", now_us, queued, reason=f"dropped: {captions.task(cmd)} failed")
                self.queue.clear()
            self._issue(now_us)
        return self._flush()

    def sync(self, tool_at: dict[str, str]) -> None:
        """The cobot's measured tool locations: the truth the plan is built on."""
        self.tool_at = dict(tool_at)

    def tick(self, now_us: int, stalled_us: int = 0) -> list[Output]:
        """Time passes. `stalled_us`: how long the caller itself was away before this check (a stall of the
        controller, not of a station), named in a deadman hold's reason."""
        self._expire(now_us)
        self._deadman(now_us, stalled_us)
        return self._flush()

    # ---- the rules -------------------------------------------------------------------------------------------------

    def _expire(self, now_us: int) -> None:
        for station, sel in list(self.selection.items()):
            if sel.expired(now_us):
                del self.selection[station]
                self.counters["expired"] += 1
                self._event("rejected", now_us, cause_seq=sel.cause_seq, station=station,
                            reason=f"selection of tool {sel.tool} expired after {self.cfg.selection_timeout_s:g} s")

    def _silent_sources(self, station: str, now_us: int) -> list[str]:
        """Why each silent heartbeat source of `station` counts as silent now (empty: none is)."""
        limit_us = self.cfg.deadman_ms * 1000
        out = []
        for (s, source), last_ok in self.heard.items():
            if s != station or now_us - last_ok <= limit_us:
                continue
            heard = now_us - self.heard_any.get((s, source), last_ok) <= limit_us
            out.append(f"station {station}{_of(source)} " + ("reports no sensor" if heard else "silent")
                       + f" for {(now_us - last_ok) / 1e3:.0f} ms")
        return out

    def _deadman(self, now_us: int, stalled_us: int) -> None:
        for station in sorted({s for s, _ in self.heard}):
            if station not in self.silent:
                why = self._silent_sources(station, now_us)
                if not why:
                    continue
                stall = (f"; this controller itself was stalled {stalled_us / 1e3:.0f} ms before the check"
                         if stalled_us >= STALL_NOTE_US else "")
                self.silent[station] = ", ".join(why) + stall
                self.counters["deadman"] += 1
                log.warning("deadman: %s (limit %g ms)", self.silent[station], self.cfg.deadman_ms)
            run = self.running
            if run is not None and run.station == station and DEADMAN not in self.holds.get(station, ()):
                self._hold(station, DEADMAN, f"deadman: {self.silent[station]} (limit {self.cfg.deadman_ms:g} ms)",
                           run.origin, None, now_us)

    def _admit(self, cell: str, item: Input, now_us: int, hold: bool = False) -> bool:
        """Whether `item` passes the gate. A hold passes even when stale, skewed or a duplicate: it is applied
        and the refusal it would have had is logged and counted (`hold_stale`, `hold_duplicate`)."""
        self._expire(now_us)  # an expired selection must be gone before this input is read
        refusal = self.gate.check(cell, item, now_us)
        if refusal is None:
            return True
        kind, why = refusal
        if hold and kind in ("stale", "duplicate"):
            self.counters[f"hold_{kind}"] += 1
            log.warning("hold applied although %s", why)
            self._override = why
            return True
        self.counters[kind] += 1
        self._reject(item, now_us, why)
        return False

    def _select(self, item: Input, tool: int, now_us: int) -> None:
        self.selection[item.station] = Selection(tool, item.seq, now_us, self.cfg.selection_timeout_s)
        self._accept(item, now_us, f"tool {tool} selected (expires in {self.cfg.selection_timeout_s:g} s)")

    def _act(self, item: Input, meaning: str, now_us: int) -> None:
        if meaning == "hold":
            note, self._override = self._override, None
            reason = f"{item.what} from {item.station}" + (f" (applied although {note})" if note else "")
            self._hold(item.station, item.what, reason, item.origin, item.seq, now_us)
        elif meaning == "resume":
            self._resume(item, now_us)
        elif meaning == "cancel":
            self._cancel(item, now_us)
        elif meaning == "fetch":
            self._fetch(item, now_us)
        elif meaning == "return":
            self._return(item, now_us)
        elif meaning == "home":
            self._enqueue(item, "home", None, None, now_us)
        else:
            self._reject(item, now_us, f"{meaning} is not a command this controller takes")

    def _fetch(self, item: Input, now_us: int) -> None:
        tool = item.tool
        if item.origin == "gesture":
            sel = self.selection.pop(item.station, None)
            if sel is None:
                return self._reject(item, now_us, f"{item.what} without a selected tool")
            tool = sel.tool
        plan = self._planned()
        if plan[str(tool)] != "slot":
            return self._reject(item, now_us, f"tool {tool} is not in its slot (at {plan[str(tool)]})")
        occupant = next((t for t, at in plan.items() if at == item.station), None)
        if occupant is not None:
            return self._reject(item, now_us, f"station {item.station} already has tool {occupant}: return it first")
        self._enqueue(item, "fetch", tool, item.station, now_us)

    def _return(self, item: Input, now_us: int) -> None:
        plan = self._planned()
        tool = next((int(t) for t, at in plan.items() if at == item.station), None)
        if tool is None:  # after a failed task a tool can be left in the gripper: this is how it gets put away
            tool = next((int(t) for t, at in plan.items() if at == "gripper"), None)
        if tool is None:
            return self._reject(item, now_us, f"no tool at station {item.station} to return")
        self._enqueue(item, "return", tool, item.station, now_us)

    def _cancel(self, item: Input, now_us: int) -> None:
        sel = self.selection.pop(item.station, None)
        if sel is not None:
            return self._accept(item, now_us, f"selection of tool {sel.tool} cancelled")
        mine = [c for c in self.queue if c.station == item.station]
        if not mine:
            return self._reject(item, now_us, f"nothing pending at station {item.station} to cancel")
        self.queue.remove(mine[-1])
        self._accept(item, now_us, f"cancelled {captions.task(mine[-1])} before it started", command_seq=mine[-1].seq)

    def _hold(self, station: str, why: str, reason: str, origin: str, cause: int | None, now_us: int) -> None:
        # never refused, even when already holding: a protective stop is always honoured and always confirmed;
        # a reason the station already holds for stays where it is (the first cause is named first)
        reasons = self.holds.setdefault(station, [])
        if why not in reasons:
            reasons.append(why)
        cmd = self._command("hold", None, station, origin, cause, now_us)
        self._out.append(cmd)
        self._event("held", now_us, cmd, reason=reason)

    def _resume(self, item: Input, now_us: int) -> None:
        if not self.holds:
            return self._reject(item, now_us, f"{item.what}: nothing is held")
        mine = self.holds.get(item.station)
        if mine is not None:
            # the station's own inputs' holds end; a lost or silent station's only once it is back
            mine[:] = [why for why in mine if why in AUTOMATIC and not self._cleared(item.station, why)]
            if not mine:
                del self.holds[item.station]
        if self.holds:
            left = ", ".join(self._hold_reasons())
            return self._reject(item, now_us, f"still held: {left}")
        cmd = self._command("resume", None, item.station, item.origin, item.seq, now_us)
        self._out.append(cmd)
        self._event("resumed", now_us, cmd, reason=f"{item.what} from {item.station}")
        self._issue(now_us)

    def _hold_reasons(self) -> list[str]:
        """What holds the cobot now, one line per station (its reasons, the first cause first)."""
        return [", ".join(_held(s, w) for w in whys) for s, whys in self.holds.items()]

    def snapshot(self) -> Snapshot:
        selections = {station: wire.PendingSelection(tool=s.tool, cause_seq=s.cause_seq,
                                                     expires_time_us=s.made_us + round(s.timeout_s * 1e6))
                      for station, s in self.selection.items()}
        return Snapshot(selections, {s: tuple(whys) for s, whys in self.holds.items()}, tuple(self._hold_reasons()),
                        tuple(self.queue), self.running, dict(self.counters), dict(self.silent),
                        frozenset(self.alive))

    def _cleared(self, station: str, why: str) -> bool:
        """An automatic hold whose cause is gone: the station is alive again, or heard again."""
        if why == LOST:
            return station in self.alive
        return why == DEADMAN and station not in self.silent

    # ---- tasks -----------------------------------------------------------------------------------------------------

    def _enqueue(self, item: Input, action: str, tool: int | None, station: str | None, now_us: int) -> None:
        if len(self.queue) >= self.cfg.max_queue:
            return self._reject(item, now_us, f"queue full ({self.cfg.max_queue} tasks waiting)")
        cmd = self._command(action, tool, station or item.station, item.origin, item.seq, now_us)
        ahead = len(self.queue) + (self.running is not None)
        why = "cobot held" if self.holds else f"{ahead} ahead" if ahead else None
        self.queue.append(cmd)
        self._accept(item, now_us, f"{captions.task(cmd)} " + (f"queued ({why})" if why else "accepted"),
                     command_seq=cmd.seq)
        self._issue(now_us)

    def _issue(self, now_us: int) -> None:
        """Hand the next task to the cobot when it is free and nothing holds it."""
        if self.running is None and not self.holds and self.queue:
            cmd = self.queue.popleft().model_copy(update={"issued_time_us": now_us})
            self.running = cmd
            self.counters["tasks_issued"] += 1
            log.info("issuing command %d: %s (cause %s seq %s)", cmd.seq, captions.task(cmd), cmd.origin, cmd.cause_seq)
            self._out.append(cmd)

    def _planned(self) -> dict[str, str]:
        """Tool locations once the running and queued tasks are done: what a new request is checked against."""
        plan = dict(self.tool_at)
        for cmd in ([self.running] if self.running else []) + list(self.queue):
            if cmd.action == "fetch":
                plan[str(cmd.tool)] = cmd.station
            elif cmd.action == "return":
                plan[str(cmd.tool)] = "slot"
        return plan

    # ---- messages --------------------------------------------------------------------------------------------------

    def _command(self, action, tool, station, origin, cause, now_us) -> wire.CobotCommand:
        self._seq += 1
        return wire.CobotCommand(seq=self._seq, cell=self.cell, cobot=self.cobot, action=action, tool=tool,
                                 station=station, origin=origin, cause_seq=cause, issued_time_us=now_us)

    def _accept(self, item: Input, now_us: int, reason: str, command_seq: int | None = None) -> None:
        self.counters["accepted"] += 1
        log.info("accepted %s %s seq %d from %s: %s", item.origin, item.what, item.seq, item.station, reason)
        self._event("accepted", now_us, cause_seq=item.seq, station=item.station, reason=reason,
                    command_seq=command_seq)

    def _reject(self, item: Input, now_us: int, reason: str) -> None:
        self.counters["rejected"] += 1
        log.warning("rejected %s %s seq %d from %s: %s", item.origin, item.what, item.seq, item.station, reason)
        station = item.station if item.station != NO_STATION else None
        self._event("rejected", now_us, cause_seq=item.seq, station=station, reason=reason[:256])

    def _event(self, event: str, now_us: int, cmd: wire.CobotCommand | None = None, **fields) -> None:
        if cmd is not None:
            fields = {"command_seq": cmd.seq, "cause_seq": cmd.cause_seq, "station": cmd.station, **fields}
        self._out.append(wire.CobotEvent(cell=self.cell, cobot=self.cobot, event=event, time_us=now_us, **fields))

    def _flush(self) -> list[Output]:
        out, self._out = self._out, []
        return out


def _held(station: str, why: str) -> str:
    if why == LOST:
        return f"station {station} lost"
    if why == DEADMAN:
        return f"station {station} silent (deadman)"
    return f"{why} from {station}"


def _of(source: str) -> str:
    """How a heartbeat source is named after its station: the runtime is the station itself."""
    return "" if source == "runtime" else f"'s {source}"

