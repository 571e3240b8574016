"""The controller's configuration: the command grammar and the service around it, one pydantic model each.

    # controller.toml (or cell_spec = "cell.toml": the cell, grammar and zones from the cell spec)
    cell = "cell1"
    cobot = "arm1"
    [grammar]
    selection_timeout_s = 6.0
    [grammar.tools]
    ONE = 1
    TWO = 2
    [robot]
    type = "sim"                # sim (pybullet) | mock (no physics: edge.cell.mock)
    joint_speed_limit_rad_s = 0.8
    [zenoh]
    connect = ["tcp/10.0.0.2:7447"]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import Field, ValidationError, ValidationInfo, field_validator

from edge import wire
from edge.bus import ZenohConfig
from edge.cell.config import CellLayout, RobotConfig, SimCellConfig
from edge.cellspec import CellSpec, FromCellSpec, GrammarConfig, one_of
from edge.config import anchor_paths, config_error, env_overrides, merge, read_toml
from edge.errors import GesturelinkError

__all__ = ["ControllerConfig", "GrammarConfig", "load_controller_config"]  # GrammarConfig: the cell spec's
SECTION = "controller"


class ControllerConfig(FromCellSpec):
    """The controller service: which cell and cobot it drives, the grammar, the robot and the transport. With a
    cell spec, the cell, the grammar and the stations' zones are the spec's."""

    cell: str = Field("cell1", description="cell id: the second chunk of every key")
    cobot: str = Field("arm1", description="cobot id under gesturelink/<cell>/cobot/<id>/...")
    grammar: GrammarConfig = GrammarConfig()
    robot: RobotConfig = Field(SimCellConfig(), description="the cobot: type sim (the pybullet cell, the default "
                                                            "when no type is given) or mock (no physics)")
    zenoh: ZenohConfig = ZenohConfig()
    state_period_s: float = Field(0.1, gt=0, le=10, description="CobotState publication period, s")
    input_poll_s: float = Field(0.001, gt=0, le=0.1,
                                description="s the loop sleeps at most between looks at its inbox: a gesture is acted "
                                            "on within this of its arrival, not at the next physics step (1/240 s "
                                            "later at worst); each look at an empty inbox costs microseconds")
    inbox_size: int = Field(256, ge=8, le=65_536,
                            description="samples queued per station and lane (hold, gesture, keys); when full, the "
                                        "oldest goes: a flood on one station's lane fills only that queue, never "
                                        "another station's, never a hold lane")
    lane_budget: int = Field(8, ge=1, le=4096,
                             description="gestures and keys taken from each station's lane per loop iteration (holds "
                                         "are looked at between each): one busy station cannot starve the others or "
                                         "the physics step; 8 x 240 iterations/s is far more than any operator sends")
    hold_budget: int = Field(2, ge=1, le=64,
                             description="holds taken from each station's hold lane per look, the stations in turn: "
                                         "a station flooding its own hold lane delays another station's hold by at "
                                         "most this many of its holds")
    max_payload_bytes: int = Field(8192, ge=1024, le=1_048_576,
                                   description="a station input larger than this is refused unread, bytes (a "
                                               "gesture event is under 1 KiB); the controller's Zenoh session also "
                                               "drops any message over 64 KiB before it is reassembled")

    @field_validator("robot", mode="before")
    @classmethod
    def _sim_by_default(cls, v: Any) -> Any:
        # configs written before the robot had a type (and the cell spec's zones alone) mean the pybullet cell
        return {**v, "type": "sim"} if isinstance(v, dict) and "type" not in v else v

    @field_validator("cell", "cobot")
    @classmethod
    def _ids(cls, v: str, info: ValidationInfo) -> str:
        try:
            return wire.check_id(v, info.field_name)
        except GesturelinkError as e:
            raise ValueError(str(e)) from None

    @classmethod
    def spec_facts(cls, spec: CellSpec, data: dict[str, Any]) -> dict[str, Any]:
        cobot = one_of(spec, Path(data["cell_spec"]), "cobot", data.get("cobot"), spec.cobots)
        return {"cell": spec.cell, "cobot": cobot, "robot.stations": spec.zones(),
                **{f"grammar.{k}": v for k, v in spec.grammar.model_dump().items()}}


def load_controller_config(path: str | Path | None, overrides: dict[str, Any]) -> ControllerConfig:
    """The [controller] table of `path`, then the environment, then the flags (`edge.config.load`'s order). A
    `robot.type` from the environment or a flag naming another backend than the file's keeps of the file's robot
    table only what every robot shares (the stations, the step): the rest belongs to the other backend and would
    be refused as unknown keys (`--robot mock` with the shipped controller.toml)."""
    data = anchor_paths(ControllerConfig, read_toml(path, SECTION), Path(path).parent) if path is not None else {}
    env = env_overrides(SECTION)
    chosen = {**env, **{k: v for k, v in overrides.items() if v is not None}}.get("robot.type")
    robot = data.get("robot") if isinstance(data.get("robot"), dict) else {}
    if chosen is not None and robot.get("type", "sim") != chosen:
        data = {**data, "robot": {k: v for k, v in robot.items() if k in CellLayout.model_fields}}
    try:
        return ControllerConfig.model_validate(merge(merge(data, env), overrides))
    except ValidationError as e:
        raise config_error(e, path, SECTION, ControllerConfig) from None
