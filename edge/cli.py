"""The `gesturelink` command line: a thin typer layer over pure functions. User errors are one line, exit 2.

    gesturelink score runs/val.txt data/training_set/annotations_revised_training.txt --json runs/score.json
"""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path
from typing import Optional

import typer

from edge.errors import GesturelinkError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="gesturelink: hand gestures to cobot tasks. Every command's --help shows a working example.",
)


@app.callback()
def _root(verbose: bool = typer.Option(False, "--verbose", "-v", help="debug logging")) -> None:
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO,
        format="%(asctime)s %(levelname).1s %(name)s: %(message)s",
        datefmt="%H:%M:%S",
        stream=sys.stderr,
    )


@app.command()
def score(
    submission: Path = typer.Argument(..., help="submission file (official SHREC'21 format)"),
    annotations: Path = typer.Argument(..., help="ground-truth annotation file"),
    json_out: Optional[Path] = typer.Option(None, "--json", help="also write the full report as JSON here"),
    delays: Optional[Path] = typer.Option(None, "--delays", help="reporting frame per gesture (from `detect`)"),
    only_submitted: bool = typer.Option(False, help="score only the sequences the submission names"),
    defects: str = typer.Option("repair", help="annotation intervals ending before they start: repair|drop|error"),
) -> None:
    """Score a submission by the official SHREC'21 protocol (and SHREC'22's delay, given --delays).

    Example: gesturelink score runs/val.txt data/training_set/annotations_revised_training.txt --only-submitted
    """
    from edge import scoring, shrec

    policy = _choice(shrec.DefectPolicy, defects, "--defects")
    truth = shrec.read_annotations(annotations, policy)
    sub = shrec.read_submission(submission)
    reported, rate = scoring.read_delays(delays) if delays else (None, shrec.FRAME_RATE_HZ)
    report = scoring.score(sub, truth, reported, frame_rate_hz=rate, only_submitted=only_submitted)
    typer.echo(scoring.format_report(report))
    if json_out:
        json_out.parent.mkdir(parents=True, exist_ok=True)
        json_out.write_text(json.dumps(report.to_json(), indent=1) + "\n")


@app.command()
def layout() -> None:
    """Print the skeleton layout, the Leap mapping and the gesture vocabulary (the shared contracts).

    Example: gesturelink layout
    """
    from edge import skeleton, vocabulary

    typer.echo("joint            parent    leap source")
    for i, (name, m) in enumerate(zip(skeleton.JOINTS, skeleton.LEAP_MAPPING)):
        parent = skeleton.JOINTS[skeleton.PARENTS[i]] if skeleton.PARENTS[i] >= 0 else "-"
        typer.echo(f"{i:>2} {name:<13} {parent:<9} {m.why}")
    typer.echo("")
    for i, name in enumerate(vocabulary.CLASSES):
        typer.echo(f"{i:>2} {name:<11} {vocabulary.category(name)}")


@app.command()
def demo(out: Path = typer.Option(Path("runs/demo"), help="folder for the demo's outputs")) -> None:
    """Run the whole pipeline on the embedded defaults (what `make demo` runs).

    Example: gesturelink demo --out runs/demo
    """
    from edge import demo as demo_mod

    raise typer.Exit(demo_mod.run(out))


def _choice(enum_cls, value: str, flag: str):
    try:
        return enum_cls(value)
    except ValueError:
        raise GesturelinkError(f"{flag} {value!r}: choose one of {', '.join(e.value for e in enum_cls)}") from None


def main() -> None:
    try:
        app()
    except GesturelinkError as e:
        typer.echo(f"gesturelink: error: {e}", err=True)
        sys.exit(e.exit_code)
    except KeyboardInterrupt:
        sys.exit(130)


if __name__ == "__main__":
    main()
