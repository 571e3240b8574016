"""SimCell: the Robot Protocol in pybullet. Fixed time step, one skill at a time, hold and resume, honest state.

    cell = SimCell(SimCellConfig())
    cell.start(Skill("fetch", tool=2, station="s1"))
    while cell.state().mode == "moving":
        reports = cell.step(cell.cfg.time_step_s)

Tool locations in `state()` are measured from the physics (where each body actually is), not inferred from which
skills ran: a tool knocked off its slot reads "bench", and the controller will not fetch it blindly.
"""

from __future__ import annotations

import logging
import math
import numpy as np
import pybullet as p

from edge.cell import scene as scene_mod
from edge.cell.arm import Arm
from edge.cell.config import SimCellConfig
from edge.cell.record import GifRecorder
from edge.cell.robot import BENCH, GRIPPER, SLOT, Report, ReportKind, RobotBusy, RobotState, Skill
from edge.cell.scene import BENCH_TOP_Z, ZONE_HALF_M
from edge.cell.skills import Primitive, SkillFailed, plan

log = logging.getLogger(__name__)

SETTLE_S = 0.2  # let the tools come to rest on the rack before the first command
RESTING_Z_TOLERANCE_M = 0.01  # a tool more than 1 cm above its surface is not "in" its slot or zone


