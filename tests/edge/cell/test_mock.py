"""The mock robot keeps the Robot contract as the sim does (edge.cell.robot): reports in order, tools where the
skills put them, holds that freeze progress, RobotBusy, failures with the sim's reasons; and it records its calls."""

import pytest

from edge.cell.config import MockRobotConfig
from edge.cell.factory import open_robot
from edge.cell.mock import Call, MockRobot
from edge.cell.robot import RobotBusy, Skill

STEP = MockRobotConfig().time_step_s


def run_until_done(robot, max_s=10.0):
    out = []
    while robot.time_s < max_s:
        out += [(r.kind, r.time_s) for r in robot.step(STEP)]
        if out and out[-1][0] in ("done", "failed"):
            break
    return out


def test_a_fetch_reports_started_delivered_done_on_its_clock_and_moves_the_tool():
    robot = open_robot(MockRobotConfig(task_s=1.0))
    assert isinstance(robot, MockRobot) and robot.state().mode == "idle"
    robot.start(Skill("fetch", tool=2, station="s1"))
    [(kind, t)] = [(r.kind, r.time_s) for r in robot.step(STEP)]
    assert (kind, t) == ("started", round(STEP, 6))  # reports carry their time to the microsecond, as the sim's
    s = robot.state()
    assert (s.mode, s.task, s.tool_in_hand, s.tool_at["2"]) == ("moving", "fetch tool 2 -> s1", 2, "gripper")
    reports = dict(run_until_done(robot))
    assert reports["delivered"] == pytest.approx(0.5, abs=STEP) and reports["done"] == pytest.approx(1.0, abs=STEP)
    s = robot.state()
    assert (s.mode, s.task, s.tool_in_hand, s.tool_at) == ("idle", None, None, {"1": "slot", "2": "s1", "3": "slot",
                                                                                "4": "slot"})
    robot.start(Skill("return", tool=2, station="s1"))
    assert [k for k, _ in run_until_done(robot)] == ["started", "returned", "done"]
    assert set(robot.state().tool_at.values()) == {"slot"}
    assert robot.calls == [Call(0.0, "start", Skill("fetch", 2, "s1")),
                           Call(pytest.approx(reports["done"]), "start", Skill("return", 2, "s1"))]


def test_task_s_zero_gives_every_report_on_the_next_step():
    robot = MockRobot(MockRobotConfig(task_s=0.0))
    robot.start(Skill("fetch", tool=1, station="s2"))
    assert [r.kind for r in robot.step(STEP)] == ["started", "delivered", "done"]
    robot.start(Skill("home"))
    assert [r.kind for r in robot.step(STEP)] == ["started", "done"]


def test_a_hold_freezes_the_skill_refuses_a_start_and_resume_continues_it():
    robot = MockRobot(MockRobotConfig(task_s=1.0))
    robot.start(Skill("fetch", tool=3, station="s1"))
    robot.step(0.25)
    robot.hold()
    robot.hold()  # idempotent
    assert robot.state().mode == "holding"
    with pytest.raises(RobotBusy, match="while holding"):
        robot.start(Skill("home"))
    assert robot.step(5.0) == [] and robot.state().tool_at["3"] == "gripper"  # nothing advances while held
    robot.resume()
    robot.resume()  # idempotent
    with pytest.raises(RobotBusy, match="while running"):
        robot.start(Skill("home"))
    reports = dict(run_until_done(robot, max_s=20.0))
    assert reports["done"] == pytest.approx(6.0, abs=2 * STEP)  # 1 s of work around 5 s held
    assert [c.name for c in robot.calls] == ["start", "hold", "hold", "start", "resume", "resume", "start"]


@pytest.mark.parametrize("skill, reason", [
    (Skill("fetch", tool=2, station="s9"), "no hand-over zone for station 's9'"),
    (Skill("return"), "return: no tool named and none in hand"),
])
def test_a_skill_whose_preconditions_fail_reports_failed_and_faults_until_the_next_start(skill, reason):
    robot = MockRobot(MockRobotConfig(task_s=0.0))
    robot.start(skill)
    [report] = robot.step(STEP)
    assert (report.kind, report.reason) == ("failed", reason) and robot.state().mode == "fault"
    robot.start(Skill("home"))
    assert [r.kind for r in robot.step(STEP)] == ["started", "done"] and robot.state().mode == "idle"


def test_a_tool_delivered_is_not_in_its_slot_for_another_fetch():
    robot = MockRobot(MockRobotConfig(task_s=0.0))
    robot.start(Skill("fetch", tool=2, station="s1"))
    robot.step(STEP)
    robot.start(Skill("fetch", tool=2, station="s2"))
    [report] = robot.step(STEP)
    assert report.reason == "tool 2 is not in its slot (s1)"  # the sim's words for the same case
