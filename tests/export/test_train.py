"""The trainer end to end on a small folder made here: it runs, selects by event-level metrics, and is deterministic
(the same seed gives the same weights, which is what lets `make train` reproduce the shipped model)."""

import json

import torch

from edge.synth.dataset import write_dataset
from export.model import ModelConfig
from export.train import TrainConfig, train

TINY = ModelConfig(window=20, gcn_channels=(8, 8), d_model=16, heads=4, layers=1, ffn=32)


def _cfg(data, out):
    return TrainConfig(data=str(data), out=str(out), folds=2, fold=0, epochs=2, eval_every=1, class_cap=6,
                       no_gesture_windows=24, eval_stride=10, threads=1, model=TINY)


def test_training_is_deterministic_and_selects_on_event_metrics(tmp_path):
    write_dataset(tmp_path / "set", sequences=4, seed=11)
    a = train(_cfg(tmp_path / "set", tmp_path / "a"))
    b = train(_cfg(tmp_path / "set", tmp_path / "b"))
    assert a["val_ids"] == [2, 4] and a["train_ids"] == [1, 3]  # whole sequences, id % 2 == 0 validates
    assert {"det", "fp", "jaccard"} <= set(a["best"]) and a["best"]["select"] == a["best"]["jaccard"]
    wa, wb = torch.load(tmp_path / "a" / "model.pt"), torch.load(tmp_path / "b" / "model.pt")
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert json.loads((tmp_path / "a" / "history.json").read_text()) == a["history"]  # written each epoch
    assert [r["loss"] for r in a["history"]] == [r["loss"] for r in b["history"]]


def test_hard_negatives_come_from_around_the_gestures(tmp_path):
    import numpy as np

    from edge import vocabulary
    from export import dataset
    from export.train import epoch_windows, near_gesture

    write_dataset(tmp_path / "set", sequences=3, seed=12)
    seqs = dataset.load(tmp_path / "set")
    none = vocabulary.NO_GESTURE_INDEX

    def near_share(hard: float) -> float:
        cfg = TrainConfig(no_gesture_windows=60, class_cap=5, hard_negatives=hard, hard_negative_frames=25,
                          augment=dataset.AugmentConfig(yaw_deg=0, tilt_deg=0, speed=(1, 1), noise_m=0, scale=(1, 1)))
        _, rows = epoch_windows(seqs, cfg, np.random.default_rng(0))
        neg = rows[rows[:, 2] == none]
        assert len(neg) == 60 and rows.shape[1] == 3  # the share changes which windows, not how many
        by_seq = {i: s.intervals for i, s in enumerate(seqs)}
        return float(np.mean([near_gesture(by_seq[s], np.array([e]), 25)[0] for s, e, _ in neg]))

    assert near_share(1.0) == 1.0 and near_share(0.0) < 0.9
    ends = np.array([10, 74, 75, 130, 155, 156])
    iv = [type(seqs[0].intervals[0])(100, 130, "ONE")]
    assert near_gesture(iv, ends, 25).tolist() == [0, 0, 1, 1, 1, 0]


def test_fine_tuning_starts_from_a_run_and_refuses_another_architecture(tmp_path):
    import pytest

    from edge.errors import InputError

    write_dataset(tmp_path / "set", sequences=4, seed=11)
    train(_cfg(tmp_path / "set", tmp_path / "a"))
    cfg = _cfg(tmp_path / "set", tmp_path / "b")
    cfg.init, cfg.epochs, cfg.lr = str(tmp_path / "a"), 1, 0.0  # lr 0: the weights stay the starting ones
    train(cfg)
    wa, wb = torch.load(tmp_path / "a" / "model.pt"), torch.load(tmp_path / "b" / "model.pt")
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    other = _cfg(tmp_path / "set", tmp_path / "c")
    other.init, other.model = str(tmp_path / "a"), ModelConfig(window=20, gcn_channels=(8, 8), d_model=24, heads=4,
                                                               layers=1, ffn=32)
    with pytest.raises(InputError, match=r"model.pt: init: not this architecture's checkpoint"):
        train(other)
    other.init = str(tmp_path / "missing")
    with pytest.raises(InputError, match=r"missing/model.pt: init: cannot read"):
        train(other)


def test_the_second_stage_starts_from_the_first(tmp_path):
    from pathlib import Path

    from export.reproduce import FINE_TUNE, fine_tune_config

    first = TrainConfig(data="d", out="runs/fold0", fold=0, epochs=16, threads=1, extra_data="synth54")
    fine = fine_tune_config(first, Path("runs/fine/fold0"), Path("synth108"))
    assert (fine.init, fine.out, fine.fold, fine.data, fine.threads, fine.extra_data) == (
        "runs/fold0", "runs/fine/fold0", 0, "d", 1, "synth108")
    assert fine.epochs == FINE_TUNE and fine.lr < first.lr and fine.hard_negatives == 0.5 > first.hard_negatives
    assert fine.augment.yaw_deg > first.augment.yaw_deg and fine.augment.tilt_deg > first.augment.tilt_deg
