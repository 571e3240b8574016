"""The wire schema: versioned pydantic messages, serialised as JSON so any Zenoh client in any language reads them,
and the one key-expression scheme. The one place both live.

Keys:
    gesturelink/<cell>/<station>/gesture          GestureEvent, one per recognised gesture
    gesturelink/<cell>/<station>/scores           WindowScores, optional, one per window
    gesturelink/<cell>/<station>/hand             HandFrame, optional, the sensor's hand downsampled (the display)
    gesturelink/<cell>/<station>/alive            liveliness token of the station's edge runtime
    gesturelink/<cell>/<station>/heartbeat        Heartbeat, at a fixed rate: the controller's deadman watches it
    gesturelink/<cell>/<station>/keyboard_heartbeat   Heartbeat of the station's keyboard (source "keyboard"): a
                                                  keyboard can hold the arm, so the deadman watches it too
    gesturelink/<cell>/<station>/hold             the hold lane: a hold GestureEvent (CROSS) from the runtime or a
                                                  hold CobotCommand from the keyboard, and nothing else
    gesturelink/<cell>/<station>/status           queryable, answers StatusReply
    gesturelink/<cell>/<station>/keys             CobotCommand with origin "keyboard" (the baseline input)
    gesturelink/<cell>/cobot/<id>/command         CobotCommand
    gesturelink/<cell>/cobot/<id>/state          CobotState
    gesturelink/<cell>/cobot/<id>/event           CobotEvent
    gesturelink/<cell>/cobot/<id>/status          queryable, answers StatusReply
    gesturelink/<cell>/cobot/<id>/ready           liveliness token of the controller, declared once its loop runs:
                                                  an input sent before it would wait in a queue and arrive stale
"""

from __future__ import annotations

import re
from typing import Annotated, Literal, TypeVar

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, field_validator, model_validator

from edge import vocabulary
from edge.errors import GesturelinkError

SCHEMA_VERSION = 1
ROOT = "gesturelink"
# One key chunk: no '/', no wildcards or Zenoh's reserved characters, so an id can never widen a subscription.
_ID = re.compile(r"^[A-Za-z0-9_\-.]{1,64}$")

Id = Annotated[str, Field(pattern=_ID.pattern, description="cell, station or cobot id: one key chunk")]
Probability = Annotated[float, Field(ge=0.0, le=1.0)]
Frame = Annotated[int, Field(ge=0, description="frame index at the model's frame rate")]
Micros = Annotated[int, Field(ge=0, description="microseconds")]


class WireError(GesturelinkError):
    """A message that does not parse or validate: one line naming the key and the field."""


class Message(BaseModel):
    # strict: a number written as a string is refused; no NaN or infinity (pydantic's JSON reader takes both)
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)

    schema_version: Literal[1] = Field(SCHEMA_VERSION, description="bumped on any incompatible change")

    def to_bytes(self) -> bytes:
        return self.model_dump_json().encode()


class GestureEvent(Message):
    """A recognised gesture, published once when the decoder reports it."""

    kind: Literal["gesture"] = "gesture"
    seq: int = Field(ge=0, description="per-station sequence number; a controller executes each at most once")
    cell: Id
    station: Id
    label: str = Field(description="one of the 17 gesture classes")
    category: str = Field(description="static | coarse | fine")
    score: Probability = Field(description="the model's probability for the label when it was reported")
    threshold: Probability = Field(description="the per-class threshold that score had to reach")
    onset_frame: Frame
    onset_time_us: Micros = Field(description="sensor timestamp of the onset frame")
    detection_frame: Frame = Field(description="last frame the recognizer had seen when it reported")
    detection_time_us: Micros = Field(description="sensor timestamp of the detection frame")
    published_time_us: Micros = Field(description="wall clock (Unix epoch) at publication, for staleness checks")
    model_id: str = Field(max_length=128)
    model_sha256: str = Field(pattern=r"^[0-9a-f]{64}$")

    @field_validator("label")
    @classmethod
    def _known_label(cls, v: str) -> str:
        if not vocabulary.is_gesture(v):
            raise ValueError(f"unknown gesture {v!r}")
        return v

    @field_validator("category")
    @classmethod
    def _known_category(cls, v: str) -> str:
        if v not in {c.value for c in vocabulary.Category} - {"none"}:
            raise ValueError(f"unknown category {v!r}")
        return v

    @model_validator(mode="after")
    def _category_of_label(self) -> GestureEvent:
        # the vocabulary fixes each label's category: a message that disagrees was not made by our runtime
        if self.category != vocabulary.category(self.label).value:
            raise ValueError(f"category {self.category!r} is not {self.label}'s ({vocabulary.category(self.label)})")
        return self


