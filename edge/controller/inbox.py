"""The controller's inbox: one bounded queue per station and lane, holds first, each station within its budget.

Urgency comes from the key and the station, never from the priority a sender picks (a sender chooses its own
priority, and the router's access control does not bound it):

- Each known station has its own subscription per lane (hold, gesture, keys, and its heartbeats), each with its
  own bounded queue kept by Zenoh in Rust (a ring: when full, the oldest goes): receiving never waits for Python,
  and a flood on one station's lane fills only that queue.
- Only the hold lane is urgent. The loop looks at the hold lanes between every input and physics step and takes at
  most `hold_budget` holds per station per look, the stations in turn (the first station changes each look): a
  station flooding its own hold lane, at any priority, makes another station's hold wait for one of its holds at
  most, never for its whole flood.
- Gestures and keys are taken at most `budget` per station and lane per loop iteration, read from Zenoh's ring
  only then, so a flood costs the loop that budget and nothing more.
- A payload larger than `max_payload` bytes is refused by its size before it is copied or parsed.
- Heartbeats are read (latest per station and source) when the loop asks, which it does right before every
  deadman check, and stamped with the controller's clock then: a heartbeat that arrived while the controller was
  stalled still counts as heard.
- Stations the controller does not know are not subscribed to at all: with the router's access control binding
  each edge box and keyboard to its own station, nobody else can write a known station's keys.

Liveliness changes are rare and each matters: they come through a callback that only copies them.
"""

from __future__ import annotations

import threading
import time
from collections import Counter, deque
from contextlib import ExitStack
from dataclasses import dataclass
from typing import Iterable

import zenoh

from edge import wire

LANES = ("hold", "gesture", "keys")
BEATS = {"heartbeat": "runtime", "keyboard_heartbeat": "keyboard"}  # heartbeat key -> the source it watches
TOPICS = (*LANES, *BEATS)
HEARTBEAT_QUEUE = 8  # only the newest heartbeat matters


@dataclass(frozen=True)
class Item:
    topic: str  # "hold" | "gesture" | "keys" | "heartbeat" | "keyboard_heartbeat" | "alive"
    station: str
    key: str
    payload: bytes
    kind: zenoh.SampleKind
    arrival_us: int  # the controller's wall clock when the loop read the sample (or, for liveliness, this process)
    refused: str | None = None  # why it was refused unread (its size); then `payload` is empty


class Inbox:
    def __init__(self, cell: str, stations: Iterable[str], size: int, budget: int, hold_budget: int = 1,
                 max_payload: int = 8192):
        self.cell, self.stations, self.size, self.budget = cell, sorted(stations), size, budget
        self.hold_budget, self.max_payload = hold_budget, max_payload
        self._subs: dict[tuple[str, str], zenoh.Subscriber] = {}
        self._alive: deque[Item] = deque()
        self._lock = threading.Lock()  # guards _alive (filled on a Zenoh thread)
        self._turn = 0  # which station's hold lane is looked at first
        self.oversize: Counter[str] = Counter()  # "<topic>/<station>" -> payloads refused unread for their size

    def declare(self, session: zenoh.Session, stack: ExitStack, log) -> None:
        for station in self.stations:
            for topic in TOPICS:
                key = wire.station_key(self.cell, station, topic)
                size = HEARTBEAT_QUEUE if topic in BEATS else self.size
                log.info("Declaring subscriber on '%s' (its own queue of %d)", key, size)
                self._subs[(topic, station)] = stack.enter_context(
                    session.declare_subscriber(key, zenoh.handlers.RingChannel(size)))
        alive = wire.stations_key(self.cell, "alive")
        log.info("Declaring liveliness subscriber on '%s' (history)", alive)
        stack.enter_context(session.liveliness().declare_subscriber(alive, self._on_alive, history=True))

    def _on_alive(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        item = Item("alive", key.split("/")[2] if key.count("/") == 3 else "", key, b"", sample.kind,
                    time.time_ns() // 1000)
        with self._lock:
            self._alive.append(item)  # unbounded: one per token change, and only the router sends them

    def _read(self, topic: str, station: str, n: int) -> list[Item]:
        """Up to `n` samples from one queue, each refused by its size before it is copied."""
        sub, out, now = self._subs[(topic, station)], [], time.time_ns() // 1000
        for _ in range(n):
            sample = sub.try_recv()
            if sample is None:
                break
            key, size = str(sample.key_expr), len(sample.payload)
            if size > self.max_payload:
                self.oversize[f"{topic}/{station}"] += 1
                out.append(Item(topic, station, key, b"", sample.kind, now,
                                f"{key}: payload of {size} bytes refused unread (at most {self.max_payload})"))
            else:
                out.append(Item(topic, station, key, sample.payload.to_bytes(), sample.kind, now))
        return out

    def take_urgent(self) -> list[Item]:
        """Liveliness changes, then up to `hold_budget` holds per station, the stations in turn. The loop calls
        this between inputs and physics steps too, so a hold never waits for a busy iteration."""
        with self._lock:
            out = list(self._alive)
            self._alive.clear()
        n = len(self.stations)
        self._turn = (self._turn + 1) % n
        for i in range(n):
            out += self._read("hold", self.stations[(self._turn + i) % n], self.hold_budget)
        return out

    def beats(self) -> list[Item]:
        """The newest heartbeat of each station and source waiting now (older ones only say the same)."""
        out = []
        for station in self.stations:
            for topic in BEATS:
                got = self._read(topic, station, HEARTBEAT_QUEUE)
                if got:
                    out.append(got[-1])
        return out

    def take(self) -> tuple[list[Item], list[Item]]:
        """(holds and liveliness changes, up to `budget` other inputs per station lane). Heartbeats are not among
        them: they are read by `beats` right before each deadman check, and only there."""
        first = self.take_urgent()
        rest = [item for station in self.stations for topic in LANES[1:]
                for item in self._read(topic, station, self.budget)]
        return first, rest
