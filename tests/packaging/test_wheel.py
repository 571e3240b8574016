"""`pip install gesturelink` on an edge box: the wheel, in a fresh venv without extras, runs the shipped model.

The venv is made by tests.packaging.edge_venv (the wheel from the tracked files; its core dependencies linked, not
downloaded). Every command runs from a folder outside the checkout, so only the installed package can answer.
"""

from __future__ import annotations

import json
import os
import subprocess

import pytest

from edge.model import file_sha256
from tests.edge.netutil import endpoint

from . import edge_venv


@pytest.fixture(scope="module")
def edge_box(tmp_path_factory):
    folder = tmp_path_factory.mktemp("edge-box")
    python, _ = edge_venv.make(folder)
    work = folder / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}

    def gesturelink(*args, timeout=120):
        return subprocess.run([str(python.parent / "gesturelink"), *map(str, args)], cwd=work, env=env,
                              capture_output=True, text=True, timeout=timeout)

    return python, work, gesturelink


def test_the_package_comes_from_the_venv_with_its_models(edge_box):
    python, work, gl = edge_box
    where = subprocess.run([str(python), "-c", "import edge.model as m; print(m.__file__); print(m.DEFAULT_MODEL)"],
                           cwd=work, capture_output=True, text=True, check=True).stdout.split()
    assert all(str(python.parent.parent) in w for w in where), where
    assert file_sha256(where[1]) == file_sha256(edge_venv.ROOT / "models" / "gesture.int8.onnx")
    assert gl("--version").stdout.strip().startswith("gesturelink 0.1.0")


def test_replay_with_the_shipped_model(edge_box):
    _, work, gl = edge_box
    rec = gl("record", "--source", "synthetic", "--seed", "3", "--speed", "0", "--duration", "12", "--out", "s.jsonl")
    assert rec.returncode == 0, rec.stderr
    run = gl("run", "--source", "replay", "--input", "s.jsonl", "--speed", "0", "--cell", "c1", "--station", "s1",
             "-l", endpoint(), "--json", "run.json")
    assert run.returncode == 0, run.stderr
    summary = json.loads((work / "run.json").read_text())
    assert summary["model_sha256"] == file_sha256(edge_venv.ROOT / "models" / "gesture.int8.onnx")
    assert summary["counters"]["windows"] > 50 and summary["counters"]["events"] >= 1


def test_benchmark_detect_and_score(edge_box):
    _, work, gl = edge_box
    bench = gl("benchmark", "--windows", "50", "--frames", "200", "--idle-calls", "20", "--live-seconds", "1",
               "--out", "b.json")
    assert bench.returncode == 0, bench.stderr
    figures = json.loads((work / "b.json").read_text())
    shipped = sorted(p.name for p in (edge_venv.ROOT / "models").glob("gesture*.onnx"))
    assert figures["models"] == shipped and {r["model"] for r in figures["rows"]} == set(shipped)
    assert all("error" not in r for r in figures["rows"]) and not any(r["engine"] == "torch" for r in figures["rows"])
    assert len(figures["live loops"]) == 4  # the default window model and the stream model, scores off and on
    assert [e["model"] for e in figures["end_to_end"]] == ["gesture.int8.onnx", "gesture.stream.int8.onnx"]
    assert all("pybullet" in e["skipped"] for e in figures["end_to_end"]) and figures["end_to_end"]  # no cell extra
    assert gl("synth", "--out", "syn", "--sequences", "2", "--seed", "0").returncode == 0
    det = gl("detect", "syn", "--out", "sub.txt")
    assert det.returncode == 0, det.stderr
    score = gl("score", "sub.txt", "syn/annotations.txt", "--json", "score.json")
    assert score.returncode == 0, score.stderr
    assert 0.0 <= json.loads((work / "score.json").read_text())["detection_rate"] <= 1.0


def test_sensor_check_needs_no_simulator(edge_box):
    _, work, gl = edge_box
    check = gl("sensor", "check", "--source", "synthetic", "--speed", "0", "--duration", "10", "--json", "check.json")
    assert check.returncode == 0, check.stdout + check.stderr  # the reference's own hand passes
    assert (work / "check.json").is_file()


@pytest.mark.parametrize("args, extra", [
    (["cell", "demo"], "cell"),
    (["controller", "--cell", "c1", "--cobot", "arm1", "-l", "tcp/127.0.0.1:0"], "cell"),
    (["kpi"], "cell"),
    (["display", "--cell", "c1"], "display"),
    (["synth", "--preview", "p.png"], "plots"),
    (["train"], "train"),
])
def test_a_missing_extra_is_a_one_line_hint(edge_box, args, extra):
    _, _, gl = edge_box
    proc = gl(*args)
    assert proc.returncode == 2, proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert "Traceback" not in proc.stderr
    assert f"pip install 'gesturelink[{extra}]'" in last, proc.stderr
