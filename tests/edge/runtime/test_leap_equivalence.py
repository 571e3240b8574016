"""Through the LeapC double, `gesturelink run --source leap` publishes what `gesturelink detect` finds on the
original file, in every tracking mode and with either hand: the sequence is taken back through the inverse of
edge.frames' transform into LeapC hands (millimetres, LeapC quaternions, the mounting's axes), streamed by the
double's poll thread into the real CLI in another process, and received over a real Zenoh session on loopback.
A left hand performs the mirror image of the recorded motion, so its LEFT and RIGHT are the file's RIGHT and LEFT."""

import subprocess
import sys
import time

import pytest

from edge import bus, frames, scoring, shrec, wire
from edge.runtime.config import DEFAULT_MODEL
from tests.edge.netutil import endpoint
from tests.edge.runtime import leapc_double


def cli(*args, env=None, timeout=300):
    import os

    return subprocess.run([sys.executable, "-m", "edge.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, **(env or {})})


@pytest.fixture(scope="module")
def swipes(training_set, tmp_path_factory):
    """Real sequence 6, frames 1-800: V, LEFT and FOUR, for the shipped model (a swipe shows the mirror's effect)."""
    folder = tmp_path_factory.mktemp("seq6")
    shrec.write_sequence(folder / "sequences" / "1.txt",
                         shrec.read_sequence(shrec.sequence_files(training_set)[6])[:800])
    return folder


@pytest.fixture(scope="module")
def offline(tmp_path_factory):
    """What `gesturelink detect` finds on a folder's sequence 1, per model: (label, onset frame, reporting frame)."""
    out, found = tmp_path_factory.mktemp("detect"), {}

    def detect(model, folder):
        if (model, folder) not in found:
            r = cli("detect", folder, "--model", model, "--out", out / "sub.txt", "--delays", out / "d.json")
            assert r.returncode == 0, r.stderr
            reported, _ = scoring.read_delays(out / "d.json")
            found[model, folder] = sorted((iv.label, iv.start, frame) for (_, iv), frame in reported.items())
        return found[model, folder]

    return detect


CASES = [(m, h, "shipped") for m in frames.TRACKING_MODES for h in ("right", "left")]
CASES += [("desktop", "left", "tiny"), ("head_mounted", "right", "tiny")]  # many events: a dense comparison


@pytest.mark.parametrize("mode, hand, which", CASES)
def test_leap_through_the_double_publishes_what_detect_finds(mode, hand, which, request, offline, tiny_model,
                                                            tmp_path):
    model = tiny_model if which == "tiny" else DEFAULT_MODEL
    if not model.is_file():
        pytest.skip(f"the shipped model {model} is not there yet (`make train` writes it)")
    folder = request.getfixturevalue("sequence" if which == "tiny" else "swipes")
    found = offline(model, folder)
    expected = [(frames.unmirror_label(label, hand == "left"), start, rep) for label, start, rep in found]
    if which == "shipped":
        assert sorted(label for label, _, _ in found) == ["FOUR", "LEFT", "V"], found  # what sequence 6 holds
    assert expected, "no gesture found offline: the comparison would be vacuous"
    seq = shrec.read_sequence(folder / "sequences" / "1.txt")
    env = leapc_double.install_shim(tmp_path, seq, mode, hand)
    config = tmp_path / "edge.toml"
    config.write_text(f'[runtime.source]\ntype = "leap"\nhand = "{hand}"\ntracking_mode = "{mode}"\n'
                      f"queue_frames = 100000\nduration_s = {(len(seq) - 1) / shrec.FRAME_RATE_HZ}\n")

    ep = endpoint()
    with bus.open_session(bus.ZenohConfig(listen=[ep])) as session:
        inbox = bus.BoundedInbox(maxsize=100_000)
        # the gesture key and the hold lane (a recognised CROSS travels on .../hold): one stream of events together
        with session.declare_subscriber(wire.stations_key("c1", "gesture"), inbox), \
                session.declare_subscriber(wire.stations_key("c1", "hold"), inbox), \
                session.liveliness().declare_token(wire.cobot_key("c1", "arm1", wire.READY)):  # as a controller
            r = cli("run", "--config", config, "--cell", "c1", "--station", "s1", "--model", model, "--connect", ep,
                    "--wait-for-subscriber", "20", env=env)
            assert r.returncode == 0, r.stderr[-3000:]
            assert "Controller ready and subscribed" in r.stderr and f"tracking mode={mode}" in r.stderr
            time.sleep(0.5)  # the last events still in flight
            got = [wire.decode_hold(payload, key) for key, payload, _ in inbox.drain()]
    assert f"{len(seq)} sensor frames" in r.stdout and "0 dropped" in r.stdout
    live = sorted((e.label, e.onset_frame, e.detection_frame) for e in got)
    assert live == sorted(expected), f"{mode}/{hand}: {len(live)} live vs {len(expected)} offline gestures"
    origin = {e.onset_time_us - (e.onset_frame - 1) * 20_000 for e in got}
    assert len(origin) <= 1  # onsets stamped on LeapC's clock, 20 ms a frame
