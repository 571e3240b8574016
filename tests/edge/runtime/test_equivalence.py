"""The live runtime and the offline evaluator cannot disagree: replaying a sequence through `gesturelink run`
publishes exactly the gestures `gesturelink detect` writes for it (labels, onset frames, reporting frames), as
received by a subscriber in another process over a real Zenoh session on loopback."""

import subprocess
import sys
import time

import pytest

from edge import bus, scoring, shrec, wire
from edge.model import file_sha256
from edge.runtime.config import DEFAULT_MODEL
from tests.edge.netutil import endpoint


def cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "edge.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(params=["tiny", "shipped"])
def model(request, tiny_model):
    if request.param == "tiny":
        return tiny_model
    if not DEFAULT_MODEL.is_file():
        pytest.skip(f"the shipped model {DEFAULT_MODEL} is not there yet (`make train` writes it)")
    return DEFAULT_MODEL


def test_replayed_sequence_publishes_exactly_what_detect_writes(model, sequence, tmp_path):
    r = cli("detect", sequence, "--model", model, "--out", tmp_path / "sub.txt", "--delays", tmp_path / "d.json")
    assert r.returncode == 0, r.stderr
    reported, _ = scoring.read_delays(tmp_path / "d.json")
    offline = sorted((iv.label, iv.start, frame) for (_, iv), frame in reported.items())
    submitted = shrec.read_submission(tmp_path / "sub.txt").sequences.get(1, ())
    assert sorted((iv.label, iv.start) for iv in submitted) == [(label, start) for label, start, _ in offline]
    if model.name.startswith("tiny"):
        assert offline, "the tiny model's near-zero thresholds should open gestures; the test would be vacuous"

    ep = endpoint()
    with bus.open_session(bus.ZenohConfig(listen=[ep])) as session:
        inbox = bus.BoundedInbox(maxsize=100_000)
        # the gesture key and the hold lane (a recognised CROSS travels on .../hold): one stream of events together
        with session.declare_subscriber(wire.stations_key("c1", "gesture"), inbox), \
                session.declare_subscriber(wire.stations_key("c1", "hold"), inbox), \
                session.liveliness().declare_token(wire.cobot_key("c1", "arm1", wire.READY)):  # as a controller
            r = cli("run", "--source", "replay", "--input", sequence / "sequences" / "1.txt", "--speed", "0",
                    "--cell", "c1", "--station", "s1", "--model", model, "--connect", ep,
                    "--wait-for-subscriber", "20")
            assert r.returncode == 0, r.stderr
            assert "Controller ready and subscribed" in r.stderr  # the replay started only once this process was listening
            time.sleep(0.5)  # the last events still in flight
            got = sorted((wire.decode_hold(payload, key) for key, payload, _ in inbox.drain()), key=lambda e: e.seq)
    assert inbox.drops == 0
    live = sorted((e.label, e.onset_frame, e.detection_frame) for e in got)
    assert live == offline, f"{len(live)} live vs {len(offline)} offline gestures"
    assert [e.seq for e in got] == list(range(len(got)))
    sha = file_sha256(model)
    assert all(e.cell == "c1" and e.station == "s1" and e.model_sha256 == sha for e in got)
    assert all(e.onset_time_us == (e.onset_frame - 1) * 20_000 for e in got)  # sensor time of the onset frame
    assert all(e.score >= e.threshold for e in got)
