"""The operator display (edge.display, the `display` extra).

    gesturelink display --cell cell1 --mode client --connect tcp/127.0.0.1:7447 --bind 127.0.0.1:8050
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from edge.cli.common import (
    _CELL, _CONNECT, _LISTEN, _MODE, _ZENOH_CFG, _bus_flags, _host_port, _interrupt_on_stop, app
)


@app.command()
def display(
    cell: Optional[str] = _CELL,
    bind: Optional[str] = typer.Option(None, "--bind", help="HOST:PORT to serve the page on (default "
                                                            "127.0.0.1:8050; port 0: any free one)"),
    station: Optional[list[str]] = typer.Option(None, "--station", help="station to show (repeatable; default: "
                                                                        "the cell's)"),
    controller_config: Optional[Path] = typer.Option(None, "--controller-config", help="the controller's TOML: "
                                                     "grammar (legend) and stations"),
    model: Optional[Path] = typer.Option(None, "--model", help="model whose thresholds the bars show"),
    keyboard: Optional[bool] = typer.Option(None, "--keyboard/--no-keyboard", help="keyboard fallback from the "
                                                                                   "page (off by default)"),
    mode: Optional[str] = _MODE,
    connect: Optional[list[str]] = _CONNECT,
    listen: Optional[list[str]] = _LISTEN,
    zenoh_config: Optional[Path] = typer.Option(None, "--zenoh-config", "-c", help="a Zenoh JSON5 config file (on "
                                                "a secured router: the monitor role's)"),
    zenoh_cfg: Optional[list[str]] = _ZENOH_CFG,
    config: Optional[Path] = typer.Option(None, "--config", help="TOML config file (its [display] table)"),
) -> None:
    """The operator display: one page, live from the bus, showing what the sensor sees, what the model thinks and
    what the controller will do (needs the display extra: pip install 'gesturelink[display]').

    Example: gesturelink display --cell cell1 --mode client --connect tcp/127.0.0.1:7447 --bind 127.0.0.1:8050
    """
    from edge.config import load
    from edge.display.config import DisplayConfig
    from edge.display.server import serve

    host, port = _host_port(bind, "--bind") if bind else (None, None)
    cfg = load(DisplayConfig, config, {"cell": cell, "host": host, "port": port, "stations": station or None,
                                       "controller_config": str(controller_config) if controller_config else None,
                                       "model": str(model) if model else None, "keyboard.enabled": keyboard,
                                       **_bus_flags(mode, connect, listen, zenoh_config, zenoh_cfg)}, section="display")
    _interrupt_on_stop()
    serve(cfg, echo=typer.echo)

