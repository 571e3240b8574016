"""The paper's baseline input: an operator's keyboard at a station, publishing CobotCommands (origin "keyboard") on
gesturelink/<cell>/<station>/keys for the controller to admit, check and queue exactly like gesture commands.

    1-4 select a tool   g fetch it here   e return the tool here   d cancel   x hold   o resume

A digit only selects (locally, expiring like a gesture selection); `g` sends the fetch. `--script FILE` replays
timed keys ("<seconds> <key>" per line, '#' comments) so a KPI run needs no terminal. A keyboard can hold the arm,
so it heartbeats on .../keyboard_heartbeat from its own thread: a frozen keyboard station is held by the
controller's deadman, not only when its liveliness lease runs out seconds later.

    gesturelink keyboard --cell cell1 --station s1 --connect tcp/127.0.0.1:7447 --script runs/keys.txt --linger 20
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, TextIO

import zenoh
from pydantic import Field

from edge import bus, captions, wire
from edge.cellspec import CellSpec, FromCellSpec, one_of
from edge.controller.gate import Selection
from edge.errors import InputError, read_lines

log = logging.getLogger(__name__)

ACTIONS = {"g": "fetch", "e": "return", "d": "cancel", "x": "hold", "o": "resume"}
TOOL_KEYS = {str(t): t for t in wire.TOOLS}
HELP = "1-4 select, g fetch, e return, d cancel, x hold, o resume"
MAX_SCRIPT_S = 86_400.0  # a key script spans at most a day


class KeyboardConfig(FromCellSpec):
    """`gesturelink keyboard`. With a cell spec, the cell, the cobot, the selection timeout and the heartbeat period
    are the spec's, and the station must be one of its stations."""

    cell: str = Field("cell1", description="cell id")
    cobot: str = Field("arm1", description="cobot the commands are for")
    station: str = Field("s1", description="the station this keyboard stands at; every command names it")
    selection_timeout_s: float = Field(6.0, gt=0, le=60, description="a digit not followed by g within this expires, "
                                                                     "s (the same rule as a gesture selection)")
    wait_for_controller_s: float = Field(3.0, ge=0, le=600, description="wait this long for the controller's "
                                         "subscription before the first key, s: a key sent before it is lost")
    heartbeat_period_s: float = Field(
        0.05, ge=0.01, le=1.0, description="s between heartbeats on .../keyboard_heartbeat (with a cell spec: its "
                                           "heartbeat_period_ms). Safety: the controller's deadman must be at least "
                                           "3 periods (edge.cellspec.MIN_DEADMAN_PERIODS; it warns otherwise)")
    linger_s: float = Field(0.0, ge=0, le=3600,
                            description="stay up this long after the last key, s: the station's liveliness token "
                                        "goes when the keyboard does, and the controller then holds its running task")
    zenoh: bus.ZenohConfig = bus.ZenohConfig()

    @classmethod
    def spec_facts(cls, spec: CellSpec, data: dict[str, Any]) -> dict[str, Any]:
        path = Path(data["cell_spec"])
        return {"cell": spec.cell, "station": one_of(spec, path, "station", data.get("station"), list(spec.stations)),
                "cobot": one_of(spec, path, "cobot", data.get("cobot"), spec.cobots),
                "selection_timeout_s": spec.grammar.selection_timeout_s,
                "heartbeat_period_s": spec.heartbeat_period_ms / 1000}


class KeyComposer:
    """Key presses to commands: the keyboard's half of the grammar (the selection); the controller does the rest."""

    def __init__(self, cfg: KeyboardConfig):
        self.cfg = cfg
        self.seq = 0
        self.selection: Selection | None = None

    def press(self, key: str, now_us: int) -> tuple[wire.CobotCommand | None, str]:
        """(command to publish or None, one line for the operator)."""
        if self.selection is not None and self.selection.expired(now_us):
            self.selection = None
        if key in TOOL_KEYS:
            self.selection = Selection(TOOL_KEYS[key], None, now_us, self.cfg.selection_timeout_s)
            return None, f"tool {TOOL_KEYS[key]} selected: g to fetch it"
        action = ACTIONS.get(key)
        if action is None:
            return None, f"key {key!r} means nothing here ({HELP})"
        tool = None
        if action == "fetch":
            if self.selection is None:
                return None, "no tool selected: press 1-4 first"
            tool = self.selection.tool
        if action in ("fetch", "cancel") and self.selection is not None:
            self.selection = None
            if action == "cancel":
                return None, "selection cancelled"
        self.seq += 1
        cmd = wire.CobotCommand(seq=self.seq, cell=self.cfg.cell, cobot=self.cfg.cobot, action=action, tool=tool,
                                station=self.cfg.station, origin="keyboard", issued_time_us=now_us)
        return cmd, f"sent {captions.task(cmd)} (seq {self.seq})"


@dataclass(frozen=True)
class TimedKey:
    at_s: float
    key: str


