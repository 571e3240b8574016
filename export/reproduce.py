"""`make train`: everything from the SHREC'21 folder to models/*.onnx and the model card.

Two cross-validation runs (validation = id % 4 == 0 and == 1) choose the epoch and learn alpha(C) and the decoder
settings on data their models never saw; a third run on all 108 sequences, with the same recipe, is what ships.
Each of the three is trained in two stages: 16 epochs from scratch, then `FINE_TUNE` epochs from those weights with
hard negatives (half the no-gesture windows from the 2 s around gestures), twice the synthetic sequences and wider
rotations: the stage that cut the false gestures around GRAB and EXPAND.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
from dataclasses import replace
from pathlib import Path

from edge import shrec
from export import robustness
from export.ship import ship
from export.dataset import AugmentConfig
from export.train import TrainConfig, train

log = logging.getLogger("export.reproduce")


def _train_quiet(cfg: TrainConfig) -> None:
    logging.basicConfig(level=logging.INFO, format=f"%(asctime)s fold{cfg.fold}: %(message)s", datefmt="%H:%M:%S")
    train(cfg)


SYNTH_SEED = 3000  # the augmentation hands' seed; the synthetic check uses 2027 and 1000, never this one
SYNTH_SEQUENCES = 54  # a third of the training data: enough variety without drowning the real hands
FINE_TUNE = 6  # epochs of the second stage
FINE_SYNTH_SEQUENCES = 108  # the second stage's synthetic sequences (the first 54 are the first stage's)


def synthetic_augmentation(runs: Path, sequences: int = SYNTH_SEQUENCES, name: str = "synth-augment") -> Path:
    from edge.synth.dataset import write_dataset

    folder = runs / name
    write_dataset(folder, sequences=sequences, seed=SYNTH_SEED, force=True)
    return folder


def fine_tune_config(first: TrainConfig, out: Path, extra: Path) -> TrainConfig:
    """The second stage of `first`'s run: from its weights, at a lower rate, with hard negatives, more synthetic
    hands and wider rotations, validated (and its epoch chosen) as the first stage was."""
    return replace(first, out=str(out), init=first.out, epochs=FINE_TUNE, lr=3e-4, eval_every=1, hard_negatives=0.5,
                   extra_data=str(extra), augment=AugmentConfig(yaw_deg=40.0, tilt_deg=30.0))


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
    final = TrainConfig(data=str(data), out=str(runs / "all"), fold=-1, epochs=epochs, threads=1, extra_data=extra)
    log.info("training the shipped model on every sequence -> %s", final.out)
    # one thread, as the shipped run was trained: the same arithmetic order, the same weights
    train(final)
    more = synthetic_augmentation(runs, FINE_SYNTH_SEQUENCES, "synth-augment-fine")
    fine = [fine_tune_config(c, runs / "fine" / Path(c.out).name, more) for c in cv + [final]]
    log.info("fine-tuning %s side by side", [c.out for c in fine])
    with mp.get_context("spawn").Pool(len(fine)) as pool:
        pool.map(_train_quiet, fine)
    cv_runs, final = [Path(c.out) for c in fine[:-1]], Path(fine[-1].out)
    summary = ship(data, cv_runs, final, out, runs / "pipeline.json")
    # the card's robustness table: the same CV runs under a real rig's perturbations (about 5 minutes)
    robustness.measure(data, cv_runs, out / "gesture.stream.int8.onnx", runs / "robustness.json", out / "README.md",
                       label="the stream models")
    return summary


if __name__ == "__main__":  # `gesturelink train` (edge.cli.train) starts it: its job as one JSON object
    import json
    import sys

    from edge.cli import _setup_logging
    from edge.errors import GesturelinkError

    _setup_logging()
    job = json.loads(sys.argv[1])
    logging.getLogger().setLevel(job.get("log_level", logging.INFO))  # the command's --log-level, -q or -v
    try:
        reproduce(Path(job["data"]), Path(job["out"]), Path(job["runs"]), job["epochs"])
    except GesturelinkError as e:  # one line, as the CLI says a user error
        print(f"gesturelink: error: {e}", file=sys.stderr)
        sys.exit(e.exit_code)
