"""The benchmark: `gesturelink benchmark` runs edge.rig.bench (torch's rows, where torch imports, in export's own
processes).

    gesturelink benchmark --quick --out runs/benchmark-quick.json
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from edge.cli.common import _progress, app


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