def read_script(path: str | Path) -> list[TimedKey]:
    """`<seconds> <key>` per line, seconds from the start, non-decreasing."""
    keys: list[TimedKey] = []
    for n, raw in enumerate(read_lines(path, "key script"), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        try:
            at = float(parts[0])
        except ValueError:
            at = float("nan")
        if not 0 <= at <= MAX_SCRIPT_S:  # NaN fails too; an infinite time would wait forever
            raise InputError(path, f"{parts[0][:40]!r} is not a time in seconds (0 to {MAX_SCRIPT_S:g})", line=n)
        if len(parts) != 2 or len(parts[1]) != 1:
            raise InputError(path, "expected '<seconds> <key>'", line=n)
        if keys and at < keys[-1].at_s:
            raise InputError(path, f"time {at} goes backwards", line=n)
        keys.append(TimedKey(at, parts[1]))
    return keys


def stdin_keys(stream: TextIO) -> Iterator[TimedKey]:
    """Each line typed is one or more keys, sent as soon as Enter is pressed (line-buffered, so it works on any
    terminal and through a pipe)."""
    for line in stream:
        for ch in line.strip():
            yield TimedKey(0.0, ch)


@dataclass(frozen=True)
class Sent:
    sent: int  # commands published
    unheard: int  # of those, how many went out while no controller subscribed: they reached nobody


def run(cfg: KeyboardConfig, keys: Iterable[TimedKey], paced: bool = True,
        echo: Callable[[str], None] = print) -> Sent:
    """Publish the commands the keys make. `paced`: wait for each key's time. A command published while no
    controller subscribes is said at once and counted: the CLI exits non-zero for a script with any."""
    key = wire.station_key(cfg.cell, cfg.station, "keys")
    sent = unheard = 0
    with bus.open_session(cfg.zenoh) as session:
        log.info("Declaring publisher on '%s'", key)
        alive = wire.station_key(cfg.cell, cfg.station, "alive")
        log.info("Declaring liveliness token on '%s'", alive)
        # the keyboard is the station's input: the controller holds a task of this station when it goes away.
        # `x` (hold) goes out on the hold lane (.../hold): REAL_TIME priority, blocking rather than dropping, so no
        # other traffic delays or drops the stop, and the controller reads it from a queue nothing else fills.
        hold_key = wire.station_key(cfg.cell, cfg.station, "hold")
        with session.declare_publisher(key, encoding=bus.JSON, express=True,
                                       priority=zenoh.Priority.INTERACTIVE_HIGH) as pub, \
                session.declare_publisher(hold_key, encoding=bus.JSON, express=True, priority=zenoh.Priority.REAL_TIME,
                                          congestion_control=zenoh.CongestionControl.BLOCK) as hold_pub, \
                session.liveliness().declare_token(alive), _Heartbeat(session, cfg):
            deadline = time.monotonic() + cfg.wait_for_controller_s
            for p, k in ((pub, key), (hold_pub, hold_key)):  # each publisher learns of the controller on its own
                _wait_for_subscriber(p, k, max(0.0, deadline - time.monotonic()))
            composer, t0 = KeyComposer(cfg), time.monotonic()
            for k in keys:
                if paced:
                    time.sleep(max(0.0, t0 + k.at_s - time.monotonic()))
                cmd, line = composer.press(k.key, time.time_ns() // 1000)
                if cmd is not None:
                    p, k = (hold_pub, hold_key) if cmd.action == "hold" else (pub, key)
                    heard = p.matching_status.matching
                    p.put(cmd.to_bytes())
                    sent += 1
                    if not heard:
                        unheard += 1
                        line += f": NO CONTROLLER subscribes to {k}, nobody received it"
                        log.error("%s %s (seq %d) reached no controller on '%s'", cmd.action, cmd.tool or "",
                                  cmd.seq, k)
                echo(line)
            time.sleep(max(0.1, cfg.linger_s))  # at least: let the last put leave before the session closes
    return Sent(sent, unheard)


class _Heartbeat:
    """The keyboard's heartbeat, from its own thread at a fixed period, while the context is open."""

    def __init__(self, session: zenoh.Session, cfg: KeyboardConfig):
        self.cfg, self.key = cfg, wire.station_key(cfg.cell, cfg.station, "keyboard_heartbeat")
        log.info("Declaring publisher on '%s' (every %.0f ms)", self.key, cfg.heartbeat_period_s * 1e3)
        # the deadman's evidence travels like a hold: REAL_TIME, blocking its own thread rather than dropping
        self.pub = session.declare_publisher(self.key, encoding=bus.JSON, express=True,
                                             priority=zenoh.Priority.REAL_TIME,
                                             congestion_control=zenoh.CongestionControl.BLOCK)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, name="keyboard-heartbeat", daemon=True)

    def __enter__(self) -> "_Heartbeat":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.pub.undeclare()

    def _beat(self) -> None:
        period, seq, next_at = self.cfg.heartbeat_period_s, 0, time.monotonic()
        while not self._stop.wait(max(0.0, next_at - time.monotonic())):
            next_at = max(next_at + period, time.monotonic())  # after a freeze: keep the rate, no burst
            msg = wire.Heartbeat(source="keyboard", seq=seq, cell=self.cfg.cell, station=self.cfg.station,
                                 period_ms=period * 1e3, sensor="ok", frame_rate_hz=0.0,
                                 subscribers=bool(self.pub.matching_status.matching), time_us=time.time_ns() // 1000)
            self.pub.put(msg.to_bytes())
            seq += 1


def _wait_for_subscriber(pub, key: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not pub.matching_status.matching:
        if time.monotonic() > deadline:
            log.warning("no controller subscribed to '%s' after %.1f s: sending anyway", key, timeout_s)
            return
        time.sleep(0.01)
    log.info("controller subscribed to '%s'", key)


def keys_from(script: Path | None) -> Iterable[TimedKey]:
    if script is not None:
        return read_script(script)
    print(f"keys: {HELP}; Enter sends", file=sys.stderr)
    return stdin_keys(sys.stdin)
