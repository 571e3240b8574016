"""Skills as short lists of motion primitives, executed one physics step at a time by SimCell.

A primitive is restartable: `begin` plans from wherever the arm stands now, so after a hold the same primitive
begins again and the skill carries on from where it froze. Targets are computed at `begin`, from what the cell
measures then (where the tool actually stands), not from where it was expected to be when the skill was planned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np
import pybullet as p

from edge.cell.arm import Arm
from edge.cell.config import SimCellConfig
from edge.cell.motion import FINGER_OPEN_M, Segment
from edge.cell.robot import ReportKind, Skill
from edge.cell.scene import BENCH_TOP_Z, RACK_TOP_Z, Scene

GRASP_DEPTH_M = 0.035  # grasp point this far below the tool's top: finger pads on the tool, hand clear of it
PLACE_CLEARANCE_M = 0.004  # a tool is released this high above its surface and drops the rest
MAX_TILT_RAD = 0.35  # a tool leaning more than 20 degrees is not picked: the top-down grasp would miss or topple it
IN_POSITION_RAD = 0.005  # a move is complete when every joint is this close to its set-point (~3 mm at the tool)
IN_POSITION_TIMEOUT_S = 1.0  # an arm still short of its set-point after this is blocked: stop the skill, say so

Pose = tuple[tuple[float, float, float], float]  # grasp point position, gripper yaw


class SkillFailed(RuntimeError):
    pass


class Cell(Protocol):
    """What the skills use of the cell that runs them (edge.cell.sim.SimCell), named here so that the skills need
    not import the cell that imports them."""

    cfg: SimCellConfig
    arm: Arm
    scene: Scene
    held: int | None  # the tool fixed to the hand

    def held_offset(self) -> np.ndarray: ...

    def report(self, kind: ReportKind, reason: str | None = None) -> None: ...


class Primitive(Protocol):
    def begin(self, cell: Cell) -> None: ...

    def tick(self, cell: Cell, dt: float) -> bool:
        """Advance by dt; True when finished. Raises SkillFailed with a one-line reason."""
        ...


@dataclass
class _Move:
    """Follow a planned path, then wait until the arm is in position: the next step (closing the fingers, letting
    go) must happen where the arm is, not where its set-point got to first."""

    what: str
    _seg: Segment | None = field(default=None, repr=False, kw_only=True)
    _waited: float = field(default=0.0, kw_only=True)

    def plan(self, cell: Cell) -> Segment:
        raise NotImplementedError

    def begin(self, cell: Cell) -> None:
        self._waited = 0.0
        try:
            self._seg = self.plan(cell)
        except RuntimeError as e:
            raise SkillFailed(f"{self.what}: {e}") from None

    def tick(self, cell: Cell, dt: float) -> bool:
        if not cell.arm.track(self._seg, dt):
            return False
        error = float(np.max(np.abs(cell.arm.joints() - cell.arm.q_cmd)))
        if error < IN_POSITION_RAD:
            return True
        self._waited += dt
        if self._waited > IN_POSITION_TIMEOUT_S:
            raise SkillFailed(f"{self.what}: arm stopped {error:.3f} rad short of its set-point (blocked?)")
        return False


@dataclass
class MoveTo(_Move):
    """A straight Cartesian line of the grasp point to a target computed when the move begins."""

    target: Callable[[Cell], Pose] | None = None

    def plan(self, cell: Cell) -> Segment:
        pos, yaw = self.target(cell)
        return cell.arm.plan_line(pos, yaw)


@dataclass
class MoveHome(_Move):
    what: str = "home"

    def plan(self, cell: Cell) -> Segment:
        return cell.arm.plan(np.array(cell.cfg.home_joints_rad))


@dataclass
class Grip:
    """Close until both fingers touch the tool, then fix it to the hand; closing fully without both contacts (or
    for longer than the timeout) is a missed grasp."""

    tool: int
    _t: float = 0.0

    def begin(self, cell: Cell) -> None:
        pass  # resumes closing from the finger set-point where the hold froze it

    def tick(self, cell: Cell, dt: float) -> bool:
        self._t += dt
        if cell.arm.touching(self.tool):
            cell.arm.attach(self.tool)
            cell.held = self.tool
            # keep the set-point just inside the contact so the pads press rather than chatter
            cell.arm.finger_cmd = max(0.0, cell.arm.fingers() - 0.002)
            cell.arm.command()
            return True
        closed = cell.arm.move_fingers(0.0, dt)
        if closed or self._t > cell.cfg.grasp_timeout_s:
            raise SkillFailed(f"grasp of tool {self.tool} missed: fingers closed without touching it")
        return False


@dataclass
class Release:
    """Open the fingers, then remove the constraint, then let the tool settle."""

    _settled: float = 0.0

    def begin(self, cell: Cell) -> None:
        pass

    def tick(self, cell: Cell, dt: float) -> bool:
        if not cell.arm.move_fingers(FINGER_OPEN_M, dt):
            return False
        if cell.held is not None:
            cell.arm.detach()
            cell.held = None
        self._settled += dt
        return self._settled >= cell.cfg.settle_s


@dataclass
class Emit:
    kind: ReportKind

    def begin(self, cell: Cell) -> None:
        cell.report(self.kind)

    def tick(self, cell: Cell, dt: float) -> bool:
        return True


# ---- targets -----------------------------------------------------------------------------------------------------


def _travel(cell: Cell, xy) -> Pose:
    return (xy[0], xy[1], BENCH_TOP_Z + cell.cfg.travel_height_m), 0.0


def _above_tool(tool: int) -> Callable[[Cell], Pose]:
    def target(cell: Cell) -> Pose:
        pos, yaw = _tool_grasp(cell, tool)
        return (pos[0], pos[1], BENCH_TOP_Z + cell.cfg.travel_height_m), yaw
    return target


def _grasp(tool: int) -> Callable[[Cell], Pose]:
    return lambda cell: _tool_grasp(cell, tool)


def _tool_grasp(cell: Cell, tool: int) -> Pose:
    (x, y, z), orn = cell.scene.tool_pose(tool)
    roll, pitch, yaw = p.getEulerFromQuaternion(orn)
    if abs(roll) > MAX_TILT_RAD or abs(pitch) > MAX_TILT_RAD:
        raise SkillFailed(f"tool {tool} is not upright (tilted {math.degrees(max(abs(roll), abs(pitch))):.0f} deg)")
    spec = cell.scene.spec(tool)
    # a box is symmetric under half a turn: grip it across its narrow side with the smallest wrist rotation
    yaw = (yaw + math.pi / 2) % math.pi - math.pi / 2 if spec.shape == p.GEOM_BOX else 0.0
    return (x, y, z + spec.height / 2 - GRASP_DEPTH_M), yaw


def _lift(cell: Cell) -> Pose:
    x, y, _ = cell.arm.ik_position(cell.arm.q_cmd)
    return (x, y, BENCH_TOP_Z + cell.cfg.travel_height_m), 0.0


def _place(xy, surface_z: float) -> Callable[[Cell], Pose]:
    """Grasp-point pose that puts the held tool's base `PLACE_CLEARANCE_M` over (xy, surface_z), using the tool's
    offset from the grasp point as the move begins (so a tool gripped a little high or off-centre still lands where
    it should)."""

    def target(cell: Cell) -> Pose:
        off = cell.held_offset()
        spec = cell.scene.spec(cell.held)
        return (xy[0] - off[0], xy[1] - off[1], surface_z + spec.height / 2 + PLACE_CLEARANCE_M - off[2]), 0.0
    return target


# ---- skills ------------------------------------------------------------------------------------------------------


def plan(cell: Cell, skill: Skill) -> list[Primitive]:
    if skill.name == "home":
        return [MoveHome()]
    if skill.name == "fetch":
        zone = cell.scene.stations[skill.station]
        return _pick(skill.tool) + _deliver(zone, BENCH_TOP_Z, "delivered", f"station {skill.station}")
    tool = skill.tool if skill.tool is not None else cell.held
    slot = cell.scene.slots[tool]
    pick = [] if cell.held == tool else _pick(tool)
    return pick + _deliver(slot[:2], RACK_TOP_Z, "returned", f"slot {tool}")


def _pick(tool: int) -> list[Primitive]:
    return [MoveTo(f"above tool {tool}", _above_tool(tool)), MoveTo(f"grasp tool {tool}", _grasp(tool)), Grip(tool),
            MoveTo(f"lift tool {tool}", _lift)]


def _deliver(xy, surface_z: float, kind: ReportKind, where: str) -> list[Primitive]:
    return [MoveTo(f"above {where}", lambda c: _travel(c, xy)), MoveTo(f"place at {where}", _place(xy, surface_z)),
            Release(), Emit(kind), MoveTo(f"clear of {where}", _lift), MoveHome()]
