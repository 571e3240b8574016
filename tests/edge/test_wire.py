import json

import pytest

from edge import wire
from edge.errors import GesturelinkError

SHA = "ab" * 32


def _event(**kw):
    base = dict(seq=3, cell="c1", station="s1", label="TWO", category="static", score=0.97, threshold=0.8,
                onset_frame=100, onset_time_us=2_000_000, detection_frame=130, detection_time_us=2_600_000,
                published_time_us=1_700_000_000_000_000, model_id="gesture-int8", model_sha256=SHA)
    return base | kw


def test_gesture_event_round_trips_as_json():
    ev = wire.GestureEvent(**_event())
    doc = json.loads(ev.to_bytes())
    assert doc["schema_version"] == 1 and doc["kind"] == "gesture" and doc["label"] == "TWO"
    assert wire.decode(wire.GestureEvent, ev.to_bytes()) == ev


@pytest.mark.parametrize(
    "patch, match",
    [
        ({"extra": 1}, r"GestureEvent: extra: Extra inputs are not permitted"),
        ({"seq": "3"}, r"seq: Input should be a valid integer"),
        ({"label": "POINTING"}, r"label: .*unknown gesture"),
        ({"score": 1.5}, r"score: Input should be less than or equal to 1"),
        ({"station": "s1/*"}, r"station: String should match pattern"),
        ({"schema_version": 2}, r"schema_version: Input should be 1"),
    ],
)
def test_hostile_or_wrong_messages_are_rejected_with_the_field(patch, match):
    with pytest.raises(wire.WireError, match=match):
        wire.decode(wire.GestureEvent, json.dumps(_event(**patch)), key="gesturelink/c1/s1/gesture")


def test_not_json_is_a_wire_error():
    with pytest.raises(wire.WireError, match="gesturelink/k: GestureEvent: message: Invalid JSON"):
        wire.decode(wire.GestureEvent, b"\xff{not json", key="gesturelink/k")


def test_other_messages_validate():
    cmd = wire.CobotCommand(seq=1, cell="c1", cobot="panda", action="fetch", tool=2, station="s1",
                            origin="gesture", cause_seq=3, issued_time_us=5)
    assert wire.decode(wire.CobotCommand, cmd.to_bytes()) == cmd
    with pytest.raises(wire.WireError, match="tool: Input should be less than or equal to 4"):
        wire.decode(wire.CobotCommand, cmd.model_dump_json().replace('"tool":2', '"tool":7'))
    st = wire.StatusReply(component="edge", cell="c1", id="s1", uptime_s=1.5, counters={"frames": 10},
                          latency_ms={"infer": {"p50": 1.0, "p95": 1.2, "p99": 1.4}})
    assert wire.decode(wire.StatusReply, st.to_bytes()) == st


def test_key_scheme():
    assert wire.station_key("c1", "s1", "gesture") == "gesturelink/c1/s1/gesture"
    assert wire.stations_key("c1", "alive") == "gesturelink/c1/*/alive"
    assert wire.cobot_key("c1", "panda", "command") == "gesturelink/c1/cobot/panda/command"
    assert wire.parse_station_key("gesturelink/c1/s1/gesture") == ("c1", "s1", "gesture")
    for bad in ("a/b", "**", "", "x" * 65):
        with pytest.raises(GesturelinkError):
            wire.station_key("c1", bad, "gesture")
    with pytest.raises(GesturelinkError, match="reserved"):
        wire.station_key("c1", "cobot", "gesture")
    with pytest.raises(wire.WireError):
        wire.parse_station_key("gesturelink/c1/cobot/panda/state")
