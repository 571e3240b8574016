"""The soak's independent subscriber: one more Zenoh client on gesturelink/<cell>/**, in the soak's own process,
counting per key what arrived, what is missing, what came twice and what came out of order. It trusts no process's
own counters.

    per key            what "in order" means
    .../gesture        GestureEvent.seq, one more per published gesture (per station, from 0)
    .../scores         WindowScores.window, one more per window
    .../heartbeat      Heartbeat.seq, one more per heartbeat
    .../keys           CobotCommand.seq of the keyboard station, one more per command sent
    cobot/<id>/command CobotCommand.seq: the controller numbers a task when it accepts it and publishes it when it
                       is issued, so a number is legitimately never published when its task was cancelled or dropped
                       before it started (the event that says so names it), or is still queued at the end; and a
                       queued task published after a hold numbered later counts as out of order, by design
    cobot/<id>/state   CobotState.time_us strictly increasing
    cobot/<id>/event   CobotEvent.time_us never decreasing; the same payload twice is a duplicate

It also checks the controller answered every keyboard command it saw on the bus (an accepted, rejected, held or
resumed event naming its station and seq): a command on the bus with no answer is lost, whoever lost it.
"""

from __future__ import annotations

import logging
from collections import Counter, deque
from dataclasses import dataclass, field

from edge import wire

log = logging.getLogger(__name__)

ANSWER_EVENTS = ("accepted", "rejected", "held", "resumed")
RECENT_EVENTS = 4096  # payloads remembered to spot a duplicated event
MAX_REMEMBERED = 100_000  # a jump in a sequence number longer than this is counted, not remembered number by number


@dataclass
class KeyCount:
    """Counts for one key. Memory is the numbers still missing, not every number seen: a day's soak stays small."""

    messages: int = 0
    gaps: int = 0  # numbers never seen below the highest seen (for the command key: not explained either)
    duplicates: int = 0
    out_of_order: int = 0
    malformed: int = 0
    unchecked: int = 0
    last: int | None = None
    missing: set[int] = field(default_factory=set, repr=False)  # skipped numbers that may still arrive late
    lost_far: int = 0  # numbers skipped by a jump too long to remember one by one
    first_missing: list[int] = field(default_factory=list)  # the first numbers never seen, to find them in the logs

    def number(self, n: int) -> None:
        """A sequence number: a gap is counted when the run ends (`finish`), so a late one is reordering, not loss."""
        if self.last is None or n > self.last:
            if self.last is not None and n - self.last > MAX_REMEMBERED:
                self.lost_far += n - self.last - 1
            elif self.last is not None:
                self.missing.update(range(self.last + 1, n))
            self.last = n
        elif n in self.missing:
            self.missing.remove(n)
            self.out_of_order += 1
        else:
            self.duplicates += 1

    def time(self, t_us: int, strict: bool) -> None:
        if self.last is not None and (t_us < self.last or (strict and t_us == self.last)):
            if t_us == self.last:
                self.duplicates += 1
            else:
                self.out_of_order += 1
        self.last = t_us if self.last is None else max(self.last, t_us)

    def to_json(self) -> dict:
        return {"messages": self.messages, "gaps": self.gaps, "duplicates": self.duplicates,
                "out_of_order": self.out_of_order, "malformed": self.malformed, "unchecked": self.unchecked,
                "first_missing": self.first_missing}


