"""`gesturelink run` and `gesturelink record` as a user runs them: TOML and flags onto the same models, and bad input
(a malformed recording, a wrong model path, a broken TOML) as one line naming the file or field, exit 2."""

import json
import signal
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from edge import shrec
from edge.errors import InputError
from edge.runtime import recording
from edge.runtime.config import load_config, load_source_config
from edge.runtime.leap import LeapConfig
from edge.runtime.replay import ReplayConfig
from tests.edge.netutil import endpoint


def cli(*args):
    return subprocess.run([sys.executable, "-m", "edge.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=120)


def one_line_error(r, text):
    assert r.returncode == 2, (r.returncode, r.stderr)
    err = r.stderr.strip().splitlines()[-1]
    assert "Traceback" not in r.stderr and err.startswith("gesturelink: error: ") and text in err, r.stderr
    return err


TOML = """
[runtime]
cell = "c1"
station = "s1"
[runtime.source]
type = "leap"
hand = "right"
[runtime.zenoh]
mode = "client"
connect = ["tcp/127.0.0.1:7447"]
[runtime.publish]
scores = true
"""


def test_toml_then_flags_and_a_flag_that_switches_the_source(tmp_path):
    (tmp_path / "edge.toml").write_text(TOML)
    cfg = load_config(tmp_path / "edge.toml", {"station": "s2", "inference.intra_op_threads": 2})
    assert isinstance(cfg.source, LeapConfig) and cfg.source.hand == "right" and cfg.station == "s2"
    assert cfg.zenoh.mode == "client" and cfg.publish.scores and cfg.inference.intra_op_threads == 2
    cfg = load_config(tmp_path / "edge.toml", {"source.type": "replay", "source.input": "x.txt", "source.speed": 0})
    assert cfg.source == ReplayConfig(input="x.txt", speed=0)  # the file's leap table is set aside, not merged
    src = load_source_config(tmp_path / "edge.toml", {"source.hand": "left"})
    assert src == LeapConfig(hand="left")  # `record` reads the same table; the flag wins


@pytest.mark.parametrize(
    "text, overrides, match",
    [
        ("[runtime]\ncell = 'c1'\nstation = 's1'\n[runtime.source]\ntype = 'replay'\n", {},
         r"edge\.toml: runtime\.source\.input: Field required"),
        ("[runtime]\ncell = 'c1'\nstation = 'cobot'\n[runtime.source]\ntype = 'leap'\n", {},
         r"edge\.toml: runtime\.station: Value error, 'cobot' is reserved"),
        ("[runtime]\ncell = 'c/1'\nstation = 's1'\n", {"source.type": "leap"},
         r"edge\.toml: runtime\.cell: String should match pattern"),
        ("[runtime]\ncell = 'c1'\nstation = 's1'\n[runtime.source]\ntype = 'kinect'\n", {},
         r"edge\.toml: \[runtime\.source\] type 'kinect' is not one of 'leap', 'replay', 'synthetic'"),
        ("[runtime]\ncell = 'c1'\nstation = 's1'\n[runtime.source]\ntype = 'leap'\nhnd = 'x'\n", {},
         r"edge\.toml: unknown key 'hnd' in \[runtime\.source\], did you mean 'hand'\?"),
        ("[runtime]\ncell = 'c1'\nstatoin = 's1'\n[runtime.source]\ntype = 'leap'\n", {},
         r"edge\.toml: unknown key 'statoin' in \[runtime\], did you mean 'station'\?$"),
        ("[runtime]\ncell = 'c1'\nstation = 's1'\n[runtime.sourcee]\ntype = 'leap'\n", {},
         r"edge\.toml: unknown key 'sourcee' in \[runtime\], did you mean 'source'\?$"),
        ("[runtime]\ncell = 'c1'\nstation = 's1'\n[runtime.source]\nhand = 'left'\n", {},
         r"edge\.toml: \[runtime\.source\] needs a type: one of 'leap', 'replay', 'synthetic'$"),
    ],
)
def test_bad_config_names_the_file_and_field(tmp_path, text, overrides, match):
    (tmp_path / "edge.toml").write_text(text)
    with pytest.raises(InputError, match=match):
        load_config(tmp_path / "edge.toml", overrides)


def test_broken_toml_is_one_line_exit_2(tmp_path):
    (tmp_path / "edge.toml").write_text("[runtime\ncell = 'c1'\n")
    one_line_error(cli("run", "--config", tmp_path / "edge.toml"), "edge.toml: not valid TOML")


def test_wrong_model_path_is_one_line_exit_2(tmp_path, sequence):
    r = cli("run", "--source", "replay", "--input", sequence / "sequences" / "1.txt", "--cell", "c1", "--station",
            "s1", "--model", tmp_path / "nope.onnx", "--listen", endpoint())
    one_line_error(r, "nope.onnx: model file not found")
    (tmp_path / "junk.onnx").write_bytes(b"not a model")
    r = cli("run", "--source", "replay", "--input", sequence / "sequences" / "1.txt", "--cell", "c1", "--station",
            "s1", "--model", tmp_path / "junk.onnx", "--listen", endpoint())
    one_line_error(r, "junk.onnx: not a loadable ONNX model")


def test_malformed_recording_is_one_line_exit_2(tmp_path, tiny_model):
    good = recording.make_header({"type": "test"}, 50.0)
    (tmp_path / "bad.jsonl").write_text(json.dumps(good) + '\n{"t_us": 0, "joints": [1, 2, 3]}\n')
    r = cli("run", "--source", "replay", "--input", tmp_path / "bad.jsonl", "--cell", "c1", "--station", "s1",
            "--model", tiny_model, "--listen", endpoint())
    one_line_error(r, "bad.jsonl:2: joints: expected a list of 140 numbers or null")


def test_record_writes_a_recording_that_replays_identically(tmp_path, sequence):
    seq = sequence / "sequences" / "1.txt"
    r = cli("record", "--source", "replay", "--input", seq, "--speed", "0", "--frames", "50", "--out",
            tmp_path / "r.jsonl")
    assert r.returncode == 0, r.stderr
    assert "r.jsonl: 50 frames (0 without a hand)" in r.stdout
    rec = recording.read_recording(tmp_path / "r.jsonl")
    assert rec.header["source"] == {"type": "replay", "input": str(seq)} and rec.header["frame_rate_hz"] == 50.0
    assert np.array_equal(rec.joints, shrec.read_sequence(seq)[:50])
    assert rec.times_us.tolist() == [i * 20_000 for i in range(50)]


def test_run_prints_a_summary_and_the_stage_table(tmp_path, sequence, tiny_model):
    r = cli("run", "--source", "replay", "--input", sequence / "sequences" / "1.txt", "--speed", "0", "--cell", "c1",
            "--station", "s1", "--model", tiny_model, "--listen", endpoint())
    assert r.returncode == 0, r.stderr
    assert "sensor frames" in r.stdout and "gestures" in r.stdout
    for stage in ("read", "resample", "window", "infer", "decode", "lag"):
        assert f"\n{stage} " in r.stderr  # the p50/p95/p99 table, logged on exit
    assert "Undeclaring 'gesturelink/c1/s1/gesture'" in r.stderr
    # nobody listens on this endpoint: said while it runs, and in the summary
    events = int(re.search(r"(\d+) gestures,", r.stdout).group(1))
    assert events > 0 and f"{events} gestures reached NO subscriber" in r.stdout
    assert "NO SUBSCRIBER matches 'gesturelink/c1/s1/gesture'" in r.stderr


def test_the_shipped_example_config_loads():
    cfg = load_config(Path(__file__).parents[3] / "deploy" / "edge-s1.toml", {})
    assert isinstance(cfg.source, LeapConfig) and cfg.zenoh.mode == "client" and cfg.inference.intra_op_threads == 1


def test_record_from_the_synthetic_source(tmp_path):
    r = cli("record", "--source", "synthetic", "--seed", "3", "--speed", "0", "--duration", "1", "--out",
            tmp_path / "s.jsonl")
    assert r.returncode == 0, r.stderr
    rec = recording.read_recording(tmp_path / "s.jsonl")
    assert rec.header["source"] == {"type": "synthetic", "seed": 3} and rec.header["frame_rate_hz"] == 50.0
    assert len(rec.times_us) == 51 and rec.present.all()


def test_ctrl_c_prints_the_timings_and_undeclares_everything(sequence, tiny_model):
    proc = subprocess.Popen([sys.executable, "-m", "edge.cli", "run", "--source", "replay", "--input",
                             sequence / "sequences" / "1.txt", "--speed", "1", "--cell", "c1", "--station", "s1",
                             "--model", tiny_model, "--listen", endpoint()],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in proc.stderr:  # wait until the loop is running
            if "Recognizing for c1/s1" in line:
                break
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert "Interrupted: shutting down" in err and "p99 ms" in err and "Undeclaring" in err
    assert "sensor frames" in out
