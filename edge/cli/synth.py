"""Synthetic hands: `gesturelink synth` writes SHREC'21-format data sets and the realism picture.

    gesturelink synth --out runs/synth --sequences 200 --seed 0
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from edge.errors import GesturelinkError
from edge.cli.common import _progress, app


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
    from edge.synth import dataset
    from edge.synth.sequence import SynthConfig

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
