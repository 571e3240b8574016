"""The Leap source against an SDK-shaped fake of Ultraleap's `leap` module (the only part of the system a test
replaces): the mapping onto the 20 joints (mm -> m), sensor timestamps, hand choice, "no hand", the SDK-thread
queue, and the one-line error when the bindings are missing."""

import subprocess
import sys
import threading
import types
from contextlib import contextmanager
from enum import Enum
from types import SimpleNamespace as NS

import numpy as np
import pytest

from edge.errors import GesturelinkError
from edge.runtime import leap as leap_src
from edge.runtime.leap import LeapConfig, LeapSource, sample_from_event


def vec(x, y, z):
    return NS(x=x, y=y, z=z)


def quat(x, y, z, w):
    return NS(x=x, y=y, z=z, w=w)


def make_hand(hand_type, offset_mm=0.0):
    """A hand as the bindings' `leap.datatypes.Hand` exposes it: arm, palm, digits[5].bones[4], all in mm."""
    def bone(d, b):
        base = np.array([10.0 * d + offset_mm, 200.0 + 20.0 * b, -5.0 * d])
        q = np.array([0.1 * d, 0.05 * b, 0.0, 1.0])
        q /= np.linalg.norm(q)
        return NS(prev_joint=vec(*base), next_joint=vec(*(base + [0.0, 20.0, 1.0])), rotation=quat(*q), width=8.0)

    digits = [NS(finger_id=d, bones=[bone(d, b) for b in range(4)], is_extended=True) for d in range(5)]
    return NS(id=7, type=hand_type, confidence=1.0, arm=NS(prev_joint=vec(0, 0, 0), next_joint=vec(1.0 + offset_mm,
              150.0, 2.0), rotation=quat(0, 0, 0, 1)), palm=NS(position=vec(0, 190, 0),
              orientation=quat(0.0, 0.6, 0.0, 0.8)), digits=digits)


class HandType(Enum):  # as leap.enums.HandType: members named after LeapC's eLeapHandType_Left / _Right
    Left = 0
    Right = 1


class TrackingMode(Enum):
    Desktop = 0
    HMD = 1
    ScreenTop = 2


def tracking_event(timestamp_us, *hands):
    return NS(timestamp=timestamp_us, tracking_frame_id=timestamp_us // 1000, hands=list(hands), framerate=120.0)


def fake_leap_module():
    """A module with the bindings' Connection / Listener / TrackingMode shapes; `emit` plays the SDK's poll thread."""
    mod = types.ModuleType("leap")

    class Listener:
        def on_event(self, event):
            self.on_tracking_event(event)

        def on_tracking_event(self, event):
            pass

    class Connection:
        instances = []

        def __init__(self):
            self.listeners, self.mode, self.is_open = [], None, False
            Connection.instances.append(self)

        def add_listener(self, listener):
            self.listeners.append(listener)

        @contextmanager
        def open(self):
            self.is_open = True
            try:
                yield self
            finally:
                self.is_open = False

        def set_tracking_mode(self, mode):
            self.mode = mode

        def emit(self, *events):
            def poll():
                for e in events:
                    for listener in self.listeners:
                        listener.on_event(e)

            t = threading.Thread(target=poll)
            t.start()
            t.join()

    mod.Listener, mod.Connection, mod.TrackingMode, mod.HandType = Listener, Connection, TrackingMode, HandType
    return mod


def test_sdk_hand_maps_onto_the_20_joints_in_metres():
    hand = make_hand(HandType.Right)
    s = sample_from_event(tracking_event(123_456_789, hand), "first", 5.0)
    assert s.time_us == 123_456_789 and s.arrival_s == 5.0 and s.joints.shape == (20, 7)
    np.testing.assert_allclose(s.joints[0], [0.001, 0.150, 0.002, 0.0, 0.6, 0.0, 0.8], atol=1e-6)  # wrist + palm rot
    index_prox = hand.digits[1].bones[1]
    np.testing.assert_allclose(s.joints[4, :3], [0.010, 0.220, -0.005], atol=1e-6)  # indexA = proximal.prev_joint
    np.testing.assert_allclose(s.joints[4, 3:], [index_prox.rotation.x, index_prox.rotation.y, 0.0,
                                                 index_prox.rotation.w], atol=1e-6)
    np.testing.assert_allclose(s.joints[1, :3], [0.0, 0.240, 0.0], atol=1e-6)  # thumbA = thumb intermediate.prev
    np.testing.assert_allclose(s.joints[19, :3], [0.040, 0.280, -0.019], atol=1e-6)  # pinkyEnd = distal.next_joint
    assert s.joints.dtype == np.float32


def test_the_configured_hand_is_picked_and_a_missing_one_is_no_hand():
    left, right = make_hand(HandType.Left, offset_mm=-100), make_hand(HandType.Right, offset_mm=100)
    ev = tracking_event(1, left, right)
    assert sample_from_event(ev, "right", 0).joints[0, 0] == pytest.approx(0.101)
    assert sample_from_event(ev, "left", 0).joints[0, 0] == pytest.approx(-0.099)
    assert sample_from_event(ev, "first", 0).joints[0, 0] == pytest.approx(-0.099)
    assert sample_from_event(tracking_event(2, right), "left", 0).joints is None
    assert not sample_from_event(tracking_event(3), "first", 0).has_hand


def test_source_opens_the_connection_sets_the_mode_and_streams_from_the_sdk_thread():
    mod = fake_leap_module()
    with LeapSource(LeapConfig(hand="right", tracking_mode="screentop"), module=mod) as src:
        conn = mod.Connection.instances[-1]
        assert conn.is_open and conn.mode is TrackingMode.ScreenTop
        conn.emit(tracking_event(1_000, make_hand(HandType.Right)), tracking_event(9_333),
                  tracking_event(17_666, make_hand(HandType.Left)))
        it = src.samples()
        got = [next(it) for _ in range(3)]
    assert not conn.is_open  # closed on exit
    assert [s.time_us for s in got] == [1_000, 9_333, 17_666] and [s.has_hand for s in got] == [True, False, False]


def test_a_slow_loop_gets_the_freshest_frames_and_the_drops_are_counted():
    mod = fake_leap_module()
    with LeapSource(LeapConfig(queue_frames=2), module=mod) as src:
        mod.Connection.instances[-1].emit(*(tracking_event(t, make_hand(HandType.Left)) for t in range(1, 6)))
        it = src.samples()
        assert [next(it).time_us for _ in range(2)] == [4, 5] and src.drops == 3


def test_missing_bindings_say_how_to_install_them(monkeypatch):
    monkeypatch.setitem(sys.modules, "leap", None)  # what `import leap` meets where the bindings are not installed
    with pytest.raises(GesturelinkError, match="leapc-python-bindings from github.com/ultraleap/leapc-python-bindings"):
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
