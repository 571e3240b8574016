"""The robot side (edge.cell, edge.controller, the `cell` extra): controller, cell demo|replay, keyboard, kpi.

    gesturelink controller --cell cell1 --cobot arm1 -m client -e tcp/127.0.0.1:7447
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from edge.cell.config import ROBOT_TYPES
from edge.errors import GesturelinkError
from edge.cli.common import (
    _ACTION_LOG, _CELL, _COBOT, _CONNECT, _CONTROLLER_CONFIG, _GUI, _LISTEN, _MODE, _RECORD, _ZENOH_CFG,
    _ZENOH_CONFIG, _bus_flags, _controller_config, _interrupt_on_stop, app
)


cell_app = typer.Typer(no_args_is_help=True, help="The simulated cobot cell (pybullet): run skills, replay inputs.")
app.add_typer(cell_app, name="cell")


@app.command()
def controller(
    cell: Optional[str] = _CELL,
    cobot: Optional[str] = _COBOT,
    mode: Optional[str] = _MODE,
    connect: Optional[list[str]] = _CONNECT,
    listen: Optional[list[str]] = _LISTEN,
    zenoh_config: Optional[Path] = _ZENOH_CONFIG,
    zenoh_cfg: Optional[list[str]] = _ZENOH_CFG,
    config: Optional[Path] = _CONTROLLER_CONFIG,
    action_log: Optional[Path] = _ACTION_LOG,
    robot: Optional[str] = typer.Option(None, "--robot", help="the cobot: sim (the pybullet cell, the cell "
                                        "extra) | mock (no physics: runs on an edge-only install); default: the "
                                        "config's robot.type, else sim"),
    record: Optional[Path] = _RECORD,
    gui: Optional[bool] = _GUI,
    duration: Optional[float] = typer.Option(None, "--duration", help="s to serve (default: until Ctrl-C)"),
) -> None:
    """Serve the cell controller: gestures and keyboard commands in, the cobot's commands, state and events out
    (gesturelink/<cell>/cobot/<id>/...), status on .../status.

    Example: gesturelink controller --cell cell1 --cobot arm1 --listen tcp/127.0.0.1:7447
    --action-log runs/actions.jsonl
    """
    if robot is not None and robot not in ROBOT_TYPES:
        raise GesturelinkError(f"--robot {robot!r}: choose one of {', '.join(ROBOT_TYPES)}")
    cfg = _controller_config(config, {"cell": cell, "cobot": cobot, "robot.type": robot, "robot.gui": gui,
                                      "robot.record.path": str(record) if record else None,
                                      **_bus_flags(mode, connect, listen, zenoh_config, zenoh_cfg)})
    if cfg.robot.type == "sim":
        from edge.cell import sim  # noqa: F401  the cell extra, checked before the controller joins the bus
    from edge.controller.service import serve  # after the config: a config error needs no physics engine

    _interrupt_on_stop()
    summary = serve(cfg, duration, action_log)
    typer.echo(json.dumps(summary, indent=1))


@cell_app.command("demo")
def cell_demo(
    tool: int = typer.Option(2, "--tool", min=1, max=4, help="tool 1-4 (wire.TOOLS; checked again by the cell)"),
    station: str = typer.Option("s1", "--station", help="station whose hand-over zone it goes to"),
    speed: Optional[float] = typer.Option(None, "--joint-speed", help="joint speed limit, rad/s"),
    tool_speed: Optional[float] = typer.Option(None, "--tool-speed", help="tool (grasp point) speed limit, m/s"),
    config: Optional[Path] = _CONTROLLER_CONFIG,
    record: Optional[Path] = _RECORD,
    gui: Optional[bool] = _GUI,
) -> None:
    """Fetch a tool to a station and return it, straight on the simulated cell, and print how long each took.

    Example: gesturelink cell demo --tool 2 --station s1 --record runs/cell.gif
    """
    from edge.cell.demo import fetch_and_return, format_result

    cfg = _controller_config(config, {"robot.type": "sim", "robot.gui": gui, "robot.joint_speed_limit_rad_s": speed,
                                      "robot.tool_speed_limit_m_s": tool_speed,
                                      "robot.record.path": str(record) if record else None})
    typer.echo(format_result(fetch_and_return(cfg.robot, tool, station)))


@cell_app.command("replay")
def cell_replay(
    inputs: Path = typer.Argument(..., help="JSON lines: GestureEvent, keyboard CobotCommand or alive records"),
    latency_ms: float = typer.Option(0.0, "--latency-ms", help="publication to controller delay to assume, ms"),
    max_s: float = typer.Option(300.0, "--max-s", help="stop after this much simulated time (a hold never resumed)"),
    config: Optional[Path] = _CONTROLLER_CONFIG,
    action_log: Optional[Path] = _ACTION_LOG,
    record: Optional[Path] = _RECORD,
) -> None:
    """Replay logged operator inputs through the controller and the simulated cell on simulated time
    (deterministic: the same inputs give the same action log).

    Example: gesturelink cell replay runs/gestures.jsonl --action-log runs/actions.jsonl --record runs/replay.gif
    """
    from edge.controller.replay import read_inputs, run as replay_run

    cfg = _controller_config(config, {"robot.record.path": str(record) if record else None})
    records = replay_run(cfg, read_inputs(inputs, round(latency_ms * 1000)), action_log, max_s)
    for rec in records:
        if rec["kind"] in ("command", "event"):
            what = rec.get("action") or rec.get("event")
            typer.echo(f"{rec['t_us']:>20} {rec['kind']:<8} {what:<9} {rec.get('reason') or ''}")


@app.command()
def keyboard(
    cell: Optional[str] = _CELL,
    station: Optional[str] = typer.Option(None, "--station", help="the station this keyboard stands at"),
    cobot: Optional[str] = _COBOT,
    script: Optional[Path] = typer.Option(None, "--script", help="timed keys, '<seconds> <key>' per line"),
    mode: Optional[str] = _MODE,
    connect: Optional[list[str]] = _CONNECT,
    listen: Optional[list[str]] = _LISTEN,
    zenoh_config: Optional[Path] = _ZENOH_CONFIG,
    zenoh_cfg: Optional[list[str]] = _ZENOH_CFG,
    linger: Optional[float] = typer.Option(None, "--linger", help="s to stay up after the last key (the station's "
                                                                  "liveliness goes with the keyboard)"),
    config: Optional[Path] = typer.Option(None, "--config", help="TOML config file (its [keyboard] table)"),
) -> None:
    """The baseline input: keys 1-4 select a tool, g fetch, e return, d cancel, x hold, o resume (from stdin, a
    line at a time, or --script); each command goes to the controller on gesturelink/<cell>/<station>/keys.

    Example: gesturelink keyboard --cell cell1 --station s1 --connect tcp/127.0.0.1:7447 --script runs/keys.txt
    --linger 20
    """
    from edge.config import load
    from edge.controller import keyboard as kb

    cfg = load(kb.KeyboardConfig, config, {"cell": cell, "station": station, "cobot": cobot, "linger_s": linger,
                                           **_bus_flags(mode, connect, listen, zenoh_config, zenoh_cfg)}, section="keyboard")
    _interrupt_on_stop()
    result = kb.run(cfg, kb.keys_from(script), echo=typer.echo)
    typer.echo(f"{result.sent} commands sent")
    if result.unheard:
        raise GesturelinkError(f"{result.unheard} of {result.sent} commands reached no controller (nothing "
                               f"subscribed to gesturelink/{cfg.cell}/{cfg.station}/keys)")


@app.command()
def kpi(
    # No defaults here: KpiConfig (edge.rig.kpi) holds them, with their reasons; a flag not given is None.
    detection_delay: Optional[float] = typer.Option(None, "--detection-delay", help="recognizer's detection delay, "
                                                    "s (default 0.5)"),
    delay_from: Optional[str] = typer.Option(None, "--delay-from", help="the delay counts from the gesture's end "
                                             "| onset (default end)"),
    static_hold: Optional[float] = typer.Option(None, "--static-hold", help="s a static sign is held (default: "
                                                                             "its SHREC'21 median)"),
    reach: Optional[float] = typer.Option(None, "--reach", help="KLM H: hands to the keyboard, s (default 0.40)"),
    keystroke: Optional[float] = typer.Option(None, "--keystroke", help="KLM K: one keystroke, s (default 0.28)"),
    mental: Optional[float] = typer.Option(None, "--mental", help="mental preparation added to both modes, s "
                                           "(default 0)"),
    config: Optional[Path] = _CONTROLLER_CONFIG,
    json_out: Optional[Path] = typer.Option(None, "--json", help="also write the table and its config here"),
) -> None:
    """Task KPIs of gesture versus keyboard input on one scripted scenario in the simulated cell: time from the
    operator's intent to the command accepted, the cobot acting, and the goal (tool delivered, returned, held).

    Example: gesturelink kpi --detection-delay 0.5 --json runs/kpi.json
    """
    from edge.config import load
    from edge.rig import kpi as kpi_mod

    cfg = load(kpi_mod.KpiConfig, None, {
        "detection_delay_s": detection_delay, "delay_from": delay_from, "static_hold_s": static_hold,
        "reach_s": reach, "keystroke_s": keystroke, "mental_s": mental,
        "controller": _controller_config(config, {}).model_dump()})
    typer.echo(kpi_mod.format_table(kpi_mod.run(cfg, json_out)))

