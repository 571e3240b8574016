"""The control loop: the grammar, a Robot and the action log, stepped on an explicit clock.

The Zenoh service and the offline replay both drive this one class, so what runs on the plant and what a replayed
gesture log produces cannot disagree. It never reads a clock itself: the service passes wall time, the replay and
the KPI runs pass simulated time, which makes a replay bit-for-bit repeatable.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import IO, Any

from edge import captions, wire
from edge.cell.robot import Robot, RobotBusy, Skill
from edge.controller.config import ControllerConfig
from edge.controller.grammar import Grammar, Output, Snapshot

log = logging.getLogger(__name__)


class ActionLog:
    """JSON lines: every input, command, event and state change, with the controller's time (us). Kept in memory
    (`records`) and, given a path, written as it happens (flushed per line, so a crash leaves what happened)."""

    def __init__(self, path: str | Path | None = None):
        self.records: list[dict[str, Any]] = []
        self._file: IO[str] | None = None
        if path is not None:
            path = Path(path)
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file = path.open("w")
            log.info("action log: %s", path)

    def write(self, t_us: int, kind: str, body: dict[str, Any]) -> None:
        rec = {"t_us": t_us, "kind": kind, **body}
        self.records.append(rec)
        if self._file is not None:
            self._file.write(json.dumps(rec, sort_keys=True) + "\n")
            self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


class ControlLoop:
    def __init__(self, cfg: ControllerConfig, robot: Robot, action_log: ActionLog | None = None):
        self.cfg, self.robot = cfg, robot
        self.log = action_log or ActionLog()
        self.grammar = Grammar(cfg.grammar, cfg.cell, cfg.cobot, cfg.robot.stations)
        self._last_state: tuple | None = None
        self.grammar.sync(robot.state().tool_at)
        self.last_gesture: wire.GestureEvent | None = None
        self.last_command: wire.CobotCommand | None = None
        recorder = getattr(robot, "recorder", None)  # the sim's GIF: label it as the operator display reads
        if recorder is not None:
            recorder.captions = self.captions

    # ---- inputs ----------------------------------------------------------------------------------------------------

    def on_gesture(self, ev: wire.GestureEvent, now_us: int, arrival_us: int | None = None) -> list[Output]:
        """`arrival_us`: when the sample reached this process (the action log then tells transport from queueing)."""
        self.log.write(now_us, "input", {"origin": "gesture", "station": ev.station, "seq": ev.seq, "what": ev.label,
                                         "published_us": ev.published_time_us, "arrival_us": arrival_us})
        self.last_gesture = ev
        return self._apply(self.grammar.gesture(ev, now_us), now_us)

    def on_request(self, cmd: wire.CobotCommand, now_us: int, arrival_us: int | None = None) -> list[Output]:
        self.log.write(now_us, "input", {"origin": cmd.origin, "station": cmd.station, "seq": cmd.seq,
                                         "what": cmd.action, "tool": cmd.tool, "published_us": cmd.issued_time_us,
                                         "arrival_us": arrival_us})
        return self._apply(self.grammar.request(cmd, now_us), now_us)

    def on_liveliness(self, station: str, alive: bool, now_us: int) -> list[Output]:
        self.log.write(now_us, "liveliness", {"station": station, "alive": alive})
        return self._apply(self.grammar.liveliness(station, alive, now_us), now_us)

    def on_heartbeat(self, station: str, sensor_ok: bool, now_us: int, source: str = "runtime") -> list[Output]:
        """Not logged: twenty a second per station and source. What the deadman decides is (a "held" event)."""
        return self._apply(self.grammar.heartbeat(station, sensor_ok, now_us, source), now_us)

    def on_malformed(self, key: str, reason: str, now_us: int) -> list[Output]:
        self.log.write(now_us, "malformed", {"key": key, "reason": reason})
        return self._apply(self.grammar.malformed(reason, now_us), now_us)

    # ---- time ------------------------------------------------------------------------------------------------------

    def step(self, now_us: int, stalled_us: int = 0) -> list[Output]:
        """Advance the robot one fixed time step; route its reports through the grammar, then log the state if it
        changed (after the reports, so the log reads: event, then the state it led to). `stalled_us`: how long
        the caller was away before this step (Grammar.tick)."""
        out = self.grammar.tick(now_us, stalled_us)
        for report in self.robot.step(self.cfg.robot.time_step_s):
            out += self.grammar.robot(report.kind, now_us, report.reason)
        self.grammar.sync(self.robot.state().tool_at)
        done = self._apply(out, now_us)
        state = self.robot.state()
        changed = (state.mode, state.task, state.tool_in_hand, tuple(sorted(state.tool_at.items())))
        if changed != self._last_state:
            self._last_state = changed
            self.log.write(now_us, "state", {"mode": state.mode, "task": state.task,
                                             "tool_in_hand": state.tool_in_hand, "tool_at": state.tool_at})
        return done

    def snapshot(self) -> Snapshot:
        """The grammar's state now (selections, holds, queue, running task, counters, silent stations)."""
        return self.grammar.snapshot()

    def state_message(self, now_us: int) -> wire.CobotState:
        """The robot's state and the grammar's (pending selections, holds, queue), for observers and the display."""
        g = self.snapshot()
        return self.robot.state().to_wire(self.cfg.cell, self.cfg.cobot, now_us).model_copy(
            update={"selections": g.selections, "holds": g.holds_wire(), "queued": len(g.queue)})

    def captions(self) -> tuple[str, str, str]:
        """What the operator display shows now: the gesture recognised, the last command, the cobot's mode."""
        g, state = self.last_gesture, self.robot.state()
        return (f"gesture: {captions.gesture(g.label, g.score)} ({g.station})" if g else "gesture: -",
                f"command: {captions.task(self.last_command)}", f"cobot: {captions.mode(state.mode, state.task)}")

    @property
    def busy(self) -> bool:
        """A task runs or waits (holding counts: the task is only paused)."""
        return self.snapshot().busy

    # ---- outputs ---------------------------------------------------------------------------------------------------

    def _apply(self, out: list[Output], now_us: int) -> list[Output]:
        """Log every message and hand commands to the robot; returns all of them, for publication."""
        done: list[Output] = []
        for msg in out:
            self.log.write(now_us, msg.kind, msg.model_dump(exclude={"schema_version", "kind", "cell", "cobot"}))
            done.append(msg)
            if isinstance(msg, wire.CobotCommand):
                self.last_command = msg
                done += self._execute(msg, now_us)
        return done

    def _execute(self, cmd: wire.CobotCommand, now_us: int) -> list[Output]:
        if cmd.action == "hold":
            self.robot.hold()
        elif cmd.action == "resume":
            self.robot.resume()
        elif cmd.action in ("fetch", "return", "home"):
            try:
                self.robot.start(Skill(cmd.action, tool=cmd.tool, station=cmd.station))
            except RobotBusy as e:  # the grammar sequences tasks, so this is a bug: fail the task, keep running
                log.error("robot refused command %d: %s", cmd.seq, e)
                return self._apply(self.grammar.robot("failed", now_us, f"robot busy: {e}"), now_us)
        return []
