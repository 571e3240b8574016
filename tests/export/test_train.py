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
