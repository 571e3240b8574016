"""The cell spec: one TOML that describes a cell once (its router, stations and their hand-over zones, cobots, the
command grammar with its hold gesture, the deadman and the heartbeat period, the display). `gesturelink deploy cell`
writes the certificates, the router's access control and every process's config from it, and each process reads
its own part of the same file through `cell_spec = "cell.toml"` in its config (`FromCellSpec`): no process restates
a fact the spec holds, and one that does, differently, is refused at load time.

    cell = "cell1"
    cobots = ["arm1"]
    heartbeat_period_ms = 50.0
    [router]
    name = "cell1-router.plant.example"
    [stations.s1]
    zone = [0.05, -0.28]
    [grammar]
    hold = "CROSS"
    deadman_ms = 250.0
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, Field, ValidationInfo, field_validator, model_validator

from edge import vocabulary, wire
from edge.config import Config, load
from edge.errors import GesturelinkError, InputError

# A deadman of fewer heartbeat periods than this holds the arm on one late heartbeat (a scheduling hiccup, one lost
# sample): refused in a spec, warned about by the controller when the heartbeats it receives say so.
MIN_DEADMAN_PERIODS = 3


def deadman_problem(deadman_ms: float, period_ms: float) -> str | None:
    """Why a deadman of `deadman_ms` is too short for heartbeats every `period_ms`, or None when it is not."""
    if deadman_ms >= MIN_DEADMAN_PERIODS * period_ms:
        return None
    return (f"deadman_ms {deadman_ms:g} is only {deadman_ms / period_ms:.1f} heartbeat periods of {period_ms:g} ms: "
            f"one late heartbeat would hold the arm (keep it at least {MIN_DEADMAN_PERIODS} periods)")


def _checked(check, *what: str):
    """A pydantic validator from a wire check (its GesturelinkError as the ValueError pydantic reports)."""
    def validate(value: str) -> str:
        try:
            return check(value, *what)
        except GesturelinkError as e:
            raise ValueError(str(e)) from None
    return AfterValidator(validate)


CellId = Annotated[str, _checked(wire.check_id, "cell")]
StationId = Annotated[str, _checked(wire.check_station)]
CobotId = Annotated[str, _checked(wire.check_id, "cobot")]


class GrammarConfig(Config):
    """Which gesture means what, and the safety limits on when an event may still be executed."""

    tools: dict[str, int] = Field(
        default_factory=lambda: {"ONE": 1, "TWO": 2, "THREE": 3, "FOUR": 4},
        description="gesture -> tool number (1-4) it selects; a selection alone never moves the arm")
    fetch: str = Field("GRAB", description="gesture that fetches the selected tool to the station that asked")
    give_back: str = Field("EXPAND", description="gesture that returns the tool at the asking station to its slot")
    cancel: str = Field("DENY", description="gesture that cancels the station's pending selection (or, with none, "
                                            "its newest task that has not started)")
    hold: str = Field("CROSS", description="gesture that holds the cobot (software protective stop); never refused. "
                                           "The edge runtime sends it on the hold lane")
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
    dedup_window: int = Field(1024, ge=16, le=1_000_000, description="sequence numbers remembered per station and "
                                                                     "origin to refuse a duplicate")
    deadman_ms: float = Field(
        250.0, ge=50, le=10_000,
        description="a station whose heartbeat has been silent (or has reported no sensor) for longer than this has "
                    f"its running task held, ms. Safety: this bounds how long the arm keeps moving for a station "
                    f"whose edge box froze; at least {MIN_DEADMAN_PERIODS} heartbeat periods, so one late heartbeat "
                    "never holds the arm (checked in a cell spec, and by the controller against the period each "
                    "heartbeat carries)")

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


class RouterSpec(Config):
    """Where the cell's router is: the name clients connect by (its certificate carries it) and its port."""

    name: str = Field(min_length=1, description="DNS name or IP address every client connects to the router by; "
                      "its certificate names it and clients check that (verify_name_on_connect)")
    alt_names: list[str] = Field(default_factory=list, description="further names or addresses in the router's "
                                 "certificate (a client connecting by one of these is let in too)")
    port: int = Field(7447, ge=1, le=65535, description="TCP port of the router's TLS endpoint")
    bind: str = Field("0.0.0.0", min_length=1, description="address the router listens on (0.0.0.0: every "
                                                           "interface; 127.0.0.1: a one-machine cell)")

    @property
    def names(self) -> list[str]:
        return [self.name, *[n for n in self.alt_names if n != self.name]]


class StationSpec(Config):
    """An operator station: one edge box (edge-<id>) and one keyboard (keyboard-<id>) on the bus."""

    zone: tuple[float, float] = Field(description="hand-over zone centre on the bench (world x, y), m: tools are "
                                                  "delivered there and only there")


