"""The Leap source against the LeapC double (tests/edge/runtime/leapc_double.py, the only part of the system a
test replaces): the frame transform for every tracking mode and both hands, LeapC's chirality against the training
data's, the SDK thread's queue, sensor loss, hand identity, and the one-line errors for missing or foreign bindings."""

import logging
import subprocess
import sys
import threading
import types
from types import SimpleNamespace as NS

import numpy as np
import pytest

from edge import frames, shrec
from edge.errors import GesturelinkError
from edge.runtime import leap as leap_src
from edge.runtime.config import load_config
from edge.runtime.leap import LeapConfig, LeapSource
from edge.runtime.loop import run
from edge.frames import leap_hand_to_joints
from edge.skeleton import JOINTS
from edge.synth import rotations as rot
from tests.edge.netutil import endpoint, listening, wait_until
from tests.edge.runtime import leapc_double as double

MODES = frames.TRACKING_MODES
J = {n: i for i, n in enumerate(JOINTS)}


@pytest.fixture(autouse=True)
def fresh_service(monkeypatch):
    monkeypatch.setattr(double, "SERVICE", double.Service())
    double.Connection.instances.clear()


@pytest.fixture(scope="module")
def real_frames():
    """600 frames of SHREC'21 sequence 1 (a real right hand in the training frame)."""
    try:
        return shrec.read_sequence(shrec.sequence_files(shrec.training_set())[1])[:600]
    except Exception as e:  # noqa: BLE001
        pytest.skip(f"SHREC'21 training set not unpacked ({e})")


def v(x, y, z):
    return NS(x=x, y=y, z=z)


def right_hand_over_a_desktop_sensor(x_mm=0.0):
    """A physical right hand built by hand in LeapC desktop coordinates (x right, y up, z toward the operator):
    palm down 20 cm above the sensor, fingers pointing away from the operator (-z), thumb on the left (-x), the
    fingers curled a little toward the palm (-y). Bone rotations are LeapC's: basis {normal x direction, -normal,
    -direction} = the identity for this pose."""
    ident = NS(x=0.0, y=0.0, z=0.0, w=1.0)
    wrist = np.array([x_mm, 200.0, 60.0])
    roots = {1: (-20.0, -70.0), 2: (-5.0, -75.0), 3: (10.0, -72.0), 4: (25.0, -65.0)}  # index..pinky (x, z) at MCP
    digits = []
    for d in range(5):
        if d == 0:  # thumb: CMC, MCP, IP, tip toward the left and forward
            pts = [wrist + [-20, 0, -15], wrist + [-20, 0, -15], wrist + [-45, -5, -40], wrist + [-60, -8, -60],
                   wrist + [-70, -12, -80]]
        else:
            rx, rz = roots[d]
            mcp = wrist + [rx, 0.0, rz]
            pts = [wrist + [rx * 0.5, 0, -10], mcp, mcp + [0, -5, -40], mcp + [0, -15, -65], mcp + [0, -25, -80]]
        bones = [NS(prev_joint=v(*pts[b]), next_joint=v(*pts[b + 1]), rotation=ident) for b in range(4)]
        digits.append(NS(bones=bones))
    return NS(id=1, type=double.HandType.Right, arm=NS(next_joint=v(*wrist)), palm=NS(orientation=ident),
              digits=digits)


def test_a_right_hand_over_a_desktop_sensor_has_the_training_hands_chirality():
    joints = leap_hand_to_joints(right_hand_over_a_desktop_sensor(), frames.sensor_frame("desktop", "right"))
    assert frames.chirality(joints[None])[0] == -1  # as in 94 % of the training frames (edge/frames.py)
    raw = np.array([[j.x, j.y, j.z] for j in _raw_joints(right_hand_over_a_desktop_sensor())]) / 1000
    assert frames.chirality(raw[None])[0] == +1  # millimetres to metres alone would hand the model a mirror image
    # quaternions follow SHREC'21's layout: local x along the bone, +z toward the thumb
    r = rot.quat_to_matrix(joints[:, 3:])
    bone = joints[J["indexB"], :3] - joints[J["indexA"], :3]
    assert r[J["indexA"]][:, 0] @ (bone / np.linalg.norm(bone)) > 0.95
    thumb_side = joints[J["indexA"], :3] - joints[J["pinkyA"], :3]
    assert r[J["middleA"]][:, 2] @ (thumb_side / np.linalg.norm(thumb_side)) > 0.95


def _raw_joints(hand):
    """The 20 joints' Leap points in mapping order, with no transform at all."""
    from edge.skeleton import LEAP_MAPPING

    return [hand.arm.next_joint if m.digit is None else getattr(hand.digits[m.digit].bones[m.bone],
                                                                 f"{m.end}_joint") for m in LEAP_MAPPING]


