"""A task is worded once, by edge.captions: the command the controller issues, the grammar's reason for accepting
it, the task the robot reports running (its CobotState, which the display shows) and the operator's captions say
the same words. The real grammar and control loop drive the mock robot (no physics needed for words)."""

from edge import captions
from edge.cell.factory import open_robot
from edge.cell.robot import Skill
from edge.controller.config import ControllerConfig
from edge.controller.loop import ControlLoop
from tests.edge.controller.messages import MOCK_ROBOT, T0_US, commands, events, gesture


def test_the_words_of_each_task():
    assert captions.task_words("fetch", 2, "s1") == "fetch tool 2 -> s1"
    assert captions.task_words("return", 3, "s2") == "return tool 3 from s2"
    assert captions.task_words("return", None, "s1") == "return the tool from s1"
    assert captions.task_words("return", None, None) == "return the tool in hand"
    assert captions.task_words("home", None, None) == "home"
    assert captions.task(None) == "-"
    assert captions.mode("moving", "fetch tool 2 -> s1") == "moving: fetch tool 2 -> s1"


def test_command_reason_robot_state_and_captions_word_a_task_alike():
    cfg = ControllerConfig(robot=MOCK_ROBOT)
    loop = ControlLoop(cfg, open_robot(cfg.robot))
    loop.on_gesture(gesture("TWO", 1, T0_US), T0_US)
    out = loop.on_gesture(gesture("GRAB", 2, T0_US + 100_000), T0_US + 100_000)
    [cmd] = commands(out, "fetch")
    words = captions.task(cmd)
    assert words == "fetch tool 2 -> s1"
    assert events(out, "accepted")[-1].reason == f"{words} accepted"
    loop.step(T0_US + 200_000)
    assert loop.robot.state().task == words == Skill("fetch", 2, "s1").describe()
    assert loop.captions()[1:] == (f"command: {words}", f"cobot: moving: {words}")
