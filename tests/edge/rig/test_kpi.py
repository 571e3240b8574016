"""The KPI runner: the modelled input times reach the controller as modelled, and the cell's times follow."""

import pytest

from edge.controller.config import ControllerConfig
from edge.rig.kpi import Intent, KpiConfig, format_table, run_mode

from tests.edge.controller.messages import FAST_ROBOT

STEP_S = 1 / 240  # an input is taken at the next physics step
SCENARIO = (Intent("fetch tool 3 to s1", "s1", ("select 3", "fetch"), "delivered", None, 0.5),
            Intent("hold", "s1", ("hold",), "held", (0, "started"), 0.5),
            Intent("resume", "s1", ("resume",), "resumed", (1, "held"), 0.5))
CFG = KpiConfig(controller=ControllerConfig(robot=FAST_ROBOT))


def test_keyboard_times_follow_the_keystroke_level_model():
    rows = run_mode(CFG, "keyboard", SCENARIO)
    fetch, hold, resume = rows
    # H + 2 K + transport: 0.40 + 0.56 + 0.001
    assert fetch["accepted_s"] == pytest.approx(0.961, abs=STEP_S) and fetch["start_s"] == fetch["accepted_s"]
    assert hold["goal_s"] == pytest.approx(0.681, abs=STEP_S) and resume["goal_s"] == pytest.approx(0.681, abs=STEP_S)
    assert fetch["goal_s"] > fetch["start_s"] + 2.0 and not any(r["rejected"] for r in rows)


def test_gesture_times_are_durations_plus_the_detection_delay():
    cfg = CFG.model_copy(update={"detection_delay_s": 0.2})
    fetch, hold, _ = run_mode(cfg, "gesture", SCENARIO)
    # THREE (172 frames at 50 Hz) + gap 0.3 + GRAB (23 frames) + delay 0.2 + transport 0.001
    assert fetch["accepted_s"] == pytest.approx(3.44 + 0.3 + 0.46 + 0.2 + 0.001, abs=STEP_S)
    assert hold["goal_s"] == pytest.approx(0.88 + 0.2 + 0.001, abs=STEP_S)  # CROSS: 44 frames
    table = format_table({"rows": [fetch, hold]})
    assert "fetch tool 3 to s1" in table and "held" in table
