"""Figure 1 of the synthetic check end to end (real generator, real ONNX Runtime, real scorer) on the tiny model and
two sequences; the training figure is too slow for the suite and is left to `python -m export.synthetic_check`."""

import json

from edge import shrec
from export import synthetic_check as sc


def test_figure_one_writes_a_report_the_scorer_agrees_with(tiny, tmp_path, capsys):
    _, model, _ = tiny
    out = tmp_path / "report.json"
    args = ["--model", model, "--detect-sequences", 2, "--detect-seed", 5, "--skip-train",
            "--work", tmp_path / "work", "--out", out]  # fmt: skip
    assert sc.main([str(a) for a in args]) == 0
    doc = json.loads(out.read_text())
    det = doc["detection"]
    truth = shrec.read_annotations(tmp_path / "work" / "detect" / "annotations.txt")
    assert det["data"]["seed"] == 5 and det["data"]["sequences"] == 2 and doc["realism"] is None
    assert det["score"]["gestures"] == truth.num_gestures == det["data"]["gestures"]
    assert det["model_id"] == "tiny-test" and len(det["score"]["per_class"]) == 17
    assert det["meets"]["detection_rate"] == (det["score"]["detection_rate"] >= sc.TARGET_DETECTION)
    printed = capsys.readouterr().out
    assert "Figure 1: tiny-test" in printed and "seed 5" in printed and "detection rate" in printed


def test_a_missing_model_is_one_line_before_anything_is_generated(tmp_path, capsys):
    args = ["--model", str(tmp_path / "none.onnx"), "--skip-train", "--work", str(tmp_path / "w")]
    assert sc.main(args + ["--out", str(tmp_path / "r.json")]) == 2
    assert "none.onnx: model file not found" in capsys.readouterr().err
    assert not (tmp_path / "w" / "detect").exists() and not (tmp_path / "r.json").exists()


def test_a_reference_run_on_another_split_is_left_out(tmp_path):
    best = {"epoch": 3, "det": 0.9, "fp": 0.1, "jaccard": 0.8, "window_acc": 0.95}
    path = tmp_path / "train.json"
    for fold, expected in ((0, best), (1, None)):
        cfg = {"data": str(tmp_path), "val_data": "", "folds": 4, "fold": fold, "epochs": 16}
        path.write_text(json.dumps({"config": cfg, "best": best}))
        ref = sc.reference_run(path, tmp_path)
        assert (ref and ref["best"]) == expected
    assert sc.reference_run(tmp_path / "absent.json", tmp_path) is None
