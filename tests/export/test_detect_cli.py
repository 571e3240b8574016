"""`gesturelink detect` then `gesturelink score`, as a user runs them, on a folder made here with a real model."""

import json
import subprocess
import sys

import numpy as np

from edge import shrec
from edge.shrec import Interval


def run(*args):
    return subprocess.run([sys.executable, "-m", "edge.cli", *map(str, args)], capture_output=True, text=True)


def _folder(tmp_path):
    rng = np.random.default_rng(3)
    for sid in (1, 2):
        frames = np.cumsum(rng.normal(scale=0.01, size=(90, 20, 7)), axis=0).astype(np.float32)
        frames[:, 8, :3] = frames[:, 0, :3] + 0.09
        shrec.write_sequence(tmp_path / "sequences" / f"{sid}.txt", frames)
    shrec.write_submission(tmp_path / "annotations.txt", {1: [Interval(10, 40, "TAP")], 2: [Interval(5, 80, "ONE")]})
    return tmp_path


def test_detect_writes_a_submission_and_delays_that_score_reads(tiny, tmp_path):
    _, model, _ = tiny
    folder = _folder(tmp_path / "set")
    r = run("detect", folder, "--model", model, "--out", tmp_path / "sub.txt", "--delays", tmp_path / "d.json")
    assert r.returncode == 0, r.stderr
    sub = shrec.read_submission(tmp_path / "sub.txt")
    assert list(sub.sequences) == [1, 2] and sub.num_gestures >= 1
    events = json.loads((tmp_path / "d.json").read_text())["events"]
    assert len(events) == sub.num_gestures and all(e["reported_frame"] >= e["start"] for e in events)
    r = run("score", tmp_path / "sub.txt", folder / "annotations.txt", "--delays", tmp_path / "d.json")
    assert r.returncode == 0 and "detection rate" in r.stdout


def test_a_wrong_model_file_is_one_line(tmp_path):
    folder = _folder(tmp_path / "set")
    (tmp_path / "bad.onnx").write_bytes(b"not a model")
    r = run("detect", folder, "--model", tmp_path / "bad.onnx", "--out", tmp_path / "s.txt")
    assert r.returncode == 2 and "bad.onnx: not a loadable ONNX model" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "s.txt").exists()


def test_a_sequence_that_is_mostly_glitches_is_refused_in_one_line(tiny, tmp_path):
    """A tracker's glitch is dropped; a file where a third of the frames are a hand 20 m away is not a recording."""
    _, model, _ = tiny
    folder = _folder(tmp_path / "set")
    frames = shrec.read_sequence(folder / "sequences" / "2.txt")
    frames[::3, :, 1] += 20.0
    shrec.write_sequence(folder / "sequences" / "2.txt", frames)
    r = run("detect", folder, "--model", model, "--out", tmp_path / "s.txt")
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.strip().splitlines()[-1].endswith(
        "2.txt:1: 30 of 90 frames with a hand are tracking glitches, more than 5%: not a recording of a hand "
        "(first: palm 17.8 m from the sensor (reach 3 m))"), r.stderr
