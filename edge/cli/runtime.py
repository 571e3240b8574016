"""The edge runtime (edge.runtime): run, record; and sensor check (edge.sensor).

    gesturelink run --source replay --input runs/syn.jsonl --speed 0 --cell cell1 --station s1
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from edge.cli.common import (
    _CELL, _CONNECT, _LISTEN, _MODE, _ZENOH_CFG, _ZENOH_CONFIG, _bus_flags, _interrupt_on_stop, _write_json, app
)


_SOURCE = typer.Option(None, "--source", help="leap | replay | synthetic (default: the config file's)")
_INPUT = typer.Option(None, "--input", help="replay: a SHREC'21 sequence file or a gesturelink recording")
_SPEED = typer.Option(None, "--speed", help="replay/synthetic: 1 recorded rate, 2 twice as fast, 0 as fast as possible")
_HAND = typer.Option(None, "--hand", help="leap: right | left (mirrored) | any")
_SEED = typer.Option(None, "--seed", help="synthetic: stream seed")
_CONFIG = typer.Option(None, "--config", help="TOML config file (its runtime table); flags override it")


@app.command()
def run(
    source: Optional[str] = _SOURCE,
    input: Optional[Path] = _INPUT,
    speed: Optional[float] = _SPEED,
    hand: Optional[str] = _HAND,
    seed: Optional[int] = _SEED,
    cell: Optional[str] = _CELL,
    station: Optional[str] = typer.Option(None, "--station", help="station id (key chunk)"),
    model: Optional[Path] = typer.Option(None, "--model", help="ONNX model (default: models/gesture.int8.onnx)"),
    scores: Optional[bool] = typer.Option(None, "--scores/--no-scores", help="publish per-window scores"),
    hand_stream: Optional[bool] = typer.Option(None, "--hand-stream/--no-hand-stream",
                                               help="publish the hand, 25 Hz, on .../hand (for the display)"),
    wait: Optional[float] = typer.Option(None, "--wait-for-subscriber", help="s to wait for a ready controller "
                                         "(token gesturelink/<cell>/cobot/*/ready) subscribed to the gestures"),
    threads: Optional[int] = typer.Option(None, "--threads", help="ONNX Runtime intra-op threads (default: 1)"),
    cpu: Optional[int] = typer.Option(None, "--cpu", help="pin the inference (loop) thread alone to this CPU"),
    mode: Optional[str] = _MODE,
    connect: Optional[list[str]] = _CONNECT,
    listen: Optional[list[str]] = _LISTEN,
    zenoh_config: Optional[Path] = _ZENOH_CONFIG,
    zenoh_cfg: Optional[list[str]] = _ZENOH_CFG,
    config: Optional[Path] = _CONFIG,
    json_out: Optional[Path] = typer.Option(None, "--json", help="also write the run's summary here (JSON)"),
    events: Optional[Path] = typer.Option(None, "--events", help="also write every gesture published, one "
                                          "GestureEvent per line (what `cell replay` reads)"),
) -> None:
    """Recognize gestures live and publish them on gesturelink/<cell>/<station>/gesture.

    Example: gesturelink run --source replay --input data/training_set/sequences/1.txt --cell c1 --station s1
    --listen tcp/127.0.0.1:7447 --speed 1
    """
    from edge.runtime import config as rc
    from edge.runtime.loop import run as run_loop

    flags = {"cell": cell, "station": station, "model": str(model) if model else None,
             "publish.scores": scores, "publish.hand": hand_stream, "publish.wait_for_subscriber_s": wait,
             "inference.intra_op_threads": threads, "inference_cpu": cpu,
             **rc.source_flags(source, input, speed, hand, seed),
             **_bus_flags(mode, connect, listen, zenoh_config, zenoh_cfg)}
    cfg = rc.load_config(config, flags)
    _interrupt_on_stop()
    result = run_loop(cfg)
    typer.echo(result.summary())
    _write_json(json_out, result.to_json())
    if events is not None:
        events.parent.mkdir(parents=True, exist_ok=True)
        events.write_text("".join(e.to_bytes().decode() + "\n" for e in result.events))


@app.command()
def record(
    out: Path = typer.Option(..., "--out", help="the recording to write (.jsonl)"),
    source: Optional[str] = _SOURCE,
    input: Optional[Path] = _INPUT,
    speed: Optional[float] = _SPEED,
    hand: Optional[str] = _HAND,
    seed: Optional[int] = _SEED,
    duration: Optional[float] = typer.Option(None, "--duration", help="s of sensor time to record"),
    frames: Optional[int] = typer.Option(None, "--frames", help="frames to record"),
    config: Optional[Path] = _CONFIG,
) -> None:
    """Record any source to a gesturelink recording (JSON lines, sensor timestamps), for `run --source replay`.

    Example: gesturelink record --source leap --hand right --duration 60 --out runs/s1.jsonl
    """
    from edge.runtime import config as rc
    from edge.runtime.record import record as record_source

    src = rc.load_source_config(config, rc.source_flags(source, input, speed, hand, seed))
    _interrupt_on_stop()
    counts = record_source(src, out, duration_s=duration, max_frames=frames)
    typer.echo(f"{out}: {counts['frames']} frames ({counts['no_hand']} without a hand) in {counts['wall_s']:.1f} s")


from edge.sensor.command import sensor_app  # noqa: E402 - `gesturelink sensor check` (edge.sensor)

app.add_typer(sensor_app, name="sensor")
