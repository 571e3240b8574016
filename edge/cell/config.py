"""The robot's configuration, loaded from TOML (`[robot]`) and CLI flags: a discriminated union on `type`.

`sim` is the pybullet cell (edge.cell.sim), `mock` a robot without physics (edge.cell.mock) for running the real
controller, CLI and config machinery where no physics engine is installed. Both share the cell's layout (the
stations' hand-over zones) and the control step. A driver for a real arm adds its own model with another `type`
literal to `RobotConfig`, and a case to edge.cell.factory.open_robot.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal, get_args

from pydantic import Field, field_validator

from edge import wire
from edge.config import Config
from edge.errors import GesturelinkError

# Franka Panda's documented joint speed limit for joints 1-4 (the slowest); the URDF carries the same number.
PANDA_MAX_JOINT_SPEED_RAD_S = 2.175
# The cell's fixed geometry (world frame, metres, z up; edge.cell.scene builds it), here so that validating a config
# needs no physics engine.
BENCH_TOP_Z = 0.625  # table.urdf: a 0.05 m slab centred at z = 0.6
ARM_BASE = (-0.55, 0.0, BENCH_TOP_Z)
RACK_Y = 0.32
RACK_TOP_Z = BENCH_TOP_Z + 0.02  # the rack is a 2 cm plate on the bench
ZONE_HALF_M = 0.06  # hand-over zones are 12 cm squares
# Where a hand-over zone may lie, as horizontal distance from the arm's base: the Panda reaches 0.855 m from its
# shoulder, less the descent to a tool standing on the bench; nearer than 0.30 m the hand would meet its own base.
STATION_REACH_M = (0.30, 0.75)
# The Panda's home posture, rad (joints 1-7): gripper up and back, clear of the hand-over zones.
HOME_JOINTS_RAD = (0.0, -0.6, 0.0, -2.4, 0.0, 1.8, 0.785)


class RecordConfig(Config):
    width: int = Field(320, ge=64, le=1280, description="GIF frame width, pixels")
    height: int = Field(240, ge=48, le=960, description="GIF frame height, pixels")
    every_n_steps: int = Field(24, ge=1, le=10_000, description="capture one frame every N physics steps (24 at 240 Hz: 10 fps)")
    path: Path | None = Field(None, description="write the animated GIF here when the cell closes (None: record "
                                                "nothing; the --record flag)")


class CellLayout(Config):
    """What every robot type shares: the control step and the operators' hand-over zones on the bench."""

    time_step_s: float = Field(1 / 240, gt=0, le=0.01,
                               description="fixed control (and physics) step, s; 240 Hz is pybullet's tuned default "
                                           "for contacts")
    stations: dict[str, tuple[float, float]] = Field(
        default_factory=lambda: {"s1": (0.05, -0.28), "s2": (0.05, 0.04)},
        description="operator station id -> hand-over zone centre on the bench (world x, y), m. A zone is 0.12 m "
                    "square; tools are delivered to its centre and only there")

    @field_validator("stations")
    @classmethod
    def _station_ids(cls, v: dict[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
        if not v:
            raise ValueError("at least one station")
        lo, hi = STATION_REACH_M
        for sid, (x, y) in v.items():
            try:
                wire.check_station(sid)
            except GesturelinkError as e:
                raise ValueError(str(e)) from None
            reach = math.hypot(x - ARM_BASE[0], y - ARM_BASE[1])
            if not lo <= reach <= hi:
                raise ValueError(f"station {sid} at ({x:g}, {y:g}) m is {reach:.2f} m from the arm's base at "
                                 f"({ARM_BASE[0]:g}, {ARM_BASE[1]:g}); the arm reaches zones {lo:g}-{hi:g} m away")
        ids = sorted(v)
        for i, a in enumerate(ids):
            for b in ids[i + 1:]:
                if max(abs(v[a][0] - v[b][0]), abs(v[a][1] - v[b][1])) < 2 * ZONE_HALF_M:
                    raise ValueError(f"stations {a} and {b}: hand-over zones overlap (centres closer than "
                                     f"{2 * ZONE_HALF_M:g} m)")
        return v


class SimCellConfig(CellLayout):
    """The pybullet cell: a Franka Panda on a bench, a four-tool rack and the operators' hand-over zones."""

    type: Literal["sim"] = "sim"
    gui: bool = Field(False, description="open pybullet's GUI when a display exists; DIRECT (headless) otherwise")
    joint_speed_limit_rad_s: float = Field(
        1.0, gt=0, le=PANDA_MAX_JOINT_SPEED_RAD_S,
        description="fastest any arm joint may turn, rad/s; the interpolator never exceeds it. Capped at the "
                    "Panda's 2.175 rad/s; lower keeps the arm slower than an operator can step back")
    tool_speed_limit_m_s: float = Field(
        0.25, gt=0, le=1.0,
        description="fastest the grasp point (and the tool in it) may move, m/s. 0.25 m/s is ISO 10218-1's reduced "
                    "speed for a robot working within reach of people; raise it only where nobody can be")
    finger_speed_m_s: float = Field(0.05, gt=0, le=0.2, description="finger closing/opening speed, m/s (URDF max 0.2)")
    grip_force_n: float = Field(20.0, gt=0, le=20.0, description="finger motor force, N (URDF effort limit 20 N)")
    travel_height_m: float = Field(
        0.30, ge=0.27, le=0.5,
        description="height of the grasp point above the bench when travelling between rack and stations, m: a "
                    "carried tool hangs up to 0.105 m below it and must pass over the tools standing in the rack "
                    "(tops 0.16 m above the bench)")
    slot_tolerance_m: float = Field(
        0.015, gt=0, le=0.05, description="a tool within this distance (x-y) of its slot counts as in its slot, m")
    settle_s: float = Field(0.25, ge=0, le=2.0,
                            description="wait after the gripper opens so the released tool settles before the arm "
                                        "moves away, s")
    grasp_timeout_s: float = Field(2.0, gt=0, le=30, description="closing longer than this without contact fails the grasp, s")
    home_joints_rad: tuple[float, float, float, float, float, float, float] = Field(
        HOME_JOINTS_RAD, description="the arm's home posture, rad (joints 1-7): gripper up and back, clear of the "
                                     "hand-over zones")
    record: RecordConfig = RecordConfig()


class MockRobotConfig(CellLayout):
    """A robot without physics (edge.cell.mock): each skill takes `task_s` of its own clock, tools go where the
    skill says, holds freeze the skill's progress. For running the controller where pybullet is not installed (an
    edge-only install, the controller's own tests); it moves nothing real and proves nothing about the arm."""

    type: Literal["mock"] = "mock"
    task_s: float = Field(1.0, ge=0, le=600,
                          description="s a skill takes from start to done on the robot's clock (0: started, "
                                      "delivered or returned, and done on the next step); held time does not count")
    deliver_at: float = Field(0.5, ge=0, le=1,
                              description="fraction of task_s at which a fetch reports delivered (a return returned): "
                                          "the sim delivers, then lifts clear and goes home")


RobotConfig = Annotated[SimCellConfig | MockRobotConfig, Field(discriminator="type")]
ROBOT_TYPES = tuple(m.model_fields["type"].default for m in get_args(get_args(RobotConfig)[0]))  # ("sim", "mock")