def test_a_swipe_to_the_operators_left_moves_the_palm_the_way_the_training_left_does():
    frame = frames.sensor_frame("desktop", "right")
    a = leap_hand_to_joints(right_hand_over_a_desktop_sensor(+100), frame)[0, :3]
    b = leap_hand_to_joints(right_hand_over_a_desktop_sensor(-100), frame)[0, :3]
    d = (b - a)[[0, 2]]
    heading = np.degrees(np.arctan2(d[1], d[0]))  # the training LEFT: 180 + 16.5 degrees
    assert abs(((heading - (frames.TRAINING_RIGHT_HEADING_DEG + 180)) + 180) % 360 - 180) < 1
    assert abs((b - a)[1]) < 1e-6  # horizontal stays horizontal


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("hand", ["right", "left"])
def test_the_double_makes_leapc_hands_that_map_back_onto_the_training_frames(real_frames, mode, hand):
    frame = frames.sensor_frame(mode, hand)
    seq = real_frames[::50]
    for f in seq:
        h = double.leap_hand(f, frame, hand_id=3)
        for digit in h.digits:  # chained bones; the thumb's metacarpal has zero length
            for a, b in zip(digit.bones, digit.bones[1:]):
                assert (a.next_joint.x, a.next_joint.y, a.next_joint.z) == (b.prev_joint.x, b.prev_joint.y,
                                                                            b.prev_joint.z)
        m = h.digits[0].metacarpal
        assert (m.prev_joint.x, m.prev_joint.y, m.prev_joint.z) == (m.next_joint.x, m.next_joint.y, m.next_joint.z)
        back = leap_hand_to_joints(h, frame)
        assert np.array_equal(back[:, :3], f[:, :3])  # positions bit-identical: the model sees the same windows
        same = np.abs(np.sum(back[:, 3:] * f[:, 3:], axis=1))  # q and -q are one rotation
        assert np.all(same > 1 - 1e-5)
    # in the device's own frame the double's hand has a physical hand's handedness: +1 right, -1 left
    to_operator = frames.rig_rotation(0, 0, 0) @ frames.MOUNTINGS[mode]
    device = np.stack([frame.positions_to_device(f[:, :3]) for f in seq]) @ to_operator.T / 1000
    expected = 1 if hand == "right" else -1
    assert np.mean(frames.chirality(device) == expected) > 0.8


def test_source_opens_sets_mode_and_policy_and_streams_mirrored_left_hands(real_frames):
    cfg = LeapConfig(hand="left", tracking_mode="screentop")
    frame = frames.sensor_frame("screentop", "left")
    with LeapSource(cfg, module=double) as src:
        conn = double.Connection.instances[-1]
        assert conn.is_open and conn.tracking_mode is double.TrackingMode.ScreenTop
        assert conn.policy & double.PolicyFlag.BackgroundFrames.value
        double.SERVICE.feed(*double.tracking_events(real_frames[:3], frame))
        it = src.samples()
        got = [next(it) for _ in range(3)]
    assert not conn.is_open  # closed on exit
    assert all(s.mirrored and s.has_hand for s in got)
    assert np.array_equal(got[1].joints[:, :3], real_frames[1, :, :3])
    assert [s.time_us - got[0].time_us for s in got] == [0, 20_000, 40_000]


def test_one_hand_is_followed_by_id_until_it_leaves(real_frames):
    right, left = frames.sensor_frame("desktop", "right"), frames.sensor_frame("desktop", "left")
    f = real_frames[0]
    a, b, c = double.leap_hand(f, right, 7), double.leap_hand(f, right, 8), double.leap_hand(f, left, 9)

    def ev(t, *hands):
        return double.TrackingEvent(timestamp=t, tracking_frame_id=t, framerate=50.0, hands=list(hands))

    with LeapSource(LeapConfig(hand="right"), module=double) as src:
        # hand 7 is followed; the SDK reorders the hands; 7 leaves (one "no hand" frame), then 8 is followed
        double.SERVICE.feed(ev(1, a, b), ev(2, b, a), ev(3, b), ev(4, b), ev(5, c))
        it = src.samples()
        got = [next(it) for _ in range(5)]
    assert [s.has_hand for s in got] == [True, True, False, True, False]
    with LeapSource(LeapConfig(hand="any"), module=double) as src:
        double.SERVICE.feed(ev(1, c, a), ev(2, a, c), ev(3, a))
        it = src.samples()
        got = [next(it) for _ in range(3)]
    assert [(s.has_hand, s.mirrored) for s in got] == [(True, True), (True, True), (False, False)]


