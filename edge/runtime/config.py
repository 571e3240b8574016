"""The runtime's configuration: one model for `gesturelink run`, read from a TOML file's [runtime] table and
overridden by flags. Everything about the model itself (window, stride, frame rate, classes, thresholds) comes from
the model file's metadata and is deliberately not configurable here.

    [runtime]
    cell = "c1"            # or cell_spec = "cell.toml": the cell, hold gesture and heartbeat period from the spec
    station = "s1"
    model = "models/gesture.int8.onnx"
    [runtime.source]
    type = "leap"          # leap | replay | synthetic
    hand = "right"
    [runtime.zenoh]
    mode = "client"
    connect = ["tcp/10.0.0.2:7447"]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

from pydantic import Field, ValidationError, field_validator

from edge import wire
from edge.bus import ZenohConfig
from edge.cellspec import CellSpec, FromCellSpec, one_of
from edge.config import Config, anchor_paths, config_error, env_overrides, merge, read_toml
from edge.model import DEFAULT_MODEL, OrtConfig
from edge.runtime.publish import PublishConfig
from edge.runtime.resample import ResampleConfig
from edge.runtime.source import SourceConfig

SECTION = "runtime"
C = TypeVar("C", bound=Config)


class RuntimeConfig(FromCellSpec):
    """`gesturelink run`. With a cell spec, the cell, the hold gesture (sent on the hold lane) and the heartbeat
    period are the spec's, and the station must be one of its stations."""

    cell: wire.Id
    station: wire.Id
    model: Path = Field(DEFAULT_MODEL, description="the ONNX model; its metadata is the recognizer's whole contract")
    source: SourceConfig
    inference: OrtConfig = OrtConfig()  # threads for ONNX Runtime: see edge.model.OrtConfig for why 1
    inference_cpu: int | None = Field(
        None, ge=0, description="CPU the loop thread (and so inference, on its one intra-op thread) is pinned to, "
        "after Zenoh's threads have started: they keep every core. None: not pinned")
    resample: ResampleConfig = ResampleConfig()
    publish: PublishConfig = PublishConfig()
    zenoh: ZenohConfig = ZenohConfig()

    @field_validator("station")
    @classmethod
    def _not_cobot(cls, v: str) -> str:
        if v == "cobot":
            raise ValueError("'cobot' is reserved for gesturelink/<cell>/cobot/...")
        return v

    @classmethod
    def spec_facts(cls, spec: CellSpec, data: dict[str, Any]) -> dict[str, Any]:
        station = one_of(spec, Path(data["cell_spec"]), "station", data.get("station"), list(spec.stations))
        return {"cell": spec.cell, "station": station, "publish.urgent": [spec.grammar.hold],
                "publish.heartbeat_period_s": spec.heartbeat_period_ms / 1000}


def load_config(path: str | Path | None, overrides: dict[str, Any]) -> RuntimeConfig:
    """RuntimeConfig from the [runtime] table of `path` (optional) and dotted flag overrides."""
    data = merge(_file_data(path, overrides), env_overrides(SECTION))
    return _validate(RuntimeConfig, merge(data, overrides), path)


class _SourceOnly(Config):
    source: SourceConfig


def load_source_config(path: str | Path | None, overrides: dict[str, Any]):
    """Just the source, from the same [runtime.source] table and `source.*` flags (for `gesturelink record`)."""
    data = {k: v for k, v in _file_data(path, overrides).items() if k == "source"}
    overrides = {k: v for k, v in overrides.items() if k.startswith("source.")}
    return _validate(_SourceOnly, merge(data, overrides), path).source


def _file_data(path: str | Path | None, overrides: dict[str, Any]) -> dict[str, Any]:
    """The file's [runtime] table. A `source.type` flag naming another backend than the file drops the file's whole
    source table: its fields belong to the other backend and would be rejected as unknown."""
    data = anchor_paths(RuntimeConfig, read_toml(path, SECTION), Path(path).parent) if path is not None else {}
    flag_type = overrides.get("source.type")
    file_source = data.get("source") if isinstance(data.get("source"), dict) else {}
    if flag_type is not None and file_source.get("type", flag_type) != flag_type:
        data = {k: v for k, v in data.items() if k != "source"}
    return data


def _validate(cls: type[C], data: dict[str, Any], path: str | Path | None) -> C:
    try:
        return cls.model_validate(data)
    except ValidationError as e:
        raise config_error(e, path, SECTION, cls) from None


def source_flags(source: str | None, input: Path | None, speed: float | None, hand: str | None,
                 seed: int | None) -> dict[str, Any]:
    """The CLI's source flags as dotted overrides (None: not given, the file or the default decides)."""
    return {"source.type": source, "source.input": str(input) if input else None, "source.speed": speed,
            "source.hand": hand, "source.seed": seed}

