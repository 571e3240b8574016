"""The station on a real Zenoh network (two sessions on 127.0.0.1, explicit endpoints, multicast off): liveliness,
the status queryable, per-window scores, and everything undeclared on shutdown."""

import json
import threading
import time

import zenoh

from edge import bus, wire
from edge.runtime.config import load_config
from edge.rig.demo.performance import write_labels
from edge.runtime.loop import Loop, load_model, run
from edge.runtime.publish import StationBus
from edge.runtime.source import open_source
from tests.edge.netutil import endpoint, wait_until as _wait_until


def wait_until(pred, timeout=10.0):  # the runtime needs a moment to load its model and declare everything
    return _wait_until(pred, timeout)



def test_liveliness_status_and_scores_seen_from_another_session(tiny_model, sequence):
    ep = endpoint()
    cfg = load_config(None, {
        "cell": "c1", "station": "s1", "model": str(tiny_model), "publish.scores": True,
        "publish.status_every_s": 0.1, "source.type": "replay", "source.speed": 1.0,
        "source.input": str(sequence / "sequences" / "1.txt"), "zenoh.listen": [ep],
    })
    stop = threading.Event()
    results = []
    with bus.open_session(bus.ZenohConfig(connect=[ep])) as other:
        alive = bus.BoundedInbox(maxsize=16)
        scores = bus.BoundedInbox(maxsize=4096)
        with other.liveliness().declare_subscriber(wire.stations_key("c1", "alive"), alive), \
                other.declare_subscriber(wire.station_key("c1", "s1", "scores"), scores):
            worker = threading.Thread(target=lambda: results.append(run(cfg, stop)))
            worker.start()
            try:
                assert wait_until(lambda: alive.queue.qsize() > 0), "no liveliness token appeared"
                key, _, kind = alive.get()
                assert key == "gesturelink/c1/s1/alive" and kind == zenoh.SampleKind.PUT
                assert wait_until(lambda: any(r["counters"].get("windows", 0) > 0 for r in
                                         bus.query_json(other, wire.stations_key("c1", "status"), 1.0)))
                reply = wire.decode(wire.StatusReply, json.dumps(bus.query_json(other, "gesturelink/c1/s1/status")[0]))
                assert reply.component == "edge" and reply.id == "s1" and reply.model_id == "tiny-test-0"
                assert len(reply.model_sha256) == 64 and reply.uptime_s > 0
                assert {"frames", "windows", "events", "drops", "resets"} <= set(reply.counters)
                assert {"infer", "window", "lag"} <= set(reply.latency_ms)
                assert wait_until(lambda: scores.queue.qsize() >= 3)
                first = wire.decode(wire.WindowScores, scores.get()[1])
                assert len(first.probabilities) == 18 and abs(sum(first.probabilities) - 1) < 1e-3
            finally:
                stop.set()
                worker.join(10)
            assert not worker.is_alive() and results and not results[0].interrupted
            # the token is undeclared on shutdown: the other session sees it go
            assert wait_until(lambda: any(k == zenoh.SampleKind.DELETE for _, _, k in alive.drain()))
            assert bus.query_json(other, "gesturelink/c1/s1/status", 0.5) == []


def test_heartbeats_flow_at_their_rate_and_stop_when_the_loop_is_stuck():
    from edge.runtime.publish import PublishConfig, StationBus

    ep = endpoint()
    beats = []
    with bus.open_session(bus.ZenohConfig(listen=[ep])) as other:
        other.declare_subscriber(wire.station_key("c1", "s1", "heartbeat"),
                                 lambda s: beats.append(wire.decode(wire.Heartbeat, s.payload.to_bytes())))
        cfg = PublishConfig(heartbeat_period_s=0.02, stall_s=0.2)
        with StationBus(bus.ZenohConfig(connect=[ep]), "c1", "s1", cfg) as station:
            assert wait_until(lambda: len(beats) >= 5)
            assert [b.seq for b in beats[:5]] == list(range(5)) and beats[0].period_ms == 20.0
            assert beats[-1].sensor in ("starting", "no_sensor") and beats[-1].subscribers is False
            station.health.frame(has_hand=True)  # a frame arrives, and the loop never finishes it
            assert wait_until(lambda: any(b.sensor == "ok" for b in beats))
            assert wait_until(lambda: station.health.stalled(time.monotonic(), 0.2))
            n = len(beats)
            assert not wait_until(lambda: len(beats) > n + 1, 0.5)  # silent: the controller's deadman will hold
            station.health.done()
            assert wait_until(lambda: len(beats) > n + 3)


def test_a_gesture_goes_out_before_the_window_s_scores_and_the_display_s_hand(tmp_path):
    # the shipped model on a synthetic operator it recognises (CROSS, then OK), scores and hand frames on: within
    # the sensor frame that completes a gesture, the gesture is published first, so it never waits for the others
    perf = write_labels(["CROSS", "OK"], 1.0, 2, tmp_path / "perf.jsonl")
    cfg = load_config(None, {"cell": "c1", "station": "s1", "publish.scores": True, "publish.hand": True,
                             "source.type": "replay", "source.speed": 0, "source.input": str(perf.path),
                             "zenoh.listen": [endpoint()]})
    model = load_model(cfg)
    calls: list[str] = []
    with open_source(cfg.source) as source, StationBus(cfg.zenoh, cfg.cell, cfg.station, cfg.publish) as station:
        for name in ("publish_gesture", "publish_scores", "publish_hand"):
            real = getattr(station, name)
            setattr(station, name, lambda msg, real=real, name=name: (calls.append(name), real(msg))[1])
        loop = Loop(cfg, model, source, station)
        per_frame = []
        for sample in source.samples():
            calls.clear()
            loop.step(sample)
            per_frame.append(list(calls))
    with_gesture = [c for c in per_frame if "publish_gesture" in c]
    assert [e.label for e in loop.events] == ["CROSS", "OK"] and len(with_gesture) == 2
    assert any(len(c) == 3 for c in with_gesture)  # a frame that published all three, in the order asked for
    assert all(c[0] == "publish_gesture" for c in with_gesture)
    assert sum("publish_scores" in c for c in per_frame) == loop.counters["windows"] > 0
    assert sum("publish_hand" in c for c in per_frame) > 0
