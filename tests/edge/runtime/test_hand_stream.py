"""The runtime's hand stream for the operator display: off unless asked; when on, the sensor's frames downsampled
to 25 Hz of sensor time, positions in mm, on gesturelink/<cell>/<station>/hand (real Zenoh on loopback)."""

import threading

import numpy as np

from edge import bus, shrec, wire
from edge.runtime.config import load_config
from edge.runtime.loop import run
from tests.edge.netutil import endpoint, wait_until


def _run(tiny_model, sequence, hand: bool, speed: float):
    ep = endpoint()
    cfg = load_config(None, {
        "cell": "c1", "station": "s1", "model": str(tiny_model), "publish.hand": hand, "source.type": "replay",
        "publish.wait_for_subscriber_s": 10.0,
        "source.speed": speed, "source.input": str(sequence / "sequences" / "1.txt"), "zenoh.listen": [ep],
    })
    frames = bus.BoundedInbox(maxsize=4096)
    with bus.open_session(bus.ZenohConfig(connect=[ep])) as other, \
            other.declare_subscriber(wire.station_key("c1", "s1", "hand"), frames), \
            other.declare_subscriber(wire.station_key("c1", "s1", "gesture"), bus.BoundedInbox()), \
            other.declare_subscriber(wire.station_key("c1", "s1", "hold"), bus.BoundedInbox()), \
            other.liveliness().declare_token(wire.cobot_key("c1", "arm1", wire.READY)):
        # a controller's subscribers and readiness token let the runtime wait for us (wait_for_subscriber) before its
        # first frame
        result = []
        worker = threading.Thread(target=lambda: result.append(run(cfg, threading.Event())))
        worker.start()
        worker.join(60)
        assert result and not worker.is_alive()
        if hand:
            wait_until(lambda: frames.queue.qsize() > 0, 2)
        return result[0], [wire.decode(wire.HandFrame, p, k) for k, p, _ in frames.drain()]


def test_hand_frames_are_downsampled_to_25_hz_of_sensor_time(tiny_model, sequence):
    result, got = _run(tiny_model, sequence, hand=True, speed=4.0)
    n = result.counters["samples"]
    assert len(got) >= 0.9 * n / 2  # 50 Hz in, every other frame out (best effort: a few may drop)
    times = np.array([g.time_us for g in got])
    assert (np.diff(times) >= 40_000 - 1).all() and (np.diff([g.seq for g in got]) >= 1).all()
    first = shrec.read_sequence(sequence / "sequences" / "1.txt")[0]
    assert got[0].seq == 0 and np.allclose(got[0].positions_mm, np.round(first[:, :3] * 1e3, 1).ravel(), atol=0.051)
    assert "hand" in result.latency_ms


def test_no_hand_stream_unless_asked(tiny_model, sequence):
    result, got = _run(tiny_model, sequence, hand=False, speed=0.0)
    assert result.counters["samples"] > 0 and got == [] and "hand" not in result.latency_ms