class Heartbeat(Message):
    """The station's edge runtime (or keyboard) is alive and its loop is making progress, sent at a fixed rate from
    its own thread. A frozen box (SIGSTOP, a hang, a pulled cable) stops them: the controller holds the station's
    task when they fall silent for longer than its deadman limit. A loop that stops making progress stops them too."""

    kind: Literal["heartbeat"] = "heartbeat"
    source: Literal["runtime", "keyboard"] = Field(
        "runtime", description="what beats: the edge runtime (on .../heartbeat) or the keyboard (on "
                               ".../keyboard_heartbeat); each is watched on its own")
    seq: int = Field(ge=0, description="per-runtime counter from 0; a gap is a lost heartbeat")
    cell: Id
    station: Id
    period_ms: float = Field(gt=0, le=10_000, description="the rate it promises: one every period_ms")
    sensor: Literal["ok", "no_hand", "no_sensor", "starting"] = Field(
        description="ok: frames with a hand; no_hand: frames, but no hand; no_sensor: no frames for a while")
    frame_rate_hz: float = Field(ge=0, le=1000, description="sensor frames per second over the last second")
    subscribers: bool = Field(description="whether anyone (the controller) subscribes to this station's gestures")
    model_check: str | None = Field(None, max_length=80, description="the model's load-time check on this CPU "
                                    "(edge.model.ModelCheck.short): 'pass 0.004', or the fp32 fallback it took")
    time_us: Micros = Field(description="wall clock (Unix epoch) when sent")


class WindowScores(Message):
    kind: Literal["scores"] = "scores"
    cell: Id
    station: Id
    window: int = Field(ge=0, description="window counter since start")
    end_frame: Frame
    end_time_us: Micros
    probabilities: list[Probability] = Field(min_length=18, max_length=18, description="in vocabulary.CLASSES order")


class HandFrame(Message):
    """What the sensor sees, downsampled for the operator display: joint positions only, in the SHREC'21 layout."""

    kind: Literal["hand"] = "hand"
    cell: Id
    station: Id
    seq: int = Field(ge=0, description="per-station counter of hand frames since start")
    time_us: Micros = Field(description="sensor timestamp of the frame")
    positions_mm: list[float] | None = Field(
        None, min_length=60, max_length=60,
        description="20 joints x (x, y, z) in the sensor's frame, mm, rounded to 0.1 mm; None: the sensor sees no hand")


# The rack's tool slots: the one place the system says there are four tools (the wire, the grammar, the cell, the
# keyboard and the CLI all take it from here).
TOOLS = (1, 2, 3, 4)
Tool = Annotated[int, Field(ge=TOOLS[0], le=TOOLS[-1])]


class CobotCommand(Message):
    kind: Literal["command"] = "command"
    seq: int = Field(ge=0, description="per-source sequence number")
    cell: Id
    cobot: Id
    action: Literal["fetch", "return", "hold", "resume", "home", "cancel"]
    tool: Tool | None = Field(None, description="tool slot (wire.TOOLS), for fetch")
    station: Id | None = Field(None, description="station the tool goes to (fetch) or that asked")
    origin: Literal["gesture", "keyboard"]
    cause_seq: int | None = Field(None, ge=0, description="sequence number of the event that caused it")
    issued_time_us: Micros


class PendingSelection(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)

    tool: Tool
    cause_seq: int | None = Field(None, ge=0, description="sequence number of the input that selected it")
    expires_time_us: Micros = Field(description="controller clock (Unix us) when it expires unless fetched")


class CobotState(Message):
    kind: Literal["state"] = "state"
    cell: Id
    cobot: Id
    mode: Literal["idle", "moving", "holding", "fault"]
    task: str | None = Field(None, max_length=128,
                             description="the running task, worded by edge.captions: e.g. 'fetch tool 2 -> s1'")
    tool_in_hand: Tool | None = None
    tool_at: dict[str, str] = Field(default_factory=dict, description="tool number -> 'slot' | station id | 'gripper'")
    joints_rad: list[float] = Field(default_factory=list, max_length=16)
    tcp_m: list[float] | None = Field(None, min_length=3, max_length=3,
                                      description="the grasp point in the cell's world frame (x, y, z), m")
    time_us: Micros
    selections: dict[str, PendingSelection] = Field(
        default_factory=dict, description="station -> its pending tool selection (the grammar state)")
    holds: dict[str, str] = Field(default_factory=dict, description="station -> what holds the cobot for it: the "
                                                                    "hold input (CROSS, hold), 'lost', 'deadman', "
                                                                    "joined by '+', first cause first; empty: not "
                                                                    "held")
    queued: int = Field(0, ge=0, description="tasks waiting behind the running one")


