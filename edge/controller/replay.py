"""Offline replay: a log of operator inputs through the real grammar and the simulated cell, on simulated time.

The input log is JSON lines, one wire message per line: GestureEvent (delivered at its published_time_us) or a
keyboard CobotCommand (at its issued_time_us); a line {"kind": "alive", "station": "s1", "alive": false,
"time_us": ...} replays a liveliness change. The controller's clock starts at the first input, so the same log
gives the same action log, line for line.

    gesturelink run --source replay --input runs/syn.jsonl --speed 0 --cell cell1 --station s1 --events runs/gestures.jsonl
    gesturelink cell replay runs/gestures.jsonl --action-log runs/actions.jsonl --record runs/replay.gif
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from edge import wire
from edge.cell.factory import open_robot
from edge.cell.robot import Robot
from edge.controller.config import ControllerConfig
from edge.controller.loop import ActionLog, ControlLoop
from edge.errors import GesturelinkError, InputError, read_lines

log = logging.getLogger(__name__)

TAIL_S = 0.5  # simulated time after the last task finishes, so trailing events and state changes are logged


@dataclass(frozen=True)
class Timed:
    """An input and when it reaches the controller (us, on the replay's clock)."""

    arrival_us: int
    message: wire.GestureEvent | wire.CobotCommand | tuple[str, bool]  # (station, alive) for liveliness


def read_inputs(path: str | Path, latency_us: int = 0) -> list[Timed]:
    """The inputs of a log file, in arrival order; a bad line is an InputError naming file and line."""
    out = []
    for n, line in enumerate(read_lines(path, "input log"), 1):
        if line.strip():
            out.append(_parse(path, n, line, latency_us))
    return sorted(out, key=lambda t: t.arrival_us)


def _parse(path, n: int, line: str, latency_us: int) -> Timed:
    try:
        kind = json.loads(line).get("kind")
    except (ValueError, AttributeError, RecursionError):
        raise InputError(path, "not a JSON object", line=n) from None
    try:
        if kind == "gesture":
            ev = wire.decode(wire.GestureEvent, line, f"line {n}")
            return Timed(ev.published_time_us + latency_us, ev)
        if kind == "command":
            cmd = wire.decode(wire.CobotCommand, line, f"line {n}")
            return Timed(cmd.issued_time_us + latency_us, cmd)
        if kind == "alive":
            rec = json.loads(line)
            t, station, alive = rec["time_us"], rec["station"], rec["alive"]
            if type(t) is not int or not 0 <= t <= 2**53 or type(alive) is not bool or not isinstance(station, str):
                raise ValueError("alive: time_us an integer 0..2^53, station a string, alive true or false")
            return Timed(t, (wire.check_station(station), alive))
    except (GesturelinkError, KeyError, ValueError, TypeError) as e:  # WireError is a GesturelinkError
        raise InputError(path, str(e), line=n) from None
    raise InputError(path, f"kind {kind!r}: expected gesture, command or alive", line=n)


def run(cfg: ControllerConfig, inputs: list[Timed], action_log: str | Path | None = None,
        max_sim_s: float = 300.0) -> list[dict[str, Any]]:
    """Replay `inputs` (arrival-ordered) through the robot cfg.robot opens; the action log records."""
    alog = ActionLog(action_log)
    cell = open_robot(cfg.robot)
    try:
        loop = ControlLoop(cfg, cell, alog)
        t0_us = inputs[0].arrival_us if inputs else 0
        drive(loop, cell, inputs, t0_us, max_sim_s)
    finally:
        cell.close()
        alog.close()
    return alog.records


class Operator(Protocol):
    """Inputs that depend on what the cell has done so far (the KPI's scripted operator)."""

    finished: bool

    def poll(self, loop: ControlLoop, now_us: int) -> list[Any]:
        """Messages to deliver now, given the action log so far."""
        ...


def drive(loop: ControlLoop, cell: Robot, inputs: list[Timed], t0_us: int, max_sim_s: float,
          operator: Operator | None = None) -> None:
    """Step the loop on simulated time from t0_us, delivering each input when it is due, until every input is in,
    no task runs or waits, the operator (if any) is finished, and TAIL_S has passed; or until max_sim_s."""
    pending = list(inputs)
    idle_since = None
    while cell.time_s < max_sim_s:
        now_us = t0_us + round(cell.time_s * 1e6)
        while pending and pending[0].arrival_us <= now_us:
            deliver(loop, pending.pop(0).message, now_us)
        for message in operator.poll(loop, now_us) if operator is not None else ():
            deliver(loop, message, now_us)
        loop.step(now_us)
        if pending or loop.busy or (operator is not None and not operator.finished):
            idle_since = None
        elif idle_since is None:
            idle_since = cell.time_s
        elif cell.time_s - idle_since >= TAIL_S:
            return
    log.warning("replay stopped at the %.0f s simulated-time limit", max_sim_s)


def deliver(loop: ControlLoop, message, now_us: int) -> None:
    if isinstance(message, wire.GestureEvent):
        loop.on_gesture(message, now_us)
    elif isinstance(message, wire.CobotCommand):
        loop.on_request(message, now_us)
    else:
        loop.on_liveliness(message[0], message[1], now_us)
