"""MockRobot: the Robot Protocol without physics, so the real controller, CLI and config machinery run where
pybullet is not installed (an edge-only install) and in the controller's tests.

    gesturelink controller --robot mock --listen tcp/127.0.0.1:7447

It keeps the sim's contract: the same reports in the same order (started, delivered or returned, done; failed with
a reason when a skill's preconditions do not hold), RobotBusy while a skill runs or the robot holds, a hold that
freezes the skill's progress and a resume that continues it, its clock advancing in whole control steps. Each
skill takes `task_s` of the robot's clock (0: all its reports on the next step). Where a tool is follows from the
skills (the sim measures it instead), and every call it got is kept in `calls`, for tests and for a person reading.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Literal

from edge import wire
from edge.cell.config import HOME_JOINTS_RAD, MockRobotConfig
from edge.cell.robot import GRIPPER, SLOT, Report, ReportKind, RobotBusy, RobotState, Skill

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Call:
    """One call the robot got: when (its clock, s), which, and the skill for a start."""

    time_s: float
    name: Literal["start", "hold", "resume"]
    skill: Skill | None = None


class MockRobot:
    def __init__(self, cfg: MockRobotConfig | None = None):
        self.cfg = cfg or MockRobotConfig()
        self.time_s = 0.0
        self.steps = 0
        self.calls: list[Call] = []
        self.tool_at: dict[str, str] = {str(t): SLOT for t in wire.TOOLS}
        self._skill: Skill | None = None
        self._progress_s = 0.0  # of the running skill, held time excluded
        self._sent: set[ReportKind] = set()  # reports the running skill has made
        self._holding = False
        self._fault: str | None = None
        self._reports: list[Report] = []
        self._debt_s = 0.0
        log.info("mock robot ready: %g s per skill, stations %s", self.cfg.task_s, ", ".join(self.cfg.stations))

    # ---- the Robot Protocol ----------------------------------------------------------------------------------------

    def start(self, skill: Skill) -> None:
        self.calls.append(Call(self.time_s, "start", skill))
        if self._skill is not None or self._holding:
            raise RobotBusy(f"start({skill.describe()}) while {'holding' if self._holding else 'running'}")
        log.info("skill %s begins at t=%.3f s", skill.describe(), self.time_s)
        self._skill, self._progress_s, self._sent, self._fault = skill, 0.0, set(), None
        why = self._refusal(skill)
        if why is not None:
            self._fail(why)

    def hold(self) -> None:
        self.calls.append(Call(self.time_s, "hold"))
        if not self._holding:
            self._holding = True
            log.info("HOLD at t=%.3f s (%s)", self.time_s, self._skill.describe() if self._skill else "idle")

    def resume(self) -> None:
        self.calls.append(Call(self.time_s, "resume"))
        if self._holding:
            self._holding = False
            log.info("resume at t=%.3f s (%s)", self.time_s, self._skill.describe() if self._skill else "idle")

    def step(self, dt_s: float) -> list[Report]:
        self._debt_s += dt_s
        while self._debt_s >= self.cfg.time_step_s * (1 - 1e-9):  # whole control steps, as the sim's physics
            self._debt_s -= self.cfg.time_step_s
            self.steps += 1
            self.time_s = self.steps * self.cfg.time_step_s
            if self._skill is not None and not self._holding:
                self._advance(self.cfg.time_step_s)
        out, self._reports = self._reports, []
        return out

    def state(self) -> RobotState:
        mode = "fault" if self._fault else "holding" if self._holding else "moving" if self._skill else "idle"
        in_hand = next((int(t) for t, at in self.tool_at.items() if at == GRIPPER), None)
        return RobotState(mode=mode, task=self._skill.describe() if self._skill else None, tool_in_hand=in_hand,
                          tool_at=dict(self.tool_at), joints_rad=HOME_JOINTS_RAD)

    def close(self) -> None:
        log.info("closed the mock robot after %.2f s and %d calls", self.time_s, len(self.calls))

    # ---- internals -------------------------------------------------------------------------------------------------

    def _refusal(self, skill: Skill) -> str | None:
        """The sim's preconditions, on the locations this robot keeps."""
        in_hand = self.state().tool_in_hand
        if skill.name == "fetch":
            if skill.station not in self.cfg.stations:
                return f"no hand-over zone for station {skill.station!r}"
            if self.tool_at[str(skill.tool)] != SLOT or in_hand is not None:
                return f"tool {skill.tool} is not in its slot ({self.tool_at[str(skill.tool)]})"
        elif skill.name == "return":
            tool = skill.tool if skill.tool is not None else in_hand
            if tool is None:
                return "return: no tool named and none in hand"
            if in_hand not in (None, tool):
                return f"return {tool}: hand holds tool {in_hand}"
        return None

    def _advance(self, dt: float) -> None:
        skill = self._skill
        if "started" not in self._sent:
            self._report("started")
            if skill.name != "home":  # picked up at once: the tool is in the gripper while the skill runs
                self.tool_at[str(self._tool(skill))] = GRIPPER
        self._progress_s += dt
        goal = "delivered" if skill.name == "fetch" else "returned" if skill.name == "return" else None
        if goal and goal not in self._sent and self._progress_s >= self.cfg.deliver_at * self.cfg.task_s - 1e-9:
            self.tool_at[str(self._tool(skill))] = skill.station if skill.name == "fetch" else SLOT
            self._report(goal)
        if self._progress_s >= self.cfg.task_s - 1e-9:
            self._report("done")
            self._skill = None

    def _tool(self, skill: Skill) -> int:
        if skill.tool is not None:
            return skill.tool
        return next(int(t) for t, at in self.tool_at.items() if at == GRIPPER)  # checked at start

    def _report(self, kind: ReportKind, reason: str | None = None) -> None:
        log.info("skill %s: %s at t=%.3f s%s", self._skill.describe(), kind, self.time_s,
                 f" ({reason})" if reason else "")
        self._sent.add(kind)
        self._reports.append(Report(kind, self._skill, round(self.time_s, 6), reason))

    def _fail(self, reason: str) -> None:
        self._report("failed", reason)
        self._fault, self._skill = reason, None
