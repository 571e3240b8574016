"""Recognition offline and its figures: score, layout, detect, train, benchmark, synth.

    gesturelink score runs/synth.txt runs/synth/annotations.txt --plot runs/score.png
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from edge.errors import GesturelinkError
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


@app.command()
def train(
    data: Path = typer.Option(Path("data/training_set"), help="the unpacked SHREC'21 training folder"),
    out: Path = typer.Option(Path("models"), help="where the shipped models and the model card go"),
    runs: Path = typer.Option(Path("runs"), help="where training runs and reports go"),
    epochs: int = typer.Option(16, help="epochs per training run"),
) -> None:
    """Reproduce the shipped model: two cross-validation runs, one run on all 108 sequences, then thresholds,
    decoder settings, ONNX export, int8 quantization, parity checks and the model card (needs the `train` extra).

    Example: gesturelink train --data data/training_set --out models
    """
    from export.reproduce import reproduce  # torch: the train extra (main() names it when it is missing)

    reproduce(data, out, runs, epochs)


@app.command()
def benchmark(
    out: Path = typer.Option(Path("runs/benchmark.json"), "--out", help="the figures (JSON); the Markdown table "
                             "(.md) and the pictures (.png, -hist.png, -e2e.png) go beside it"),
    quick: bool = typer.Option(False, "--quick", help="under a minute: 200 calls per variant, 500 frames, 30 "
                               "calls after idle, 2 s live loops and one CROSS/OK pair end to end per model kind, "
                               "torch on 1 thread"),
    model: Optional[list[Path]] = typer.Option(None, "--model", help="ONNX model(s) to measure (default: every "
                                               "shipped models/gesture*.onnx); the live loop and end to end run "
                                               "the default model and the int8 file of each other kind (one "
                                               "file: that one)"),
    windows: Optional[int] = typer.Option(None, "--windows", min=10, help="timed calls per variant (2000)"),
    frames: Optional[int] = typer.Option(None, "--frames", min=0, help="frames pushed through the recognizer "
                                         "per model (5000)"),
    idle_calls: Optional[int] = typer.Option(None, "--idle-calls", min=0, help="calls per model timed each after "
                                             "one model frame asleep, as in the live loop (200; 0: skip)"),
    live: Optional[float] = typer.Option(None, "--live-seconds", min=0, help="s of the paced 120 fps live loop "
                                         "per model kind (10; 0: skip)"),
    e2e_pairs: Optional[int] = typer.Option(None, "--e2e-pairs", min=0, max=50, help="CROSS/OK pairs performed end "
                                            "to end through the router, controller and runtime processes (4; 0: "
                                            "skip)"),
) -> None:
    """The shipped models side by side with what a user would pick instead, one run: per call (torch eager where
    torch imports, ORT fp32 and int8 on 1 and 2 threads), the recognizer per frame, the published method and this
    box's arithmetic limit, the live loop, end to end over a loopback router, and the validation figures.

    Example: gesturelink benchmark --quick --out runs/benchmark-quick.json
    """
    from edge.rig.bench.run import BenchConfig, run, steps

    given = {"out": out, "models": model, "calls": windows, "frames": frames, "idle_calls": idle_calls,
             "live_s": live, "e2e_pairs": e2e_pairs}
    given = {k: v for k, v in given.items() if v is not None}
    cfg = BenchConfig.quick(**given) if quick else BenchConfig(**given)
    with _progress(steps(cfg)) as step:
        figures = run(cfg, progress=step)
    from edge.rig.bench.report import markdown

    typer.echo(markdown(figures))
    typer.echo("\nwritten: " + ", ".join(figures["written"].values()))
    if figures["failures"]:  # written all the same: what failed is in the figures, and said here
        typer.echo("FAILED: " + "; ".join(figures["failures"]), err=True)
        raise typer.Exit(1)


@app.command()
def synth(
    out: Optional[Path] = typer.Option(None, "--out", help="write a SHREC'21-format folder here"),
    sequences: int = typer.Option(20, "--sequences", help="how many sequences to write (ids 1..N)"),
    seed: int = typer.Option(0, "--seed", help="fixes every frame: the same seed writes the same bytes"),
    preview: Optional[Path] = typer.Option(None, "--preview", help="draw real vs synthetic, per class, to this PNG"),
    data: Optional[Path] = typer.Option(None, "--data", help="SHREC'21 training folder for --preview "
                                        "(default: $GESTURELINK_DATA or ./data)"),  # fmt: skip
    config: Optional[Path] = typer.Option(None, "--config", help="TOML file whose synth table is a SynthConfig"),
    force: bool = typer.Option(False, "--force", help="replace the sequences already in --out"),
) -> None:
    """Synthetic Leap hands performing the 17 gestures, as SHREC'21 files (and a realism picture).

    Example: gesturelink synth --out runs/synth --sequences 200 --seed 0
    Example: gesturelink synth --preview docs/synth-preview.png --data data/training_set
    """
    from edge.config import load
    from edge.synth import SynthConfig, dataset

    if out is None and preview is None:
        raise GesturelinkError("synth: give --out DIR (a data set) or --preview OUT.png (a picture), or both")
    if preview is not None and preview.suffix.lower() != ".png":
        raise GesturelinkError(f"--preview {preview}: the picture is a PNG; name it *.png")
    cfg = load(SynthConfig, config, section="synth")
    if out is not None:
        with _progress(max(sequences, 1)) as step:
            summary = dataset.write_dataset(out, sequences, seed, cfg, force=force, progress=step)
        typer.echo(str(summary))
    if preview is not None:
        from edge.synth import preview as preview_mod  # pillow: the plots extra

        typer.echo(f"wrote {preview_mod.preview(preview, data, seed, cfg)}")

