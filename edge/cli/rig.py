"""`gesturelink rig ...`: the rig's own measurements (never needed on an edge box): the synthetic hand's calibration
from SHREC'21, its realism report, what the display costs the edge box, and the frames picture in docs/.

    gesturelink rig calibrate --data data/training_set --out edge/synth/stats.json
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Optional

import typer

from edge.cli.common import _write_json, app
from edge.model import DEFAULT_MODEL

log = logging.getLogger(__name__)

rig_app = typer.Typer(no_args_is_help=True, help="The rig's measurements: the synthetic hand's calibration and "
                      "realism, the display's cost, the frames picture (demo, soak, drill, kpi and benchmark are "
                      "commands of their own).")
app.add_typer(rig_app, name="rig")

_DATA = typer.Option(None, "--data", help="the SHREC'21 training folder (default: $GESTURELINK_DATA or ./data)")


@rig_app.command("calibrate")
def calibrate(
    data: Optional[Path] = _DATA,
    out: Optional[Path] = typer.Option(None, "--out", help="where to write the statistics (default: the package's "
                                       "edge/synth/stats.json)"),
) -> None:
    """Measure the synthetic hand's statistics on the real training set and write them (stats.json); the same data
    rewrites the same bytes.

    Example: gesturelink rig calibrate --data data/training_set --out runs/stats.json
    """
    from edge import shrec
    from edge.rig.synth.calibrate import calibrate as measure, dumps
    from edge.synth.stats import STATS_PATH

    path = out or STATS_PATH
    text = dumps(measure(shrec.training_set(data)))
    path.write_text(text)
    log.info("wrote %s (%.1f KB)", path, len(text) / 1024)


@rig_app.command("realism")
def realism(
    data: Optional[Path] = _DATA,
    sequences: int = typer.Option(100, "--sequences", min=1, help="synthetic sequences to generate"),
    seed: int = typer.Option(0, "--seed", help="the synthetic sequences' seed"),
) -> None:
    """Per class, medians of duration, palm speed, finger spread and finger speed, real beside synthetic.

    Example: gesturelink rig realism --data data/training_set --sequences 100 --seed 0
    """
    from edge import shrec
    from edge.rig.synth.realism import class_metrics, real_pairs, report, synthetic_pairs
    from edge.synth.sequence import SynthConfig

    real = class_metrics(real_pairs(shrec.training_set(data)))
    synth = class_metrics(synthetic_pairs(sequences, seed, SynthConfig()))
    typer.echo(report(real, synth))


@rig_app.command("display-cost")
def display_cost(
    seconds: float = typer.Option(30.0, "--seconds", min=1, help="measured wall time per run, s"),
    repeats: int = typer.Option(2, "--repeats", min=1, help="runs with and without the hand stream, alternating"),
    model: Path = typer.Option(DEFAULT_MODEL, "--model", help="the model the runtime loads"),
    json_out: Optional[Path] = typer.Option(None, "--json", help="also write the figures here"),
) -> None:
    """What the display costs the edge box: the runtime's CPU with and without its hand stream, and the stream's
    bytes (real runtime processes on loopback).

    Example: gesturelink rig display-cost --seconds 30 --repeats 3
    """
    from edge.rig import display_cost

    result = display_cost.measure(seconds, repeats, model)
    for line in display_cost.lines(result):
        typer.echo(line)
    _write_json(json_out, result)


@rig_app.command("frames-picture")
def frames_picture(
    out: Path = typer.Argument(Path("docs/frames.png"), help="the PNG to draw"),
) -> None:
    """LeapC's frame in each tracking mode and the training frame, drawn from edge.frames' own matrices.

    Example: gesturelink rig frames-picture docs/frames.png
    """
    from edge.sensor.picture import draw  # pillow: the plots extra

    typer.echo(str(draw(out)))