def test_a_slow_loop_gets_the_freshest_frames_and_the_drops_are_counted(real_frames):
    frame = frames.sensor_frame("desktop", "right")
    with LeapSource(LeapConfig(queue_frames=2), module=double) as src:
        double.SERVICE.feed(*double.tracking_events(real_frames[:5], frame, t0_us=1_000))
        assert wait_until(lambda: src.drops == 3)
        it = src.samples()
        assert [next(it).time_us for _ in range(2)] == [61_000, 81_000]


def test_a_lost_device_closes_the_open_gesture_says_no_sensor_and_recognition_resumes(real_frames, tiny_model,
                                                                                      caplog):
    from edge import bus

    ep = endpoint()
    cfg = load_config(None, {"cell": "c1", "station": "s1", "model": str(tiny_model), "source.type": "leap",
                             "source.queue_frames": 100_000, "publish.status_every_s": 0.1, "zenoh.listen": [ep]})
    frame = frames.sensor_frame("desktop", "right")
    stop, results = threading.Event(), []
    source = LeapSource(cfg.source, module=double)
    worker = threading.Thread(target=lambda: results.append(run(cfg, stop, source=source)))
    caplog.set_level(logging.INFO, logger="edge.runtime.loop")

    def status(other):
        replies = bus.query_json(other, "gesturelink/c1/s1/status", 1.0)
        return replies[0]["counters"] if replies else {}

    worker.start()
    try:
        assert wait_until(lambda: listening(ep), 20), "the runtime never listened"
        with bus.open_session(bus.ZenohConfig(connect=[ep])) as other:
            events = double.tracking_events(real_frames[:200], frame)
            double.SERVICE.feed(*events)
            assert wait_until(lambda: status(other).get("frames", 0) > 0, 20)
            double.SERVICE.feed(double.DeviceLostEvent())
            assert wait_until(lambda: status(other).get("no_sensor") == 1, 10), "status never said 'no sensor'"
            assert status(other)["sensor_lost"] == 1 and status(other)["frames"] == 200  # refreshed at the loss
            later = max(events[-1].timestamp, double.get_now()) + 2_000_000  # back two seconds later
            double.SERVICE.feed(double.DeviceEvent(), *double.tracking_events(real_frames[200:300], frame,
                                                                              t0_us=later))
            assert wait_until(lambda: status(other).get("no_sensor") == 0 and status(other)["frames"] > 200, 20)
    finally:
        stop.set()  # seen when the next frame arrives: a live source blocks until then (Ctrl-C does not)
        double.SERVICE.feed(*double.tracking_events(real_frames[:1], frame, t0_us=double.get_now() + 10**7))
        worker.join(10)
    lost = [r.getMessage() for r in caplog.records if "sensor lost" in r.getMessage()]
    assert lost and "no open gesture" not in lost[0], lost  # the tiny model always has one open: it was closed
    assert results and results[0].counters["sensor_lost"] == 1 and results[0].counters["frames"] > 200


def test_no_service_is_one_line_after_the_open_timeout():
    double.SERVICE.available = False
    with pytest.raises(GesturelinkError, match="cannot open the Leap service: LeapTimeoutError"):
        with LeapSource(LeapConfig(open_timeout_s=0.2), module=double):
            pass


def test_a_foreign_leap_module_is_named(monkeypatch):
    monkeypatch.setitem(sys.modules, "leap", types.ModuleType("leap"))  # what `pip install leap` puts there
    with pytest.raises(GesturelinkError, match="is not Ultraleap's bindings .*pip uninstall leap"):
        with LeapSource(LeapConfig()):
            pass


def test_missing_bindings_say_how_to_install_them(monkeypatch):
    monkeypatch.setitem(sys.modules, "leap", None)  # what `import leap` meets where the bindings are not installed
    with pytest.raises(GesturelinkError, match="python -m build leapc-cffi.*pip install -e leapc-python-api"):
        with LeapSource(LeapConfig()):
            pass
    assert "Ultraleap Hand Tracking (Gemini)" in leap_src.INSTALL_HINT


def test_missing_bindings_through_the_cli_are_one_line_and_exit_2(tmp_path):
    code = "import sys; sys.modules['leap'] = None; sys.argv[1:] = sys.argv[2:]; from edge.cli import main; main()"
    r = subprocess.run([sys.executable, "-c", code, "--", "record", "--source", "leap", "--out", tmp_path / "r.jsonl"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0 and "Traceback" not in r.stderr
    assert "the Leap source needs Ultraleap's Python bindings" in r.stderr
    assert not (tmp_path / "r.jsonl").exists()  # nothing recorded, no empty file left behind


def test_first_is_read_as_any_and_angles_are_bounded():
    assert LeapConfig(hand="first").hand == "any"
    with pytest.raises(ValueError, match="within -180..180"):
        LeapConfig(rotation_deg=(0, 200, 0))