class SimCell:
    def __init__(self, cfg: SimCellConfig | None = None):
        self.cfg = cfg or SimCellConfig()
        self.client = scene_mod.connect(self.cfg.gui)
        self.scene = scene_mod.build(self.client, self.cfg)
        self.arm = Arm(self.scene, self.cfg)
        self.time_s = 0.0
        self.steps = 0
        self.held: int | None = None
        self._skill: Skill | None = None
        self._plan: list[Primitive] = []
        self._i = 0
        self._begun = False
        self._started = False
        self._holding = False
        self._fault: str | None = None
        self._reports: list[Report] = []
        self._debt_s = 0.0
        self.recorder = GifRecorder(self.client, self.cfg.record) if self.cfg.record.path else None
        for _ in range(round(SETTLE_S / self.cfg.time_step_s)):
            self._physics_step()
        self.time_s, self.steps = 0.0, 0  # the cell's clock starts once it stands ready

    # ---- the Robot Protocol ----------------------------------------------------------------------------------------

    def start(self, skill: Skill) -> None:
        if self._skill is not None or self._holding:
            raise RobotBusy(f"start({skill.describe()}) while {'holding' if self._holding else 'running'}")
        log.info("skill %s begins at t=%.3f s", skill.describe(), self.time_s)
        self._skill, self._i, self._begun, self._started, self._fault = skill, 0, False, False, None
        try:
            self._plan = plan(self, self._check(skill))
        except SkillFailed as e:
            self._fail(str(e))

    def hold(self) -> None:
        if not self._holding:
            self._holding = True
            self.arm.freeze()
            self._begun = False  # the paused primitive re-plans from where the arm froze when resumed
            log.info("HOLD at t=%.3f s (%s)", self.time_s, self._skill.describe() if self._skill else "idle")

    def resume(self) -> None:
        if self._holding:
            self._holding = False
            log.info("resume at t=%.3f s (%s)", self.time_s, self._skill.describe() if self._skill else "idle")

    def step(self, dt_s: float) -> list[Report]:
        self._debt_s += dt_s
        while self._debt_s >= self.cfg.time_step_s * (1 - 1e-9):
            self._debt_s -= self.cfg.time_step_s
            self._physics_step()
        out, self._reports = self._reports, []
        return out

    def state(self) -> RobotState:
        mode = "fault" if self._fault else "holding" if self._holding else "moving" if self._skill else "idle"
        return RobotState(mode=mode, task=self._skill.describe() if self._skill else None, tool_in_hand=self.held,
                          tool_at={str(n): self.location(n) for n in scene_mod.TOOL_NUMBERS},
                          joints_rad=tuple(round(float(q), 4) for q in self.arm.joints()),
                          tcp_m=tuple(round(float(v), 5) for v in self.arm.ee_position()))

    def close(self) -> None:
        if self.recorder is not None:
            self.recorder.save(self.cfg.record.path, self.cfg.time_step_s)
        self.arm.close()
        p.disconnect(self.client)
        log.info("closed pybullet client %d after %.2f s simulated", self.client, self.time_s)

    # ---- used by the skills ----------------------------------------------------------------------------------------

    def report(self, kind: ReportKind, reason: str | None = None) -> None:
        log.info("skill %s: %s at t=%.3f s%s", self._skill.describe(), kind, self.time_s,
                 f" ({reason})" if reason else "")
        self._reports.append(Report(kind, self._skill, round(self.time_s, 6), reason))

    def held_offset(self) -> np.ndarray:
        """Held tool's centre minus the commanded grasp point: fixed while it is attached."""
        pos, _ = self.scene.tool_pose(self.held)
        return np.asarray(pos) - self.arm.ik_position(self.arm.q_cmd)

    def location(self, tool: int) -> str:
        """Where the tool is: 'gripper', 'slot', a station id, or 'bench' (anywhere else)."""
        if self.held == tool:
            return GRIPPER
        (x, y, z), _ = self.scene.tool_pose(tool)
        half_h = self.scene.spec(tool).height / 2
        sx, sy, sz = self.scene.slots[tool]
        if math.hypot(x - sx, y - sy) <= self.cfg.slot_tolerance_m and abs(z - half_h - sz) < RESTING_Z_TOLERANCE_M:
            return SLOT
        for sid, (zx, zy) in self.scene.stations.items():
            on_bench = abs(z - half_h - BENCH_TOP_Z) < RESTING_Z_TOLERANCE_M
            if on_bench and abs(x - zx) <= ZONE_HALF_M and abs(y - zy) <= ZONE_HALF_M:
                return sid
        return BENCH

    # ---- internals -------------------------------------------------------------------------------------------------

    def _check(self, skill: Skill) -> Skill:
        """The physical preconditions, checked against what the cell measures now."""
        if skill.name == "fetch":
            if skill.station not in self.scene.stations:
                raise SkillFailed(f"no hand-over zone for station {skill.station!r}")
            if self.location(skill.tool) != SLOT or self.held is not None:
                raise SkillFailed(f"tool {skill.tool} is not in its slot ({self.location(skill.tool)})")
        elif skill.name == "return":
            tool = skill.tool if skill.tool is not None else self.held
            if tool is None:
                raise SkillFailed("return: no tool named and none in hand")
            if self.held not in (None, tool):
                raise SkillFailed(f"return {tool}: hand holds tool {self.held}")
        return skill

    def _physics_step(self) -> None:
        if self._skill is not None and not self._holding:
            self._advance()
        p.stepSimulation(physicsClientId=self.client)
        self.steps += 1
        self.time_s = self.steps * self.cfg.time_step_s
        if self.recorder is not None and self.steps % self.cfg.record.every_n_steps == 0:
            self.recorder.capture()

    def _advance(self) -> None:
        dt = self.cfg.time_step_s
        try:
            if not self._started:
                self._started = True
                self.report("started")
            prim = self._plan[self._i]
            if not self._begun:
                prim.begin(self)
                self._begun = True
            if prim.tick(self, dt):
                self._i, self._begun = self._i + 1, False
                if self._i == len(self._plan):
                    self.report("done")
                    self._skill = None
        except SkillFailed as e:
            self._fail(str(e))

    def _fail(self, reason: str) -> None:
        # a tool in hand stays in hand: opening the gripper after a failure could drop it anywhere
        self.arm.freeze()
        self.report("failed", reason)
        self._fault, self._skill = reason, None


def tool_error_m(cell: SimCell, tool: int) -> float:
    """How far (x-y) a tool stands from its slot: the return skill's accuracy."""
    (x, y, _), _ = cell.scene.tool_pose(tool)
    sx, sy, _ = cell.scene.slots[tool]
    return math.hypot(x - sx, y - sy)

