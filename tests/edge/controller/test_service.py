"""The controller over real Zenoh: two sessions on loopback, explicit endpoints, multicast scouting off; the robot
is the mock (edge.cell.mock), so every report the controller relays is the robot's own."""

import json
import logging

from edge import bus, wire

from .messages import CELL, COBOT, gesture, key_command, now_us


def test_a_gesture_from_another_session_becomes_a_command_and_events(station, service, tmp_path):
    pub = station.publisher(wire.station_key(CELL, "s1", "gesture"))
    pub.put(gesture("TWO", 1, now_us()).to_bytes())
    pub.put(gesture("GRAB", 2, now_us()).to_bytes())
    cmd = station.wait_for(lambda m: m["kind"] == "command")
    assert (cmd["action"], cmd["tool"], cmd["station"], cmd["cause_seq"]) == ("fetch", 2, "s1", 2)
    started = station.wait_for(lambda m: m.get("event") == "started")
    assert started["command_seq"] == cmd["seq"]
    assert [m["event"] for m in station.received if m["kind"] == "event"][:2] == ["accepted", "accepted"]
    [reply] = bus.query_json(station.session, wire.cobot_key(CELL, COBOT, "status"))
    status = wire.StatusReply.model_validate(reply)
    assert status.component == "controller" and status.id == COBOT
    logged = [json.loads(line)["kind"] for line in (tmp_path / "actions.jsonl").read_text().splitlines()]
    assert {"input", "command", "event", "state"} <= set(logged)


def test_hostile_messages_are_rejected_with_a_reason_and_nothing_crashes(station, service, caplog):
    caplog.set_level(logging.WARNING, logger="edge.controller.service")
    pub = station.publisher(wire.station_key(CELL, "s1", "gesture"))
    bad_label = json.loads(gesture("TWO", 1, now_us()).to_bytes())
    bad_label["label"] = "TWO; rm -rf /"
    for payload in (b"\x00\xffnot json", json.dumps(bad_label).encode(), gesture("TWO", 2, now_us(), "s2").to_bytes(),
                    b'{"kind": "gesture", "seq": 1e400}'):
        pub.put(payload)
    station.wait_for(lambda m: m.get("event") == "rejected" and "seq" in m.get("reason", ""), timeout=5)
    reasons = [m["reason"] for m in station.received if m.get("event") == "rejected"]
    assert len(reasons) == 4 and all(r.startswith("gesturelink/cell1/s1/gesture: ") for r in reasons)
    assert any("label" in r and "unknown gesture" in r for r in reasons)
    assert any("station 's2' in the payload, 's1' in the key" in r for r in reasons)
    lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("rejected malformed")]
    assert len(lines) == 4 and all("\n" not in line for line in lines)
    pub.put(gesture("CROSS", 3, now_us()).to_bytes())  # still serving
    assert station.wait_for(lambda m: m["kind"] == "command")["action"] == "hold"


def test_keyboard_commands_arrive_on_the_keys_key(station, service):
    pub = station.publisher(wire.station_key(CELL, "s2", "keys"))
    pub.put(key_command("fetch", 1, now_us(), station="s2", tool=4).to_bytes())
    cmd = station.wait_for(lambda m: m["kind"] == "command")
    assert (cmd["action"], cmd["tool"], cmd["station"], cmd["origin"]) == ("fetch", 4, "s2", "keyboard")


def test_losing_the_station_token_holds_its_running_task(station, service):
    token = station.session.liveliness().declare_token(wire.station_key(CELL, "s1", "alive"))
    pub = station.publisher(wire.station_key(CELL, "s1", "gesture"))
    pub.put(gesture("ONE", 1, now_us()).to_bytes())
    pub.put(gesture("GRAB", 2, now_us()).to_bytes())
    station.wait_for(lambda m: m.get("event") == "started")
    token.undeclare()
    held = station.wait_for(lambda m: m.get("event") == "held")
    assert held["reason"] == "station s1 lost"
    assert station.wait_for(lambda m: m.get("action") == "hold")["station"] == "s1"


def test_stations_alive_before_the_controller_started_are_seen(endpoint):
    """history=True: a controller (re)started while the stations run learns of them at once."""
    from edge.controller.config import ControllerConfig
    from edge.controller.service import ControllerService

    from .messages import MOCK_ROBOT

    with bus.open_session(bus.ZenohConfig(listen=[endpoint])) as session:
        token = session.liveliness().declare_token(wire.station_key(CELL, "s2", "alive"))  # kept: dropping undeclares
        cfg = ControllerConfig(cell=CELL, cobot=COBOT, robot=MOCK_ROBOT, zenoh=bus.ZenohConfig(connect=[endpoint]))
        with ControllerService(cfg) as svc:
            svc.run(duration_s=1.0)
            assert svc.loop.snapshot().alive == {"s2"}
        token.undeclare()
