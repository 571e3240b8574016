"""`gesturelink benchmark --quick` as a user runs it: every row of the table is there, measured by the real parts
(ONNX Runtime in its own processes, the router, controller and runtime processes end to end). Timings are never
asserted on: they vary with the box and its load."""

from __future__ import annotations

import copy
import importlib.util
import json
import subprocess
import sys

import pytest

from edge.rig.bench import report
from edge.rig.bench.run import shipped_models


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "benchmark.json"
    r = subprocess.run([sys.executable, "-m", "edge.cli", "benchmark", "--quick", "--windows", "50", "--frames",
                        "200", "--idle-calls", "20", "--live-seconds", "1", "--out", str(out)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return out, r.stdout, json.loads(out.read_text())


def test_quick_has_every_row(quick):
    out, printed, fig = quick
    names = [p.name for p in shipped_models()]
    assert fig["models"] == names
    for name in names:  # ORT on 1 and 2 threads, per model, each measured as its contract's kind runs it
        rows = [r for r in fig["rows"] if r["model"] == name and r["engine"] == "ort"]
        assert sorted(r["threads"] for r in rows) == [1, 2] and all("error" not in r for r in rows)
        assert all(r["p50"] <= r["p95"] <= r["p99"] and r["peak_rss_mb"] > 0 and r["load_ms"] > 0 for r in rows)
        assert rows[0]["recognizer"]["per_frame"]["n"] == 200
        assert rows[0]["after_idle"]["n"] == 20 and rows[0]["after_idle"]["idle_ms"] == 20.0 and "after_idle" not in rows[1]
        assert f"{rows[0]['name']}, each call after 20 ms asleep" in printed
        assert fig["limit"]["models"][name]["macs"] > 1e6  # counted from the graph
        assert f"{name}: ORT" in printed
    if importlib.util.find_spec("torch"):
        assert any(r["engine"] == "torch" and "error" not in r for r in fig["rows"])
        assert "torch eager fp32, 1 thread" in printed
    assert fig["limit"]["matmul"]["gflops_best"] > 0
    ref = fig["limit"]["idle_reference"]
    assert ref["back_to_back"]["n"] == ref["after_idle"]["n"] == 20 and "*this machine waking:" in printed
    kinds = {"gesture.int8.onnx": ("window", 5), "gesture.stream.int8.onnx": ("stream", 1)}
    loops = [(live["model"]["path"].rsplit("/", 1)[-1], live["scores_published"]) for live in fig["live loops"]]
    assert loops == [(name, scores) for name in kinds for scores in (False, True)]  # the default first
    for live in fig["live loops"]:
        name = live["model"]["path"].rsplit("/", 1)[-1]
        assert live["model"]["stride"] == kinds[name][1] and live["counters"]["windows"] > 0
        assert f"| {name}: inference inside the live loop (120 fps paced replay, one core) |" in printed
        assert f"| {name}: inference inside the live loop (120 fps paced replay, one core, scores published) |" in printed
        assert f"Live loop ({name}," in printed
    for line in ("published method (Caputo et al., SHREC'21): quoted, not measured", "| window | 89 |",
                 "*limit for", "inference inside the live loop"):
        assert line in printed
    assert (out.with_suffix(".md")).read_text().strip() == printed.split("\nwritten: ")[0].strip()
    for suffix in ("", "-hist", "-e2e", "-e2e-gesture.stream.int8"):
        assert out.with_name(f"benchmark{suffix}.png").stat().st_size > 1000


def test_quick_end_to_end_times_each_gesture_through_the_processes(quick):
    _, printed, fig = quick
    assert [e["model"].split(" ")[0] for e in fig["end_to_end"]] == ["gesture.int8.onnx", "gesture.stream.int8.onnx"]
    for e in fig["end_to_end"]:
        _check_end_to_end(e)
        assert f"End to end over a loopback router ({e['model']};" in printed
    assert "the decoder's estimated onset to the frame it reported at" in printed


def _check_end_to_end(e):
    assert e["performed"] == ["CROSS", "OK"] and e["bus"] == {"gaps": 0, "duplicates": 0}
    assert e["recognised"] >= 1 and all(s.startswith("stopped by SIGINT") or s.startswith("had exited with status 0")
                                        for s in e["processes"].values())
    for ev in e["events"]:  # each measured point comes after the frame that completed the gesture, in order
        assert 0 < ev["published_ms"] <= ev["at_subscriber_ms"]
        if ev["command"] is not None:
            assert ev["published_ms"] <= ev["command_issued_ms"] <= ev["command_at_subscriber_ms"]
        assert ev["algorithmic_ms"] > 0


def test_validation_figures_print_beside_speed(quick):
    _, printed, fig = quick
    for name, val in fig["validation"].items():
        if not val:
            assert f"no validation figures in {name}" in printed
    fig = copy.deepcopy(fig)  # what the shipping step writes into contract.training["validation"] (export.ship)
    row = {"model": "stream", "stride": 1, "quantization": "int8", "fold": 0, "gestures": 108,
           "detection_rate": 0.975, "false_positive_rate": 0.02, "jaccard": 0.95,
           "reaction_ms": {"static": {"n": 40, "p50": 380.0, "p90": 520.0}, "coarse": {"n": 30, "p50": 120.0,
                           "p90": 260.0}, "fine": {"n": 0}, "dynamic": {"n": 30, "p50": 120.0, "p90": 260.0}}}
    first, *rest = fig["models"]
    fig["validation"] = {first: [row]} | {name: None for name in rest} | {"copy.onnx": {"rows": [row]}}
    text = report.markdown(fig)
    assert text.count("| stream | 1 | int8 | 0 | 0.975 | 0.020 | 0.950 | 380 / 520 | 120 / 260 | - | 120 / 260 |") == 1
    assert f"no validation figures in {first}" not in text
    assert all(f"no validation figures in {name}" in text for name in rest)
    from edge.rig.bench import plots

    assert plots.accuracy(report.validation_rows(fig["validation"])[0]).size[1] > 0
