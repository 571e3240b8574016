"""`gesturelink demo` as `make demo` runs it: four real processes on loopback, the shipped model, the simulated cell.

The end-to-end test needs models/gesture.int8.onnx (written by `make train`); it skips, saying so, while there is
none. GESTURELINK_DEMO_MODEL names another model to try the demo with.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from edge.rig.demo import DemoConfig
from edge.rig.demo.observer import Observer
from edge.rig.demo.performance import write
from edge.rig.demo.run import verdict

REPO = Path(__file__).resolve().parents[3]
MODEL = Path(os.environ.get("GESTURELINK_DEMO_MODEL", REPO / "models" / "gesture.int8.onnx"))


def demo(*args, timeout=150):
    return subprocess.run([sys.executable, "-m", "edge.cli", "demo", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=REPO)


@pytest.mark.skipif(not MODEL.is_file(), reason=f"no {MODEL} yet (make train writes it)")
def test_the_demo_fetches_the_tool_and_puts_it_back(tmp_path):
    r = demo("--out", tmp_path / "demo", "--model", MODEL, "--gif-copy", tmp_path / "docs" / "demo.gif")
    assert r.returncode == 0, r.stdout + r.stderr
    timeline = json.loads((tmp_path / "demo" / "timeline.json").read_text())
    assert timeline["ok"] and timeline["wall_s"] < 120
    entries = timeline["entries"]
    recognised = [e["label"] for e in entries if e["kind"] == "recognised"]
    assert [label for label in recognised if label in ("TWO", "GRAB", "EXPAND")][:3] == ["TWO", "GRAB", "EXPAND"]
    assert all(e["score"] >= e["threshold"] for e in entries if e["kind"] == "recognised")
    commands = [(e["action"], e["tool"]) for e in entries if e["kind"] == "command"]
    assert commands[:2] == [("fetch", 2), ("return", 2)]
    events = [e["event"] for e in entries if e.get("event")]
    assert events.index("delivered") < events.index("returned")
    performed = [e["label"] for e in entries if e["kind"] == "performed"]
    assert performed == ["TWO", "GRAB", "EXPAND"]
    actions = [json.loads(line) for line in (tmp_path / "demo" / "actions.jsonl").read_text().splitlines()]
    assert {"input", "command", "event", "state"} <= {a["kind"] for a in actions}
    gif = tmp_path / "demo" / "cell.gif"
    assert gif.read_bytes()[:6] == b"GIF89a" and gif.stat().st_size < 3e6
    assert (tmp_path / "docs" / "demo.gif").read_bytes() == gif.read_bytes()
    assert not any("KILLED" in how for how in timeline["processes"].values()), timeline["processes"]
    assert "wall time" in r.stdout and "ok: tool 2 is back in its slot" in r.stdout


def test_without_the_model_the_demo_says_so_in_one_line(tmp_path):
    r = demo("--out", tmp_path, "--model", tmp_path / "none.onnx", timeout=60)
    assert r.returncode == 2 and "none.onnx: model not found" in r.stderr, r.stderr
    assert r.stderr.strip().count("\n") == 0 and "Traceback" not in r.stderr


def test_the_demo_shows_a_working_example():
    r = demo("--help", timeout=60)
    assert r.returncode == 0 and "Example: gesturelink demo --out runs/demo" in " ".join(r.stdout.split())


def test_the_verdict_names_the_first_step_that_did_not_happen(tmp_path):
    """No processes: an observer that saw nothing, then one that saw TWO and GRAB only."""
    cfg = DemoConfig(out=tmp_path)
    perf = write(cfg.script, tmp_path / "p.jsonl")
    seen = Observer(cfg, perf, echo=lambda line: None)
    assert verdict(cfg, seen) == "TWO was not recognised (recognised: nothing)"
    seen.t0_us = 0
    for seq, label in enumerate(["TWO", "GRAB"]):
        seen._message("gesturelink/cell1/s1/gesture", _gesture(label, seq))
    assert verdict(cfg, seen) == "no fetch command was issued"


def test_a_failed_delivery_names_the_first_hold_and_a_controllers_own_hold_names_no_cause(tmp_path):
    """The deadman held first and the lost token followed: the one line names the deadman, the timeline shows the
    hold command as the controller's, not `hold (after #None)`."""
    from edge import wire

    cfg = DemoConfig(out=tmp_path)
    seen = Observer(cfg, write(cfg.script, tmp_path / "p.jsonl"), echo=lambda line: None)
    seen.t0_us = 0
    for seq, label in enumerate(["TWO", "GRAB"]):
        seen._message("gesturelink/cell1/s1/gesture", _gesture(label, seq))
    base = dict(cell="cell1", cobot="arm1", station="s1", issued_time_us=30_000)
    seen._message("gesturelink/cell1/cobot/arm1/command", wire.CobotCommand(
        seq=1, action="fetch", tool=2, origin="gesture", cause_seq=1, **base).to_bytes())
    seen._message("gesturelink/cell1/cobot/arm1/command", wire.CobotCommand(
        seq=2, action="hold", origin="gesture", **base).to_bytes())
    for reason in ("deadman: station s1 silent for 260 ms (limit 250 ms)", "station s1 lost"):
        seen._message("gesturelink/cell1/cobot/arm1/event", wire.CobotEvent(
            cell="cell1", cobot="arm1", event="held", reason=reason, command_seq=2, station="s1",
            time_us=40_000).to_bytes())
    assert verdict(cfg, seen) == ("tool 2 was not delivered to s1 (held: deadman: station s1 silent for 260 ms "
                                  "(limit 250 ms))")
    texts = [e["text"] for e in seen.timeline() if e["kind"] == "command"]
    assert texts == ["fetch tool 2 -> s1 (after GRAB #1)", "hold (by the controller)"]


def _gesture(label, seq):
    from edge import vocabulary, wire

    return wire.GestureEvent(seq=seq, cell="cell1", station="s1", label=label,
                             category=vocabulary.category(label).value, score=0.9, threshold=0.8, onset_frame=1,
                             onset_time_us=0, detection_frame=2, detection_time_us=20_000, published_time_us=20_000,
                             model_id="m", model_sha256="0" * 64).to_bytes()


@pytest.mark.skipif(not MODEL.is_file(), reason=f"no {MODEL} yet (make train writes it)")
def test_rehearsing_many_operators_counts_the_exact_ones():
    from edge.rig.demo import performance
    from edge.rig.demo.config import ScriptConfig
    from edge.model import OnnxModel

    r = demo("--rehearse", "--seed", 5, "--operators", 3, "--model", MODEL, timeout=120)
    lines = r.stdout.strip().splitlines()
    assert [line.split(":")[0] for line in lines[:3]] == [f"operator {s:>5}" for s in (5, 6, 7)], r.stdout
    model = OnnxModel(MODEL)  # the same verdicts as rehearsing each operator here
    exact = [performance.exactly(["TWO", "GRAB", "EXPAND"], performance.rehearse(model, ScriptConfig(seed=s))[1])
             for s in (5, 6, 7)]
    assert [("exact" in line) for line in lines[:3]] == exact
    assert lines[-1].startswith(f"recognised exactly for {sum(exact)} of 3 operators (seeds 5-7)")
    assert r.returncode == (0 if all(exact) else 1)