class CobotEvent(Message):
    kind: Literal["event"] = "event"
    cell: Id
    cobot: Id
    event: Literal["accepted", "rejected", "started", "delivered", "returned", "held", "resumed", "done", "failed"]
    reason: str | None = Field(None, max_length=256, description="why, for rejected / held / failed")
    command_seq: int | None = Field(None, ge=0)
    cause_seq: int | None = Field(None, ge=0)
    station: Id | None = None
    time_us: Micros


class StatusReply(Message):
    kind: Literal["status"] = "status"
    component: Literal["edge", "controller", "cell"]
    cell: Id
    id: Id = Field(description="station id (edge) or cobot id (controller, cell)")
    uptime_s: float = Field(ge=0)
    model_id: str | None = None
    model_sha256: str | None = None
    model_check: str | None = Field(None, max_length=80, description="edge: the model's load-time check on this "
                                    "CPU (edge.model.ModelCheck.short)")
    counters: dict[str, int] = Field(default_factory=dict, description="frames, windows, events, drops, ...")
    latency_ms: dict[str, dict[str, float]] = Field(default_factory=dict, description="stage -> p50/p95/p99")
    warnings: list[str] = Field(default_factory=list, max_length=16,
                                description="what needs a person now, e.g. nobody subscribes to the gestures")


M = TypeVar("M", bound=Message)


def decode(cls: type[M], payload: bytes | str, key: str = "?") -> M:
    """Parse and validate a message; a bad one raises WireError naming the key and the first bad field."""
    try:
        return cls.model_validate_json(payload)
    except ValidationError as e:
        raise _wire_error(e, cls.__name__, key) from None


# the hold lane carries either input's hold, told apart by `kind`
_HOLD = TypeAdapter(Annotated[GestureEvent | CobotCommand, Field(discriminator="kind")])


def decode_hold(payload: bytes | str, key: str = "?") -> GestureEvent | CobotCommand:
    """A message on the hold lane (.../hold): a GestureEvent or a CobotCommand, by its `kind`."""
    try:
        return _HOLD.validate_json(payload)
    except ValidationError as e:
        raise _wire_error(e, "hold", key) from None


def _wire_error(e: ValidationError, what: str, key: str) -> WireError:
    err = e.errors()[0]
    where = ".".join(str(p) for p in err["loc"]) or "message"
    return WireError(f"{key}: {what}: {where}: {err['msg']}")


# ---- key expressions -----------------------------------------------------------------------------------------------

StationTopic = Literal["gesture", "hold", "scores", "hand", "alive", "status", "keys", "heartbeat",
                       "keyboard_heartbeat"]
STATION_TOPICS: tuple[str, ...] = StationTopic.__args__
KEYBOARD_TOPICS: tuple[str, ...] = ("keys", "hold", "keyboard_heartbeat")  # what a keyboard puts (hold: its lane)
# what an edge runtime declares: every station topic but the keyboard's own
RUNTIME_TOPICS: tuple[str, ...] = tuple(t for t in STATION_TOPICS if t == "hold" or t not in KEYBOARD_TOPICS)
CobotTopic = Literal["command", "state", "event", "status"]
COBOT_TOPICS: tuple[str, ...] = CobotTopic.__args__
READY = "ready"  # the controller's liveliness token, beside its topics: it is declared, never put


def check_id(value: str, what: str = "id") -> str:
    if not _ID.match(value):
        raise GesturelinkError(f"{what} {value!r}: use 1-64 of A-Z a-z 0-9 _ - . (one Zenoh key chunk)")
    return value


def check_station(value: str) -> str:
    if value == "cobot":  # the cobot subtree shares the station level of the key space
        raise GesturelinkError("station 'cobot': reserved for gesturelink/<cell>/cobot/...")
    return check_id(value, "station")


def station_key(cell: str, station: str, topic: StationTopic) -> str:
    return f"{ROOT}/{check_id(cell, 'cell')}/{check_station(station)}/{topic}"


def stations_key(cell: str, topic: StationTopic, station: str = "*") -> str:
    """Subscription key over one or all (`*`) stations of a cell."""
    chunk = station if station == "*" else check_station(station)
    return f"{ROOT}/{check_id(cell, 'cell')}/{chunk}/{topic}"


def cobot_key(cell: str, cobot: str, topic: CobotTopic | Literal["ready"]) -> str:
    """One cobot's key; cobot "*": every cobot of the cell (a subscription or a liveliness query)."""
    chunk = cobot if cobot == "*" else check_id(cobot, "cobot")
    return f"{ROOT}/{check_id(cell, 'cell')}/cobot/{chunk}/{topic}"


def parse_station_key(key: str) -> tuple[str, str, str]:
    """(cell, station, topic) of a station key; WireError for anything else."""
    parts = key.split("/")
    if len(parts) != 4 or parts[0] != ROOT or parts[2] == "cobot" or not all(_ID.match(p) for p in parts[1:]):
        raise WireError(f"{key}: not a gesturelink station key")
    return parts[1], parts[2], parts[3]