class Monitor:
    def __init__(self, cell: str, cobot: str):
        self.cell, self.cobot = cell, cobot
        self.keys: dict[str, KeyCount] = {}
        self.commands_key = wire.cobot_key(cell, cobot, "command")
        self.events = Counter[str]()
        self.keyboard: set[tuple[str, int]] = set()  # (station, seq) of each command seen on a keys key
        self.answered: set[tuple[str, int]] = set()  # (station, cause_seq) of each answer event
        self.explained: set[int] = set()  # command seqs cancelled or dropped before they were issued
        self.enqueued: set[int] = set()  # command seqs accepted into the queue
        self.finished: set[int] = set()  # command seqs done or failed
        # holds the controller made by itself (deadman, a station lost): nothing in a soak is frozen or killed, so
        # every one of them is a false stop
        self.safety_holds: list[str] = []
        self.inbox_drops = 0  # samples the soak's own inbox dropped: then the counts above cannot be trusted
        self._recent: deque[bytes] = deque(maxlen=RECENT_EVENTS)
        self._recent_set: Counter[bytes] = Counter()

    def message(self, key: str, payload: bytes) -> None:
        count = self.keys.setdefault(key, KeyCount())
        count.messages += 1
        topic = key.rsplit("/", 1)[-1]
        try:
            if "/cobot/" in key:
                self._cobot(topic, key, payload, count)
            elif topic == "gesture":
                count.number(wire.decode(wire.GestureEvent, payload, key).seq)
            elif topic == "hold":  # the hold lane: its messages number on with their input's other key
                msg = wire.decode_hold(payload, key)
                own = "gesture" if isinstance(msg, wire.GestureEvent) else "keys"
                self.keys.setdefault(f"{key.rsplit('/', 1)[0]}/{own}", KeyCount()).number(msg.seq)
                if isinstance(msg, wire.CobotCommand):
                    self.keyboard.add((msg.station or "?", msg.seq))
            elif topic == "scores":
                count.number(wire.decode(wire.WindowScores, payload, key).window)
            elif topic == "heartbeat":
                count.number(wire.decode(wire.Heartbeat, payload, key).seq)
            elif topic == "keys":
                cmd = wire.decode(wire.CobotCommand, payload, key)
                count.number(cmd.seq)
                self.keyboard.add((cmd.station or "?", cmd.seq))
            else:
                count.unchecked += 1  # a topic this monitor has no rule for: counted, and reported as such
        except wire.WireError as e:
            count.malformed += 1
            log.warning("soak monitor: malformed message: %s", e)

    def _cobot(self, topic: str, key: str, payload: bytes, count: KeyCount) -> None:
        if topic == "command":
            count.number(wire.decode(wire.CobotCommand, payload, key).seq)
        elif topic == "state":
            count.time(wire.decode(wire.CobotState, payload, key).time_us, strict=True)
        elif topic == "event":
            ev = wire.decode(wire.CobotEvent, payload, key)
            if self._recent_set[payload]:
                count.duplicates += 1
                return
            self._remember(payload)
            count.time(ev.time_us, strict=False)
            self._event(ev)

    def _event(self, ev: wire.CobotEvent) -> None:
        self.events[ev.event] += 1
        if ev.event == "held" and _automatic(ev.reason):
            self.safety_holds.append(f"{ev.time_us}: {ev.reason}")
        if ev.event in ANSWER_EVENTS and ev.station is not None and ev.cause_seq is not None:
            self.answered.add((ev.station, ev.cause_seq))  # the answer may overtake the command on the way here
        if ev.command_seq is None:
            return
        if ev.event == "rejected" or (ev.event == "accepted" and (ev.reason or "").startswith("cancelled")):
            self.explained.add(ev.command_seq)
        elif ev.event == "accepted":
            self.enqueued.add(ev.command_seq)
        elif ev.event in ("done", "failed"):
            self.finished.add(ev.command_seq)

    def _remember(self, payload: bytes) -> None:
        if len(self._recent) == self._recent.maxlen:
            old = self._recent[0]
            self._recent_set[old] -= 1
            if not self._recent_set[old]:
                del self._recent_set[old]
        self._recent.append(payload)
        self._recent_set[payload] += 1

    def finish(self) -> dict:
        """The per-key counts, gaps counted now; and the keyboard commands on the bus that were never answered."""
        for key, count in self.keys.items():
            missing = set(count.missing)
            if key == self.commands_key:  # cancelled, dropped, or still waiting in the queue: not lost
                missing -= self.explained | (self.enqueued - self.finished)
            count.gaps = len(missing) + count.lost_far
            count.first_missing = sorted(missing)[:10]
        unanswered = sorted(f"{s}/{n}" for s, n in self.keyboard - self.answered)
        return {"keys": {k: c.to_json() for k, c in sorted(self.keys.items())}, "events": dict(self.events),
                "keyboard_commands_seen": len(self.keyboard), "keyboard_unanswered": unanswered,
                "safety_holds": list(self.safety_holds)}


def _automatic(reason: str | None) -> bool:
    """A hold the controller made itself, as its reason words it (edge.controller.grammar): the deadman's, or a
    station's lost liveliness; an operator's CROSS or keyboard hold names its input instead."""
    return bool(reason) and (reason.startswith("deadman") or reason.endswith(" lost"))
