"""The `gesturelink sensor` commands (registered by edge.cli; the work is in edge.sensor.check)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

sensor_app = typer.Typer(no_args_is_help=True, help="The sensor rig: check it against the training data.")


@sensor_app.command("check")
def check(
    source: Optional[str] = typer.Option(None, "--source", help="leap | replay | synthetic (default: the config's)"),
    input: Optional[Path] = typer.Option(None, "--input", help="replay: a SHREC'21 sequence or a recording"),
    speed: Optional[float] = typer.Option(None, "--speed", help="replay/synthetic: 1 recorded rate, 0 fastest"),
    hand: Optional[str] = typer.Option(None, "--hand", help="leap: right | left | any"),
    seed: Optional[int] = typer.Option(None, "--seed", help="synthetic: stream seed"),
    duration: float = typer.Option(10.0, "--duration", help="s of sensor time to record and check"),
    keep: Optional[Path] = typer.Option(None, "--keep", help="also keep the recording here (.jsonl)"),
    json_out: Optional[Path] = typer.Option(None, "--json", help="also write the verdicts as JSON here"),
    config: Optional[Path] = typer.Option(None, "--config", help="TOML config file (its runtime table)"),
    model: Optional[Path] = typer.Option(None, "--model", help="the model whose load-time check to print "
                                         "(default: the config's, else the shipped default)"),
) -> None:
    """Record a few seconds from any source and compare them with the training data: chirality, palm normal,
    finger direction, hand size, frame rate, jitter, dropped frames. Exit 0 on pass, 1 on fail.

    Example: gesturelink sensor check --config /etc/gesturelink/edge-s1.toml --duration 20 --json runs/check.json
    """
    from edge.runtime import config as rc
    from edge.sensor.check import check as run_check

    src = rc.load_source_config(config, rc.source_flags(source, input, speed, hand, seed))
    from edge.model import DEFAULT_MODEL, load_model

    # the model the runtime would load here, checked as it checks it (an int8 file failing: the fp32 beside it)
    loaded = load_model(model or Path(rc._file_data(config, {}).get("model", DEFAULT_MODEL)))
    typer.echo(f"model: {loaded.path.name}: {loaded.check.short()}: {loaded.check.line()}")
    report = run_check(src, duration, keep)
    for line in report.lines():
        typer.echo(line)
    if json_out:
        json_out.parent.mkdir(parents=True, exist_ok=True)
        json_out.write_text(json.dumps(report.to_json() | {"model_check": loaded.check.model_dump(mode="json")},
                                       indent=1) + "\n")
    raise typer.Exit(0 if report.ok else 1)
