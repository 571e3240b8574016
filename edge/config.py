"""Component configuration: one pydantic model per component, loaded from TOML and overridden by CLI flags.

Every component's model derives from `Config` (unknown keys are an error, not a silent no-op). `load` reads an
optional TOML file, applies flag overrides given as dotted keys, and validates; a bad value is one line naming the
file and the field.
"""

from __future__ import annotations

import tomllib
import typing
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, ValidationError

from edge.errors import InputError, read_text


class Config(BaseModel):
    # NaN and infinity are refused in every component's config (both are valid TOML floats): a NaN station
    # coordinate once passed validation and raised inside the arm's planner while the arm moved; an infinite
    # timeout is a hang.
    model_config = ConfigDict(extra="forbid", validate_default=True, allow_inf_nan=False)


C = TypeVar("C", bound=Config)


def read_toml(path: str | Path, section: str | None = None) -> dict[str, Any]:
    """The TOML document at `path`, or one table of it (`section`, dotted for nested tables; missing: empty)."""
    path = Path(path)
    try:
        doc = tomllib.loads(read_text(path, "config"))
    except tomllib.TOMLDecodeError as e:
        raise InputError(path, f"not valid TOML: {e}") from None
    for part in section.split(".") if section else ():
        doc = doc.get(part, {})
        if not isinstance(doc, dict):
            raise InputError(path, "expected a table", field=section)
    return doc


def _kinds(annotation) -> list:
    """The classes a field's annotation admits (Optional, unions, Annotated and list[...] unwrapped)."""
    args = typing.get_args(annotation)
    if not args:
        return [annotation]
    return [k for a in args for k in _kinds(a)]


def anchor_paths(cls: type[BaseModel], data: dict[str, Any], base: Path) -> dict[str, Any]:
    """`data` (read from a file in folder `base`) with every relative path field made relative to that folder: a
    config means the same wherever it is read from (under systemd the working directory is /)."""
    out = dict(data)
    for name, field in cls.model_fields.items():
        value = out.get(name)
        kinds = _kinds(field.annotation)
        if Path in kinds and isinstance(value, str) and value and not Path(value).is_absolute():
            out[name] = str(base / value)
        elif Path in kinds and isinstance(value, list):
            out[name] = [str(base / v) if isinstance(v, str) and not Path(v).is_absolute() else v for v in value]
        elif isinstance(value, dict):
            models = [k for k in kinds if isinstance(k, type) and issubclass(k, BaseModel)]
            # a discriminated union: the member whose fields hold every key given
            fits = [m for m in models if set(value) <= set(m.model_fields)]
            if fits:
                out[name] = anchor_paths(fits[0], value, base)
    return out


