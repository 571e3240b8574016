"""A gesture log through the real grammar and the real pybullet cell (the mock robot where only the grammar's side
is tested), on simulated time: same log, same actions."""

import json

import pytest

from edge.controller.config import ControllerConfig
from edge.controller.replay import read_inputs, run
from edge.errors import InputError

from .messages import FAST_ROBOT, MOCK_ROBOT, T0_US, gesture, key_command

S = 1_000_000
CFG = ControllerConfig(robot=FAST_ROBOT)
MOCK = ControllerConfig(robot=MOCK_ROBOT)  # what the grammar does with the inputs, not what the arm does
# what the gesture log below gives: TWO, GRAB fetch tool 2; LEFT is no command; EXPAND returns it
COMMANDS = [("fetch", 2, "s1"), ("return", 2, "s1")]
EVENTS = ["accepted", "accepted", "started", "rejected", "delivered", "done", "accepted", "started", "returned", "done"]


@pytest.fixture
def gesture_log(tmp_path):
    lines = [gesture("TWO", 1, T0_US), gesture("GRAB", 2, T0_US + S // 2), gesture("LEFT", 3, T0_US + S),
             gesture("EXPAND", 4, T0_US + 9 * S)]
    path = tmp_path / "gestures.jsonl"
    path.write_text("".join(m.model_dump_json() + "\n" for m in lines))
    return path


def test_replay_fetches_returns_and_logs_every_step(gesture_log, tmp_path):
    records = run(CFG, read_inputs(gesture_log), action_log=tmp_path / "actions.jsonl")
    on_disk = [json.loads(line) for line in (tmp_path / "actions.jsonl").read_text().splitlines()]
    assert on_disk == records
    assert [(r["action"], r["tool"], r["station"]) for r in records if r["kind"] == "command"] == COMMANDS
    assert [r["event"] for r in records if r["kind"] == "event"] == EVENTS
    assert records[-1]["kind"] == "state" and records[-1]["mode"] == "idle"
    assert set(records[-1]["tool_at"].values()) == {"slot"}
    times = [r["t_us"] for r in records]
    assert times == sorted(times) and times[0] == T0_US


def test_the_same_gesture_log_gives_the_same_action_log(gesture_log):
    assert run(CFG, read_inputs(gesture_log)) == run(CFG, read_inputs(gesture_log))


def test_keyboard_commands_and_liveliness_replay_too(tmp_path):
    path = tmp_path / "keys.jsonl"
    path.write_text(key_command("fetch", 1, T0_US, tool=1).model_dump_json() + "\n"
                    + json.dumps({"kind": "alive", "station": "s1", "alive": False, "time_us": T0_US + S}) + "\n")
    records = run(MOCK, read_inputs(path), max_sim_s=3.0)
    held = [r for r in records if r["kind"] == "event" and r["event"] == "held"]
    assert held and held[0]["reason"] == "station s1 lost" and held[0]["t_us"] == T0_US + S


def test_a_bad_input_line_names_file_and_line(tmp_path):
    path = tmp_path / "bad.jsonl"
    path.write_text(gesture("TWO", 1, T0_US).model_dump_json() + "\n" + '{"kind": "gesture", "seq": -1}\n')
    with pytest.raises(InputError, match=r"bad.jsonl:2: line 2: GestureEvent: seq: Input should be greater"):
        read_inputs(path)


def test_the_mock_robot_reports_as_the_sim_does(gesture_log):
    """The same log on the mock: the same commands and events in the same order as on the sim (the test above),
    tools back in their slots: what the controller publishes does not depend on which robot it drives."""
    records = run(MOCK, read_inputs(gesture_log))
    assert [(r["action"], r["tool"], r["station"]) for r in records if r["kind"] == "command"] == COMMANDS
    assert [r["event"] for r in records if r["kind"] == "event"] == EVENTS
    assert records[-1]["kind"] == "state" and set(records[-1]["tool_at"].values()) == {"slot"}
