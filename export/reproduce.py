"""`make train`: everything from the SHREC'21 folder to models/*.onnx and the model card.

Two cross-validation runs (validation = id % 4 == 0 and == 1) choose the epoch and learn alpha(C) and the decoder
settings on data their models never saw; a third run on all 108 sequences, with the same recipe, is what ships.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
from pathlib import Path

from edge import shrec
from export import robustness
from export.ship import ship
from export.train import TrainConfig, train

log = logging.getLogger("export.reproduce")


def _train_quiet(cfg: TrainConfig) -> None:
    logging.basicConfig(level=logging.INFO, format=f"%(asctime)s fold{cfg.fold}: %(message)s", datefmt="%H:%M:%S")
    train(cfg)


SYNTH_SEED = 3000  # the augmentation hands' seed; the synthetic check uses 2027 and 1000, never this one
SYNTH_SEQUENCES = 54  # a third of the training data: enough variety without drowning the real hands


def synthetic_augmentation(runs: Path) -> Path:
    from edge.synth.dataset import write_dataset

    folder = runs / "synth-augment"
    write_dataset(folder, sequences=SYNTH_SEQUENCES, seed=SYNTH_SEED, force=True)
    return folder


def reproduce(data: Path, out: Path, runs: Path, epochs: int = 16) -> dict:
    data = shrec.training_set(data)  # a missing or wrong folder is one line now, not a traceback in a worker
    # The two CV runs train side by side, one thread each: on 2 cores that beats two threads one after the other,
    # and it does not collapse when something else takes a core (two-thread torch stalls at its barriers).
    extra = str(synthetic_augmentation(runs))
    cv = [TrainConfig(data=str(data), out=str(runs / f"fold{k}"), fold=k, epochs=epochs, threads=1, extra_data=extra)
          for k in (0, 1)]
    log.info("training cross-validation runs %s side by side", [c.out for c in cv])
    with mp.get_context("spawn").Pool(2) as pool:
        pool.map(_train_quiet, cv)
    cv_runs = [Path(c.out) for c in cv]
    final = runs / "all"
    log.info("training the shipped model on every sequence -> %s", final)
    # one thread, as the shipped run was trained: the same arithmetic order, the same weights
    train(TrainConfig(data=str(data), out=str(final), fold=-1, epochs=epochs, threads=1, extra_data=extra))
    summary = ship(data, cv_runs, final, out, runs / "pipeline.json")
    # the card's robustness table: the same CV runs under a real rig's perturbations (about 5 minutes)
    robustness.measure(data, cv_runs, out / "gesture.stream.int8.onnx", runs / "robustness.json", out / "README.md",
                       label="the stream models")
    return summary
