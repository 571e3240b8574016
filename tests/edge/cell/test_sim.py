"""The simulated cell, in the real pybullet (DIRECT): skills, grasping, the speed limit, hold and resume, the GIF."""

import numpy as np
import pytest
from PIL import Image

from edge.cell.config import SimCellConfig
from edge.cell.robot import RobotBusy, Skill
from edge.cell.sim import SimCell, tool_error_m

# faster than the safe defaults, so the tests stay short; the limits still apply and are checked
FAST = SimCellConfig(joint_speed_limit_rad_s=2.0, tool_speed_limit_m_s=1.0, settle_s=0.1)


def run_until(cell, kind="done", max_s=30.0, watch=None):
    """Step until the skill reports `kind` (or fails); every report seen, in order."""
    seen = []
    end = cell.time_s + max_s
    while cell.time_s < end:
        reports = cell.step(cell.cfg.time_step_s)
        seen += reports
        if watch is not None:
            watch(cell)
        if any(r.kind in (kind, "failed") for r in reports):
            return seen
    raise AssertionError(f"no {kind!r} within {max_s} s: {seen}")


@pytest.fixture
def cell():
    c = SimCell(FAST)
    yield c
    c.close()


def test_fetch_then_return_puts_the_tool_back_and_the_arm_home(cell):
    speeds, set_points, in_hand = [], [], set()

    def watch(c):
        speeds.append(np.max(np.abs(c.arm.joint_speeds())))
        set_points.append(c.arm.ik_position(c.arm.q_cmd))
        in_hand.add(c.state().tool_in_hand)

    cell.start(Skill("fetch", tool=3, station="s2"))
    seen = run_until(cell, watch=watch)
    assert [r.kind for r in seen] == ["started", "delivered", "done"]
    assert cell.state().tool_at == {"1": "slot", "2": "slot", "3": "s2", "4": "slot"}
    cell.start(Skill("return", tool=3, station="s2"))
    seen = run_until(cell, watch=watch)
    assert [r.kind for r in seen] == ["started", "returned", "done"]
    state = cell.state()
    assert state.mode == "idle" and state.tool_at["3"] == "slot" and state.tool_in_hand is None
    assert tool_error_m(cell, 3) < FAST.slot_tolerance_m
    assert np.max(np.abs(cell.arm.joints() - FAST.home_joints_rad)) < 0.02
    assert 3 in in_hand  # it travelled in the gripper, held by the constraint
    assert max(speeds) <= FAST.joint_speed_limit_rad_s * 1.02
    tool_speed = np.linalg.norm(np.diff(set_points, axis=0), axis=1) / FAST.time_step_s  # commanded, m/s
    assert tool_speed.max() <= FAST.tool_speed_limit_m_s * 1.01


def test_the_default_speed_limits_hold_as_measured():
    cell = SimCell()
    joint, tool = [], []
    cell.start(Skill("fetch", tool=2, station="s1"))
    run_until(cell, watch=lambda c: (joint.append(np.max(np.abs(c.arm.joint_speeds()))),
                                     tool.append(c.arm.ee_speed())))
    cell.close()
    assert max(joint) <= cell.cfg.joint_speed_limit_rad_s * 1.02
    assert 0.9 * cell.cfg.tool_speed_limit_m_s < max(tool) <= cell.cfg.tool_speed_limit_m_s * 1.03


def test_hold_freezes_at_once_and_resume_continues_the_skill(cell):
    cell.start(Skill("fetch", tool=1, station="s1"))
    for _ in range(240):  # 1 s into the fetch: the arm is moving
        cell.step(FAST.time_step_s)
    assert np.max(np.abs(cell.arm.joint_speeds())) > 0.1
    cell.hold()
    cell.step(0.05)  # 12 steps to brake
    frozen = cell.arm.joints()
    for _ in range(240):
        assert not cell.step(FAST.time_step_s)
    assert cell.state().mode == "holding"
    assert np.max(np.abs(cell.arm.joints() - frozen)) < 0.005
    with pytest.raises(RobotBusy):
        cell.start(Skill("home"))
    cell.resume()
    seen = run_until(cell)
    assert [r.kind for r in seen] == ["delivered", "done"] and cell.state().tool_at["1"] == "s1"


def test_a_fetch_of_a_tool_not_in_its_slot_fails_with_a_reason(cell):
    cell.start(Skill("fetch", tool=2, station="s1"))
    run_until(cell)
    cell.start(Skill("fetch", tool=2, station="s2"))
    [report] = cell.step(FAST.time_step_s)
    assert report.kind == "failed" and report.reason == "tool 2 is not in its slot (s1)"
    assert cell.state().mode == "fault"
    cell.start(Skill("home"))  # a new skill clears the fault
    assert [r.kind for r in run_until(cell)] == ["started", "done"] and cell.state().mode == "idle"


def test_record_writes_an_animated_gif(tmp_path):
    cfg = FAST.model_copy(update={"record": FAST.record.model_copy(update={"every_n_steps": 60,
                                                                          "path": tmp_path / "cell.gif"})})
    cell = SimCell(cfg)
    cell.start(Skill("fetch", tool=4, station="s1"))
    cell.step(1.0)  # 4 frames
    cell.close()
    with Image.open(tmp_path / "cell.gif") as gif:
        assert gif.size == (320, 240) and gif.n_frames == 4
        colours = len(np.unique(np.asarray(gif.convert("RGB")).reshape(-1, 3), axis=0))
    assert colours > 20  # a rendered scene, not a blank frame


def test_gui_without_a_display_falls_back_to_direct(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    cell = SimCell(FAST.model_copy(update={"gui": True}))
    assert cell.state().mode == "idle"
    cell.close()


def test_return_picks_the_tool_up_where_the_operator_left_it(cell):
    import pybullet as p

    cell.start(Skill("fetch", tool=3, station="s1"))
    run_until(cell)
    (x, y, z), _ = cell.scene.tool_pose(3)
    # the operator used it and put it down 3 cm off and turned by 35 degrees, still inside the zone
    p.resetBasePositionAndOrientation(cell.scene.tools[3], (x + 0.03, y - 0.02, z), p.getQuaternionFromEuler(
        (0, 0, 0.6)), physicsClientId=cell.client)
    cell.step(0.2)
    assert cell.state().tool_at["3"] == "s1"
    cell.start(Skill("return", tool=3, station="s1"))
    assert [r.kind for r in run_until(cell)] == ["started", "returned", "done"]
    assert tool_error_m(cell, 3) < 0.005 and cell.state().tool_at["3"] == "slot"
