"""What every command group shares: the Typer app, the options several commands take (the Zenoh flags,
declared once, as zenoh-python's examples spell them; the robot side's), and the small helpers: the
progress bar, JSON output, Ctrl-C and SIGTERM, flag parsing.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from edge.errors import GesturelinkError


app = typer.Typer(
    add_completion=False,
    rich_markup_mode="markdown",  # help says [display], [controller] (extras, TOML tables): rich markup ate them
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
    help="gesturelink: hand gestures to cobot tasks. Every command's --help shows a working example. "
         "Every command takes --log-level, -q and -v; GESTURELINK_LOG_LEVEL sets the level for all of them.",
)


_MODE = typer.Option(None, "--mode", "-m", help="zenoh: peer | client")
_CONNECT = typer.Option(None, "--connect", "-e", help="zenoh endpoint to connect to (repeatable)")
_LISTEN = typer.Option(None, "--listen", "-l", help="zenoh endpoint to listen on (repeatable)")
_ZENOH_CONFIG = typer.Option(None, "--zenoh-config", "-c", help="a Zenoh JSON5 config file (flags override it)")
_ZENOH_CFG = typer.Option(None, "--cfg", help="zenoh setting KEY:VALUE, VALUE in JSON5 (repeatable)")


def _progress(total: int):
    """A rich progress bar on stderr for work that takes more than a few seconds: `with _progress(n) as step:`,
    then `step(description)` before each of the n steps."""
    from contextlib import contextmanager

    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    @contextmanager
    def bar():
        console = Console(stderr=True)  # only on a terminal: a log file or a pipe gets no bar
        with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                      console=console, transient=True, disable=not console.is_terminal) as p:
            task = p.add_task("starting", total=total)
            started = [False]

            def step(description: str) -> None:
                if started[0]:
                    p.advance(task)
                started[0] = True
                p.update(task, description=description)

            yield step
            p.update(task, completed=total)

    return bar()


def _csv(value: str) -> list[str]:
    return [v.strip() for v in value.split(",") if v.strip()]


def _bus_flags(mode, connect, listen, zenoh_config, zenoh_cfg=None) -> dict:
    from edge.bus import zenoh_flags

    return zenoh_flags(mode, connect, listen, zenoh_config, zenoh_cfg)


def _write_json(path: Optional[Path], data) -> None:
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(data, indent=1) + "\n")


def _interrupt_on_stop() -> None:
    """SIGINT and SIGTERM both raise KeyboardInterrupt: the clean shutdown (timings printed, everything undeclared)
    whether Ctrl-C, systemd's stop, or a shell that started us in the background with SIGINT ignored."""
    import signal

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.default_int_handler)


def _host_port(value: str, flag: str) -> tuple[str, int]:
    host, sep, port = value.rpartition(":")
    if not sep or not host or not port.isdigit() or int(port) > 65535:
        raise GesturelinkError(f"{flag} {value!r}: expected HOST:PORT, e.g. 127.0.0.1:8050")
    return host.strip("[]"), int(port)


_CELL = typer.Option(None, "--cell", help="cell id (key chunk)")
_COBOT = typer.Option(None, "--cobot", help="cobot id (key chunk)")
_CONTROLLER_CONFIG = typer.Option(None, "--config", help="TOML config file (its [controller] table); flags override")
_ACTION_LOG = typer.Option(None, "--action-log", help="every input, command, event and state change (JSON lines)")
_RECORD = typer.Option(None, "--record", help="render the cell headless into this animated GIF")
_GUI = typer.Option(None, "--gui/--no-gui", help="pybullet's GUI (when a display exists)")


def _controller_config(path: Optional[Path], flags: dict):
    from edge.controller.config import load_controller_config

    return load_controller_config(path, flags)


def _choice(enum_cls, value: str, flag: str):
    try:
        return enum_cls(value)
    except ValueError:
        raise GesturelinkError(f"{flag} {value!r}: choose one of {', '.join(e.value for e in enum_cls)}") from None

