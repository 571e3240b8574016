"""Wire messages for the controller tests: real, validated GestureEvents and keyboard commands."""

from __future__ import annotations

import time

from edge import vocabulary, wire
from edge.cell.config import MockRobotConfig, SimCellConfig

CELL, COBOT = "cell1", "arm1"
T0_US = 1_700_000_000_000_000  # an epoch-like clock, as the edge boxes stamp published_time_us
# faster than the safe defaults, so the tests stay short
FAST_ROBOT = SimCellConfig(joint_speed_limit_rad_s=2.0, tool_speed_limit_m_s=1.0, settle_s=0.1)
# the grammar, service and CLI tests need no physics: a task that runs 3 s, long enough to be held or lost
MOCK_ROBOT = MockRobotConfig(task_s=3.0)


def gesture(label: str, seq: int, t_us: int, station: str = "s1", cell: str = CELL) -> wire.GestureEvent:
    return wire.GestureEvent(seq=seq, cell=cell, station=station, label=label,
                             category=vocabulary.category(label).value, score=0.9, threshold=0.5, onset_frame=0,
                             onset_time_us=0, detection_frame=10, detection_time_us=200_000, published_time_us=t_us,
                             model_id="test", model_sha256="0" * 64)


def key_command(action: str, seq: int, t_us: int, station: str = "s1", tool: int | None = None) -> wire.CobotCommand:
    return wire.CobotCommand(seq=seq, cell=CELL, cobot=COBOT, action=action, tool=tool, station=station,
                             origin="keyboard", issued_time_us=t_us)


def events(out, kind: str | None = None) -> list[wire.CobotEvent]:
    return [m for m in out if isinstance(m, wire.CobotEvent) and (kind is None or m.event == kind)]


def commands(out, action: str | None = None) -> list[wire.CobotCommand]:
    return [m for m in out if isinstance(m, wire.CobotCommand) and (action is None or m.action == action)]


def now_us() -> int:
    return time.time_ns() // 1000