class DisplaySpec(Config):
    """The operator display (read-only, as the monitor role)."""

    host: str = Field("127.0.0.1", description="address the page is served on; loopback unless asked")
    port: int = Field(8050, ge=0, le=65535, description="TCP port of the page")


class CellSpec(Config):
    """One cell, described once."""

    cell: CellId = Field(description="cell id: the second chunk of every key (gesturelink/<cell>/...)")
    router: RouterSpec
    stations: dict[StationId, StationSpec] = Field(min_length=1, description="station id -> station; each gets an "
                                                   "edge-<id> and a keyboard-<id> user on the router")
    cobots: list[CobotId] = Field(default_factory=lambda: ["arm1"], min_length=1, description="cobot ids; one "
                                  "controller drives each")
    grammar: GrammarConfig = GrammarConfig()
    heartbeat_period_ms: float = Field(
        50.0, ge=10, le=1000, description="ms between the heartbeats of every edge runtime and keyboard: the "
        "evidence the controller's deadman (grammar.deadman_ms) watches")
    display: DisplaySpec = DisplaySpec()

    @field_validator("cobots")
    @classmethod
    def _cobots(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError("a cobot is named twice")
        return v

    @field_validator("heartbeat_period_ms")
    @classmethod
    def _deadman(cls, v: float, info: ValidationInfo) -> float:
        grammar = info.data.get("grammar")  # validated before this field (declared before it)
        problem = grammar and deadman_problem(grammar.deadman_ms, v)
        if problem:
            raise ValueError(f"grammar.{problem}")
        return v

    def zones(self) -> dict[str, list[float]]:
        return {s: list(st.zone) for s, st in self.stations.items()}


def read(path: str | Path) -> CellSpec:
    """The spec in the TOML file at `path`; a bad one is one line naming the file and the field."""
    return load(CellSpec, path)


class FromCellSpec(Config):
    """A process config that may take its cell's facts from the cell spec: `cell_spec = "cell.toml"` (relative to
    the config file) fills in what `spec_facts` says; a field given too must say the same (a flag, the environment
    or the file disagreeing with the spec is refused, naming both)."""

    cell_spec: Path | None = Field(None, description="the cell spec (TOML) this process takes its cell's facts from "
                                                     "(None: this config says them itself)")

    @classmethod
    def spec_facts(cls, spec: CellSpec, data: dict[str, Any]) -> dict[str, Any]:
        """Dotted field -> value this config takes from `spec` (`data`: what the file and flags gave)."""
        raise NotImplementedError

    @model_validator(mode="before")
    @classmethod
    def _from_spec(cls, data: Any) -> Any:
        if not isinstance(data, dict) or data.get("cell_spec") is None:
            return data
        if not isinstance(data["cell_spec"], (str, Path)) or not str(data["cell_spec"]):
            raise ValueError(f"cell_spec: expected the path of a cell spec, got {data['cell_spec']!r}")
        path = Path(data["cell_spec"])
        try:
            spec = read(path)
        except InputError as e:  # named from the config that points at it (the error itself names the spec)
            raise ValueError(f"cell_spec: {e}") from None
        return fill(data, cls.spec_facts(spec, data), path)


def _plain(value: Any) -> Any:
    """A value as a file would spell it, for comparing: models dumped, tuples as lists."""
    if isinstance(value, BaseModel):
        return _plain(value.model_dump(exclude_unset=True))
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def fill(data: dict[str, Any], facts: dict[str, Any], spec_path: Path) -> dict[str, Any]:
    """`data` with the spec's `facts` (dotted keys) set; a fact `data` already gives differently is an InputError."""
    out = _plain(data)
    for dotted, value in facts.items():
        node = out
        *parents, leaf = dotted.split(".")
        for p in parents:
            node = node.setdefault(p, {}) if isinstance(node.get(p, {}), dict) else {}
        value = _plain(value)
        if leaf in node and node[leaf] != value:
            raise InputError(spec_path, f"{dotted} is the cell spec's ({value!r}); the config or a flag says "
                                        f"{node[leaf]!r}: remove it there")
        node[leaf] = value
    return out


def one_of(spec: CellSpec, spec_path: Path, what: str, given: str | None, known: list[str]) -> str:
    """The station or cobot `given`, which must be one of the spec's `known`; None: the only one, if there is one."""
    if given is None and len(known) == 1:
        return known[0]
    if given not in known:
        said = f"{what} {given!r} is not" if given is not None else f"say which {what}: none is"
        raise InputError(spec_path, f"{said} one of cell {spec.cell}'s {what}s ({', '.join(known)})")
    return given
