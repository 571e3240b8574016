"""`make train`: everything from the SHREC'21 folder to models/*.onnx and the model card.

Two cross-validation runs (validation = id % 4 == 0 and == 1) choose the epoch and learn alpha(C) and the decoder
settings on data their models never saw; a third run on all 108 sequences, with the same recipe, is what ships.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from export import card
from export.train import TrainConfig, train

log = logging.getLogger("export.reproduce")


def reproduce(data: Path, out: Path, runs: Path, epochs: int = 16) -> dict:
    cv_runs = []
    for fold in (0, 1):
        run = runs / f"fold{fold}"
        log.info("training cross-validation run %d -> %s", fold, run)
        train(TrainConfig(data=str(data), out=str(run), fold=fold, epochs=epochs))
        cv_runs.append(run)
    final = runs / "all"
    log.info("training the shipped model on every sequence -> %s", final)
    train(TrainConfig(data=str(data), out=str(final), fold=-1, epochs=epochs))
    args = argparse.Namespace(data=str(data), cv=cv_runs, final=final, out=out, report=runs / "pipeline.json")
    return card.build_and_write(args)
