"""The controller's configuration: the command grammar and the service around it, one pydantic model each.

    # controller.toml
    cell = "cell1"
    cobot = "arm1"
    [grammar]
    selection_timeout_s = 6.0
    [grammar.tools]
    ONE = 1
    TWO = 2
    [robot]
    type = "sim"
    joint_speed_limit_rad_s = 0.8
    [zenoh]
    connect = ["tcp/10.0.0.2:7447"]
"""

from __future__ import annotations

from pydantic import Field, ValidationInfo, field_validator, model_validator

from edge import vocabulary, wire
from edge.bus import ZenohConfig
from edge.cell.config import SimCellConfig
from edge.config import Config
from edge.errors import GesturelinkError



class GrammarConfig(Config):
    """Which gesture means what, and the safety limits on when an event may still be executed."""

    tools: dict[str, int] = Field(
        default_factory=lambda: {"ONE": 1, "TWO": 2, "THREE": 3, "FOUR": 4},
        description="gesture -> tool number (1-4) it selects; a selection alone never moves the arm")
    fetch: str = Field("GRAB", description="gesture that fetches the selected tool to the station that asked")
    give_back: str = Field("EXPAND", description="gesture that returns the tool at the asking station to its slot")
    cancel: str = Field("DENY", description="gesture that cancels the station's pending selection (or, with none, "
                                            "its newest task that has not started)")
    hold: str = Field("CROSS", description="gesture that holds the cobot (software protective stop); never refused")
    resume: str = Field("OK", description="gesture that resumes after a hold the same station made")
    selection_timeout_s: float = Field(
        6.0, gt=0, le=60,
        description="a selection not followed by the fetch gesture within this time expires, s: an old selection "
                    "must not turn a later, unrelated GRAB into a fetch")
    max_age_ms: float = Field(
        500.0, gt=0, le=10_000,
        description="an event older than this on arrival (publication time vs the controller's clock) is never "
                    "executed, ms: the operator may have moved on. Needs the edge box and controller clocks in sync "
                    "(NTP) to well within this")
    max_queue: int = Field(4, ge=1, le=32, description="tasks waiting behind the running one; more are rejected")
    dedup_window: int = Field(1024, ge=16, le=1_000_000, description="sequence numbers remembered per station and origin to refuse "
                                                       "a duplicate")
    deadman_ms: float = Field(
        250.0, ge=50, le=10_000,
        description="a station whose heartbeat has been silent (or has reported no sensor) for longer than this has "
                    "its running task held, ms. Safety: this bounds how long the arm keeps moving for a station "
                    "whose edge box froze; keep it several heartbeat periods (50 ms) long so one lost heartbeat never "
                    "holds the arm")

    @field_validator("tools")
    @classmethod
    def _tools(cls, v: dict[str, int]) -> dict[str, int]:
        for name, tool in v.items():
            vocabulary.check_gesture(name)
            if tool not in wire.TOOLS:
                raise ValueError(f"{name} -> tool {tool}: tools are {wire.TOOLS[0]}-{wire.TOOLS[-1]}")
        return v

    @field_validator("fetch", "give_back", "cancel", "hold", "resume")
    @classmethod
    def _known(cls, v: str) -> str:
        return vocabulary.check_gesture(v)

    @model_validator(mode="after")
    def _distinct(self) -> GrammarConfig:
        used = list(self.tools) + [self.fetch, self.give_back, self.cancel, self.hold, self.resume]
        dupes = sorted({g for g in used if used.count(g) > 1})
        if dupes:
            raise ValueError(f"gesture(s) {', '.join(dupes)} mean two things")
        return self

    def meaning(self, label: str) -> str | None:
        """'select' | 'fetch' | 'return' | 'cancel' | 'hold' | 'resume' for a gesture in the grammar, else None."""
        if label in self.tools:
            return "select"
        actions = {self.fetch: "fetch", self.give_back: "return", self.cancel: "cancel", self.hold: "hold",
                   self.resume: "resume"}
        return actions.get(label)


class ControllerConfig(Config):
    """The controller service: which cell and cobot it drives, the grammar, the robot and the transport."""

    cell: str = Field("cell1", description="cell id: the second chunk of every key")
    cobot: str = Field("arm1", description="cobot id under gesturelink/<cell>/cobot/<id>/...")
    grammar: GrammarConfig = GrammarConfig()
    robot: SimCellConfig = SimCellConfig()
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

    @field_validator("cell", "cobot")
    @classmethod
    def _ids(cls, v: str, info: ValidationInfo) -> str:
        try:
            return wire.check_id(v, info.field_name)
        except GesturelinkError as e:
            raise ValueError(str(e)) from None

