"""The `gesturelink` command line: a thin typer layer over pure functions, one module per command group
(recognize, train, bench, synth, runtime, robot, display, demo, deploy; what they share in common). User errors
are one line, exit 2.

    gesturelink score runs/val.txt data/training_set/annotations_revised_training.txt --json runs/score.json
"""

from __future__ import annotations

import logging
import sys
from enum import Enum
from typing import Optional

import typer

from edge.errors import GesturelinkError
from edge.cli.common import app
# each group module registers its commands on `app` when imported
# in this order: the order `gesturelink --help` lists them
from edge.cli import demo, deploy, display, model, recognize, train, bench, synth  # noqa: E402,F401
from edge.cli import robot, runtime, rig  # noqa: E402,F401


EXTRAS = {"pybullet": "cell", "pybullet_data": "cell", "PIL": "plots", "starlette": "display", "uvicorn": "display",
          "torch": "train", "onnx": "train", "onnxscript": "train", "tqdm": "train"}
LEVELS = ("debug", "info", "warning", "error")
LogLevel = Enum("LogLevel", {v: v for v in LEVELS}, type=str)


def _version(value: bool) -> None:
    if value:
        from importlib.metadata import version

        typer.echo(f"gesturelink {version('gesturelink')}")
        raise typer.Exit()


def _root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="print the version and exit")) -> None:
    """Also before the subcommand (`gesturelink -v run ...`): the same logging options as every command's."""


class _IsoFormatter(logging.Formatter):
    """ISO 8601 local time with milliseconds and the UTC offset: log lines from several boxes sort and compare."""

    def formatTime(self, record, datefmt=None):  # noqa: N802 (logging's name)
        from datetime import datetime

        return datetime.fromtimestamp(record.created).astimezone().isoformat(timespec="milliseconds")


def _setup_logging() -> None:
    import os

    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_IsoFormatter("%(asctime)s %(levelname).1s %(name)s: %(message)s"))
    level = os.environ.get("GESTURELINK_LOG_LEVEL", "info").lower()
    logging.basicConfig(level=level.upper() if level in LEVELS else logging.INFO, handlers=[handler])


def _with_logging(f):
    """`f` with --log-level, -q and -v added to its parameters: every command takes them after its name."""
    import functools
    import inspect

    sig = inspect.signature(f)
    extra = [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=opt, annotation=ann)
             for name, opt, ann in _LOG_PARAMS]

    @functools.wraps(f)
    def wrapper(*args, log_level: Optional[LogLevel] = None, quiet: bool = False, verbose: bool = False, **kwargs):
        if log_level or quiet or verbose:
            logging.getLogger().setLevel("DEBUG" if verbose else "WARNING" if quiet else log_level.value.upper())
        return f(*args, **kwargs)

    wrapper.__signature__ = sig.replace(parameters=[*sig.parameters.values(), *extra])
    wrapper.__annotations__ = {**getattr(f, "__annotations__", {}), **{n: a for n, _, a in _LOG_PARAMS}}
    return wrapper


_LOG_PARAMS = [
    ("log_level", typer.Option(None, "--log-level", help=f"{' | '.join(LEVELS)} (default info; "
                                                          "$GESTURELINK_LOG_LEVEL)"), Optional[LogLevel]),
    ("quiet", typer.Option(False, "--quiet", "-q", help="warnings and errors only"), bool),
    ("verbose", typer.Option(False, "--verbose", "-v", help="debug logging"), bool),
]


def command():
    """The click command behind `gesturelink`, with the shared logging options on the root and every subcommand."""
    if app.registered_callback is None:
        app.callback()(_with_logging(_root))
    typers = [app]
    while typers:
        t = typers.pop()
        for info in t.registered_commands:
            if not getattr(info.callback, "_logging", False):
                info.callback = _with_logging(info.callback)
                info.callback._logging = True
        typers += [g.typer_instance for g in t.registered_groups]
    return typer.main.get_command(app)


def main() -> None:
    _setup_logging()
    try:
        command().main(prog_name="gesturelink")
    except GesturelinkError as e:
        typer.echo(f"gesturelink: error: {e}", err=True)
        sys.exit(e.exit_code)
    except ModuleNotFoundError as e:
        extra = EXTRAS.get((e.name or "").split(".")[0])
        if extra is None:
            raise
        typer.echo(f"gesturelink: error: this command needs the {extra} extra: pip install 'gesturelink[{extra}]' "
                   f"(no module named {e.name})", err=True)
        sys.exit(2)
    except KeyboardInterrupt:
        sys.exit(130)



if __name__ == "__main__":
    main()
