"""`gesturelink sensor check` passes on the synthetic hand and on a correctly mounted sensor (the LeapC double fed
real SHREC'21 motion), and names the problem on a mirrored rig and on a rig mounted other than configured."""

import json
import subprocess
import sys

import pytest

from edge import frames, shrec
from edge.runtime.leap import LeapConfig
from edge.runtime.synthetic import SyntheticConfig
from edge.sensor.check import check
from tests.edge.runtime import leapc_double as double


@pytest.fixture
def leap_double(monkeypatch):
    """The double as the `leap` module, with a fresh service."""
    monkeypatch.setattr(double, "SERVICE", double.Service())
    monkeypatch.setitem(sys.modules, "leap", double)
    return double


@pytest.fixture(scope="module")
def motion(training_set):
    return shrec.read_sequence(shrec.sequence_files(training_set)[6])[:800]  # 16 s of a real operator


def verdicts(report):
    return {v.name: v for v in report.verdicts}


def test_the_synthetic_hand_passes():
    report = check(SyntheticConfig(seed=1, speed=0), duration_s=20)
    assert report.ok, report.lines()
    assert len(report.verdicts) == 8 and report.lines()[-1].startswith("PASS")


@pytest.mark.parametrize("mode, hand", [("desktop", "right"), ("head_mounted", "left"), ("screentop", "right")])
def test_a_correctly_mounted_sensor_passes(leap_double, motion, mode, hand):
    leap_double.SERVICE.feed(*leap_double.tracking_events(motion, frames.sensor_frame(mode, hand)))
    report = check(LeapConfig(tracking_mode=mode, hand=hand, queue_frames=10_000), duration_s=10)
    assert report.ok, report.lines()


def test_a_mirrored_rig_fails_on_chirality_and_says_mirrored(leap_double, motion):
    rig = double.mirrored(frames.sensor_frame("desktop", "right"))
    leap_double.SERVICE.feed(*leap_double.tracking_events(motion, rig))
    report = check(LeapConfig(queue_frames=10_000), duration_s=10)
    v = verdicts(report)
    assert not report.ok and not v["chirality"].ok and "MIRRORED" in v["chirality"].message
    assert v["hand size"].ok and v["frame rate"].ok  # the rest of the rig is fine: the verdict names the one problem


def test_a_rig_mounted_other_than_configured_fails_on_orientation(leap_double, motion):
    leap_double.SERVICE.feed(*leap_double.tracking_events(motion, frames.sensor_frame("screentop", "right")))
    report = check(LeapConfig(tracking_mode="desktop", queue_frames=10_000), duration_s=10)  # hung, not on the desk
    v = verdicts(report)
    assert not report.ok and not v["palm normal"].ok and "gravity points the wrong way" in v["palm normal"].message
    assert v["chirality"].ok  # a rotation, not a mirror


def test_the_cli_catches_a_mirrored_rig_with_exit_1_and_json(motion, tmp_path):
    env = double.install_shim(tmp_path, motion, "desktop", "right", mirrored_rig=True)
    (tmp_path / "edge.toml").write_text('[runtime.source]\ntype = "leap"\nqueue_frames = 10000\n')
    import os

    r = subprocess.run([sys.executable, "-m", "edge.cli", "sensor", "check", "--config", tmp_path / "edge.toml",
                        "--duration", "10", "--json", tmp_path / "check.json"], capture_output=True, text=True,
                       timeout=120, env={**os.environ, **env})
    assert r.returncode == 1, r.stderr[-2000:]
    lines = r.stdout.splitlines()
    assert any(line.startswith("FAIL  chirality") and "MIRRORED" in line for line in lines), r.stdout
    assert lines[-1].startswith("FAIL: chirality")  # a mirror turns the hand's directions too
    assert lines[0].startswith("model: gesture.int8.onnx: pass ")  # the default model's load-time check here
    doc = json.loads((tmp_path / "check.json").read_text())
    assert doc["model_check"]["verdict"] == "pass"
    failed = {c["name"] for c in doc["checks"] if not c["ok"]}
    assert doc["ok"] is False and "chirality" in failed and not failed & {"hand size", "frame rate", "jitter"}


def test_the_frames_picture_is_drawn_from_the_transform(tmp_path):
    from PIL import Image

    from edge.sensor.picture import COLOURS, H, W, draw

    img = Image.open(draw(tmp_path / "frames.png")).convert("RGB")
    colours = {c for _, c in img.getcolors(maxcolors=1 << 16)}
    assert img.size == (W, H) and set(COLOURS.values()) <= colours
