"""Training: `gesturelink train` hands its job to export (torch, the train extra) in a process of its own, so edge
never imports export: export.reproduce reads the job (one JSON object) and says a bad input in one line.

    gesturelink train --data data/training_set --out models
"""

from __future__ import annotations

import importlib.util
import json
import logging
import subprocess
import sys
from pathlib import Path

import typer

from edge.cli.common import app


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
    if importlib.util.find_spec("torch") is None:  # main() turns this into the train extra's one-line hint
        raise ModuleNotFoundError("No module named 'torch'", name="torch")
    job = json.dumps({"data": str(data), "out": str(out), "runs": str(runs), "epochs": epochs,
                      "log_level": logging.getLogger().getEffectiveLevel()})
    rc = subprocess.call([sys.executable, "-m", "export.reproduce", job])
    if rc:
        raise typer.Exit(rc)
