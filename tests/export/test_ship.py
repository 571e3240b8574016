"""Shipping on two tiny cross-validation runs: both models and the card are written, and no exported file says
where it was built (torch's node stack traces and source paths are stripped by the export itself)."""

import dataclasses
import json
from pathlib import Path

import onnx

from edge.model import OnnxModel
from edge.synth.dataset import write_dataset
from export.card import _training_line
from export.ship import _first_stage, ship
from export.train import train

from .test_shipped_models import ABSOLUTE
from .test_train import _cfg


def test_ship_writes_stripped_models_and_the_card(tmp_path):
    data = tmp_path / "set"
    write_dataset(data, sequences=4, seed=11)
    runs = []
    for fold in (0, 1):
        cfg = dataclasses.replace(_cfg(data, tmp_path / f"fold{fold}"), fold=fold)
        train(cfg)
        runs.append(Path(cfg.out))
    out = tmp_path / "models"
    ship(data, runs, None, out, tmp_path / "runs" / "pipeline.json", splits=tmp_path / "splits")
    assert (out / "README.md").read_text().startswith("# gesturelink gesture recognizer: model card")  # the default's card first
    assert sorted(p.name for p in (tmp_path / "splits").iterdir()) == ["fold0-val", "fold1-val"]
    for name in ("gesture.stream.onnx", "gesture.stream.int8.onnx"):
        m = onnx.load(str(out / name))
        assert not any(n.metadata_props or n.doc_string for n in m.graph.node)
        assert not ABSOLUTE.search((out / name).read_bytes()), name
        contract = OnnxModel(out / name).contract
        assert contract.window == 20 and contract.kind == "stream" and contract.stride == 1  # the contract kept
        rows = contract.training["validation"]  # the validation figures travel with the file, both kinds
        assert {(r["model"], r["quantization"], r["fold"]) for r in rows} >= {("stream", "int8", 0), ("window", "fp32", 1)}
    assert not (out / "gesture.int8.onnx").exists()  # the default stays the first release's
    card = (out / "README.md").read_text()
    assert "| stream | 1 | int8 | 0 |" in card and "| window | 5 | fp32 | 1 |" in card


def test_a_fine_tuned_run_is_described_in_two_stages_from_its_own_settings(tmp_path):
    """The card's training line reads both stages from the runs' configs (export.ship._first_stage), down to the
    hard negatives' reach: 25 frames is 0.5 s, not the default's 2 s."""
    first = tmp_path / "first"
    first.mkdir()
    (first / "train.json").write_text(json.dumps({"config": {"epochs": 16, "augment": {"yaw_deg": 35.0}}}))
    second = {"init": str(first), "epochs": 6, "lr": 3e-4, "hard_negatives": 0.5, "hard_negative_frames": 25,
              "augment": {"yaw_deg": 40.0}, "extra_data": "synth"}
    assert _first_stage({"init": ""}) is None
    line = _training_line({"epochs": 6, "augment": second["augment"], "rule": {"cover": 0.7},
                           "fine_tuned_from": _first_stage(second)})
    assert line.startswith("Training, in two stages (export/reproduce.py): 16 epochs from scratch")
    assert "then 6 epochs from those weights at learning rate 0.0003" in line
    assert "50 % of the no-gesture windows from the 0.5 s around gestures" in line
    assert '`{"yaw_deg": 35.0}`' in line and '`{"yaw_deg": 40.0}`' in line