def merge(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """`base` with dotted-key overrides applied (`{"zenoh.mode": "client"}`); None means "flag not given"."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    for dotted, value in overrides.items():
        if value is None:
            continue
        node = out
        *parents, leaf = dotted.split(".")
        for p in parents:
            child = node.get(p)
            node[p] = dict(child) if isinstance(child, dict) else {}
            node = node[p]
        node[leaf] = value
    return out


ENV_PREFIX = "GESTURELINK_"


def env_overrides(section: str | None) -> dict[str, Any]:
    """`GESTURELINK_<SECTION>__<FIELD>[__<SUBFIELD>...]=VALUE` as dotted overrides of that table's fields (VALUE
    read as JSON when it parses: numbers, true/false, lists; otherwise a string). The one rule for every command;
    the environment sits between the file and the flags."""
    if not section:
        return {}
    import json
    import os

    prefix = f"{ENV_PREFIX}{section.upper().replace('.', '__')}__"
    out = {}
    for key, value in os.environ.items():
        if key.startswith(prefix) and len(key) > len(prefix):
            try:
                parsed = json.loads(value)
            except ValueError:
                parsed = value
            out[key[len(prefix):].lower().replace("__", ".")] = parsed
    return out


def load(cls: type[C], path: str | Path | None = None, overrides: dict[str, Any] | None = None,
         section: str | None = None) -> C:
    """Build a `cls` from an optional TOML file (one `section` of it), the environment and flag overrides."""
    data = anchor_paths(cls, read_toml(path, section), Path(path).parent) if path is not None else {}
    data = merge(merge(data, env_overrides(section)), overrides or {})
    try:
        return cls.model_validate(data)
    except ValidationError as e:
        raise config_error(e, path, section, cls) from None


def config_error(e: ValidationError, path: str | Path | None, section: str | None = None,
                 cls: type[BaseModel] | None = None) -> InputError:
    """The most telling validation error as one line. An unknown key goes first, since it usually explains the
    "missing" one beside it (`statoin = "s1"`): `file: unknown key 'statoin' in [runtime], did you mean 'station'?`.
    Otherwise from a file: `file: section.field: message`. From flags alone (no file), the field is named as its
    flag, by the CLI's rule that a flag is its field's name in kebab case: `--cell is required`,
    `--speed: Input should be greater than 0`."""
    errors = e.errors()
    err = next((x for x in errors if x["type"] == "extra_forbidden"), errors[0])
    loc = [str(p) for p in err["loc"]]
    if err["type"] == "extra_forbidden":
        return _unknown_key(err["loc"], path, section, cls)
    if err["type"] in ("union_tag_not_found", "union_tag_invalid"):
        names, models = _walk(cls, loc)
        table = ".".join(([section] if section else []) + names)
        tags = ", ".join(f"'{t}'" for t in (_tag_of(m) for m in models) if t)
        given = err.get("ctx", {}).get("tag")
        what = f"type '{given}' is not one of {tags}" if given is not None else f"needs a type: one of {tags}"
        return InputError(path if path is not None else "config", f"[{table}] {what}")
    if path is None:
        names = [str(p) for p in err["loc"] if not isinstance(p, int)]
        flag = "--" + names[-1].replace("_", "-") if names else "a flag"
        return InputError(flag, "is required" if err["type"] == "missing" else err["msg"], sep=" " if
                          err["type"] == "missing" else ": ")
    where = ".".join(_walk(cls, loc)[0])
    field = ".".join(p for p in (section, where) if p) or None  # a whole-table check names the table
    return InputError(path, err["msg"], field=field)


def _unknown_key(loc: tuple, path: str | Path | None, section: str | None, cls: type[BaseModel] | None) -> InputError:
    """`unknown key 'statoin' in [runtime], did you mean 'station'?`: the table as the file spells it, and the
    nearest known key of that table when one is close."""
    import difflib

    *parents, key = [str(p) for p in loc]
    names, models = _walk(cls, parents)
    known = list(models[0].model_fields) if len(models) == 1 else []
    table = ".".join(([section] if section else []) + names)
    hint = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    message = f"unknown key '{key}' in [{table}]" if table else f"unknown key '{key}'"
    if hint:
        message += f", did you mean '{hint[0]}'?"
    return InputError(path if path is not None else "config", message)


def _walk(cls: type[BaseModel] | None, parents: list[str]) -> tuple[list[str], list[type[BaseModel]]]:
    """(the table names as the file writes them, the models the last table may be) along `parents` of a pydantic
    error location. A discriminated union's member appears in a location as its tag (`source.replay.speeed`),
    which the file does not spell: it only narrows the models."""
    names: list[str] = []
    models = [cls] if cls is not None else []
    for part in parents:
        holders = [m for m in models if part in m.model_fields]
        if holders:
            names.append(part)
            kinds = _kinds(holders[0].model_fields[part].annotation)
            models = [k for k in kinds if isinstance(k, type) and issubclass(k, BaseModel)]
        elif any(_tag_of(m) == part for m in models):
            models = [m for m in models if _tag_of(m) == part]
        else:  # a list's index, or a table no model describes
            names.append(part)
    return names, models


def _tag_of(model: type[BaseModel]) -> str | None:
    field = model.model_fields.get("type")
    args = typing.get_args(field.annotation) if field is not None else ()
    return str(args[0]) if args else None
