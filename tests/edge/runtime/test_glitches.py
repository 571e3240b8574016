"""Tracking glitches ridden through, end to end, as a user runs the commands: real SHREC'21 sequence 6 (V, LEFT,
FOUR) with two glitches injected inside its gestures, the hand 14.8 m away (what a public SHREC'21 file holds where
the tracker lost the hand) and the whole hand 1 m off for one frame. `gesturelink detect`, `gesturelink run --source
replay` (our recording and the SHREC'21 file) and `run --source leap` (the LeapC double) each read every frame,
drop and count the two, and find exactly the events that replaying the recording with those two lines deleted
finds."""

import json
import re
import os
import subprocess
import sys

import numpy as np
import pytest

from edge import scoring, shrec
from edge.model import DEFAULT_MODEL
from edge.runtime import recording
from edge.runtime.base import Sample
from tests.edge.netutil import endpoint
from tests.edge.runtime import leapc_double

N = 800
FAR, JUMP = 165, 350  # 1-based frames: inside V (148-185) and inside LEFT (337-366)
FP32 = DEFAULT_MODEL.with_name("gesture.onnx")  # right on every CPU (the int8 file's agreement is issue 26's items 1-3)


def cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "edge.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=600, env={**os.environ, **(env or {})})


def _recording(path, seq, keep):
    with recording.RecordingWriter(path, recording.make_header({"type": "test"}, shrec.FRAME_RATE_HZ)) as w:
        for i in np.flatnonzero(keep):
            w.write(Sample(int(i) * 20_000, seq[i], 0.0))


@pytest.fixture(scope="module")
def files(training_set, tmp_path_factory):
    if not FP32.is_file():
        pytest.skip(f"the shipped model {FP32} is not there (`make train` writes it)")
    seq = shrec.read_sequence(shrec.sequence_files(training_set)[6])[:N].copy()
    seq[FAR - 1, :, 2] += np.float32(-14.82941) - seq[FAR - 1, 0, 2]  # the palm at the public file's z
    seq[JUMP - 1, :, 0] += np.float32(1.0)  # the whole hand 1 m off for one frame, then back
    d = tmp_path_factory.mktemp("glitched")
    shrec.write_sequence(d / "set" / "sequences" / "1.txt", seq)
    keep = np.ones(N, dtype=bool)
    _recording(d / "glitched.jsonl", seq, keep)
    keep[[FAR - 1, JUMP - 1]] = False
    _recording(d / "clean.jsonl", seq, keep)  # the reference: those two frames never sent
    return d, seq


def _replay(path, out):
    r = cli("run", "--source", "replay", "--input", path, "--speed", "0", "--cell", "c1", "--station", "s1",
            "--model", FP32, "--listen", endpoint(), "--json", out)
    assert r.returncode == 0, r.stderr[-3000:]
    doc = json.loads(out.read_text())
    return r.stdout, doc["counters"], sorted((e["label"], e["onset_frame"], e["detection_frame"])
                                             for e in doc["events"])


def test_detect_and_replay_drop_and_count_the_glitches_and_find_the_events_found_without_them(files):
    d, _ = files
    _, counts, reference = _replay(d / "clean.jsonl", d / "clean.json")
    assert counts["samples"] == N - 2 and counts["glitches"] == 0 and counts["frames"] == N  # holes filled
    assert {label for label, _, _ in reference} >= {"V", "FOUR"}, reference
    assert any(onset <= FAR <= found + 30 or onset <= JUMP <= found + 30 for _, onset, found in reference)

    for name, path in (("recording", d / "glitched.jsonl"), ("SHREC'21 file", d / "set" / "sequences" / "1.txt")):
        out, counts, events = _replay(path, d / "run.json")
        assert counts["samples"] == N and counts["glitches"] == 2 and counts["frames"] == N, (name, counts)
        assert counts["resets"] == 0, (name, counts)  # a dropped frame is a hole in the stream, not a lost hand
        assert events == reference, name
        assert re.search(rf"2 glitch frames dropped \(frame {FAR}: palm 15\.2 m from the sensor \(reach 3 m\); "
                         rf"frame {JUMP}: palm jumped 1\.0\d m in 20 ms, 5\d m/s \(limit 10 m/s\)\)", out), out

    r = cli("detect", d / "set", "--model", FP32, "--out", d / "sub.txt", "--delays", d / "delays.json")
    assert r.returncode == 0, r.stderr[-3000:]
    assert re.search(rf"2 glitch frames dropped \(sequence 1 frame {FAR}: palm 15\.2 m from the sensor "
                     rf"\(reach 3 m\); sequence 1 frame {JUMP}: palm jumped 1\.0\d m in 20 ms", r.stdout), r.stdout
    reported, _ = scoring.read_delays(d / "delays.json")
    assert sorted((iv.label, iv.start, frame) for (_, iv), frame in reported.items()) == reference


def test_a_live_leap_glitch_is_dropped_the_same_way(files, tmp_path):
    """The same frames as LeapC hands (the double), through the real CLI: the events of the clean recording."""
    d, seq = files
    _, _, reference = _replay(d / "clean.jsonl", d / "clean.json")
    env = leapc_double.install_shim(tmp_path, seq, "desktop", "right")
    (tmp_path / "edge.toml").write_text('[runtime.source]\ntype = "leap"\nhand = "right"\nqueue_frames = 100000\n'
                                        f"duration_s = {(N - 1) / shrec.FRAME_RATE_HZ}\n")
    r = cli("run", "--config", tmp_path / "edge.toml", "--cell", "c1", "--station", "s1", "--model", FP32,
            "--listen", endpoint(), "--json", tmp_path / "live.json", env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    doc = json.loads((tmp_path / "live.json").read_text())
    assert doc["counters"]["samples"] == N and doc["counters"]["glitches"] == 2, doc["counters"]
    assert [g.split(":")[0] for g in doc["glitches"]] == [f"frame {FAR}", f"frame {JUMP}"]
    live = sorted((e["label"], e["onset_frame"], e["detection_frame"]) for e in doc["events"])
    assert live == reference
