"""The cobot boundary: what the controller needs from any robot, simulated or real.

The controller speaks only this Protocol, and opens a robot only through edge.cell.factory.open_robot(cfg).
`SimCell` (edge.cell.sim) implements it in pybullet, `MockRobot` (edge.cell.mock) without physics; a driver for a
real arm implements the same methods and nothing upstream changes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol

from edge import captions, wire

SkillName = Literal["home", "fetch", "return"]
ReportKind = Literal["started", "delivered", "returned", "done", "failed"]
Mode = Literal["idle", "moving", "holding", "fault"]

# Where a tool is, as CobotState.tool_at reports it: its rack slot, the gripper, a station id, or "bench" when it
# lies anywhere else (dropped, or moved by hand): a tool on the bench is never fetched blindly.
SLOT, GRIPPER, BENCH = "slot", "gripper", "bench"


@dataclass(frozen=True)
class Skill:
    """One task for the arm. fetch: `tool` from its slot to `station`. return: `tool` (the one in hand when None)
    back to its slot, picking it up at wherever it lies. home: the home posture."""

    name: SkillName
    tool: int | None = None
    station: str | None = None

    def describe(self) -> str:
        return captions.task_words(self.name, self.tool, self.station)


@dataclass(frozen=True)
class Report:
    """Progress of the running skill: started (first motion), delivered / returned (tool released at its goal),
    done (skill finished, arm free for the next), failed (skill aborted, `reason` says why)."""

    kind: ReportKind
    skill: Skill
    time_s: float = field(compare=True)
    reason: str | None = None


@dataclass(frozen=True)
class RobotState:
    """The CobotState fields a robot knows; the controller adds cell, cobot and the time."""

    mode: Mode
    task: str | None
    tool_in_hand: int | None
    tool_at: dict[str, str]
    joints_rad: tuple[float, ...]
    tcp_m: tuple[float, float, float] | None = None  # the grasp point, world frame, m (how far a hold let it move)

    def to_wire(self, cell: str, cobot: str, time_us: int) -> wire.CobotState:
        return wire.CobotState(cell=cell, cobot=cobot, mode=self.mode, task=self.task, tool_in_hand=self.tool_in_hand,
                               tool_at=dict(self.tool_at), joints_rad=list(self.joints_rad),
                               tcp_m=list(self.tcp_m) if self.tcp_m is not None else None, time_us=time_us)


class Robot(Protocol):
    """The contract. All calls come from one thread (the controller's loop); only `step` lets time pass. A robot
    acts on nothing but these calls: it never starts a skill, leaves a hold or moves while idle by itself."""

    time_s: float  # the robot's own clock, s from when it stood ready: simulated for the sim, monotonic for hardware

    def step(self, dt_s: float) -> list[Report]:
        """Let dt_s of the robot's time pass (the sim steps its physics in whole time steps, carrying the rest) and
        return what the running skill reported meanwhile, in order: `started` on its first motion, `delivered` or
        `returned` when the tool is released at its goal, then `done` when the arm is free; or `failed` (with the
        reason), after which `state().mode` is "fault" until the next `start`. Holding, nothing advances."""
        ...

    def start(self, skill: Skill) -> None:
        """Begin `skill`; its reports come from later `step`s. Raises RobotBusy while a skill runs or the robot
        holds (the controller sequences tasks, so that is a controller bug). A skill whose preconditions do not
        hold as the robot measures them now (the tool not in its slot, an unknown station) is not refused here: it
        fails, and the next `step` reports `failed` with the reason."""
        ...

    def hold(self) -> None:
        """Software protective stop: motion freezes now, within this call, and the running skill pauses; no skill
        may start until `resume`. Idempotent: a hold while holding changes nothing."""
        ...

    def resume(self) -> None:
        """Leave the hold; a paused skill continues from where it froze (re-planned from there, never from where
        it was when the hold came). Idempotent: a resume while not holding changes nothing."""
        ...

    def state(self) -> RobotState:
        """What the robot measures now: mode, task, the tool in hand, where every tool is (`tool_at`: its slot,
        the gripper, a station or the bench, measured, not inferred from the skills that ran), joints and TCP."""
        ...

    def close(self) -> None:
        """Release the robot (and write what it recorded); no call may follow."""
        ...


class RobotBusy(RuntimeError):
    """start() while a skill runs or while holding: a controller bug, never an operator error."""
