"""The one place a Robot is constructed: `open_robot(cfg)` opens the robot a config's `type` names.

Apart from edge.cell.robot (the contract) so that the contract imports no implementation: the sim and the mock
import the contract, this module imports them. pybullet is imported only when a `sim` is opened, so a controller
with `robot.type = "mock"` runs on an install without the cell extra.
"""

from __future__ import annotations

from edge.cell.config import MockRobotConfig, RobotConfig, SimCellConfig
from edge.cell.robot import Robot


def open_robot(cfg: RobotConfig) -> Robot:
    """The robot `cfg` describes, ready: the sim settled and its clock at 0, the mock at once."""
    if isinstance(cfg, SimCellConfig):
        from edge.cell.sim import SimCell

        return SimCell(cfg)
    if isinstance(cfg, MockRobotConfig):
        from edge.cell.mock import MockRobot

        return MockRobot(cfg)
    raise TypeError(f"open_robot: {type(cfg).__name__} is not a robot config (RobotConfig: sim | mock)")
