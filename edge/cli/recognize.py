"""Recognition offline and its figures: score, layout, detect.

    gesturelink score runs/synth.txt runs/synth/annotations.txt --plot runs/score.png
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from edge.model import DEFAULT_MODEL
from edge.cli.common import _choice, _progress, _write_json, app


@app.command()
def score(
    submission: Path = typer.Argument(..., help="submission file (official SHREC'21 format)"),
    annotations: Path = typer.Argument(..., help="ground-truth annotation file"),
    json_out: Optional[Path] = typer.Option(None, "--json", help="also write the full report as JSON here"),
    delays: Optional[Path] = typer.Option(None, "--delays", help="reporting frame per gesture (from `detect`)"),
    only_submitted: bool = typer.Option(False, help="score only the sequences the submission names"),
    defects: str = typer.Option("repair", help="annotation intervals ending before they start: repair (when "
                                "plausible, else kept as written, as the official script scores them)|drop|error"),
    plot: Optional[Path] = typer.Option(None, "--plot", help="also draw the confusion matrix and per-class bars "
                                        "to this PNG"),
) -> None:
    """Score a submission by the official SHREC'21 protocol (and SHREC'22's delay, given --delays).

    Example: gesturelink score runs/synth.txt runs/synth/annotations.txt --plot runs/score.png
    """
    from edge import scoring, shrec

    policy = _choice(shrec.DefectPolicy, defects, "--defects")
    # a repair must end inside its sequence: the sequences beside the annotations (a SHREC'21 folder) say how long
    lengths = shrec.SequenceLengths(annotations.parent) if (annotations.parent / "sequences").is_dir() else None
    truth = shrec.read_annotations(annotations, policy, lengths)
    sub = shrec.read_submission(submission)
    reported, rate = scoring.read_delays(delays) if delays else (None, shrec.FRAME_RATE_HZ)
    report = scoring.score(sub, truth, reported, frame_rate_hz=rate, only_submitted=only_submitted)
    typer.echo(scoring.format_report(report))
    _write_json(json_out, report.to_json())
    if plot is not None:
        from edge import plots  # pillow: the plots extra

        typer.echo(f"drawn to {plots.score_plot(report.to_json(), plot)}")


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
def detect(
    folder: Path = typer.Argument(..., help="a SHREC'21-format folder (FOLDER/sequences/<id>.txt)"),
    out: Path = typer.Option(..., "--out", help="submission file to write (official format)"),
    model: Path = typer.Option(DEFAULT_MODEL, "--model", help="ONNX model (its metadata says everything else)"),
    delays: Optional[Path] = typer.Option(None, "--delays", help="also write each gesture's reporting frame (JSON)"),
    threads: int = typer.Option(1, help="ONNX Runtime intra-op threads"),
) -> None:
    """Run the shipped pipeline over every sequence of a folder, frame by frame, and write a submission.

    Example: gesturelink detect data/training_set --out runs/sub.txt --delays runs/delays.json
    """
    from edge.detect import detect_folder, glitch_summary
    from edge.model import OrtConfig

    from edge import shrec

    with _progress(len(shrec.sequence_files(folder))) as step:
        done = detect_folder(folder, model, out, delays, OrtConfig(intra_op_threads=threads), progress=step)
    dropped = glitch_summary(done)
    typer.echo(f"{sum(map(len, done.found.values()))} gestures in {len(done.found)} sequences -> {out}"
               + (f"; {dropped}" if dropped else ""))
