"""Run skills on the simulated cell directly (no controller, no Zenoh) and time them: a smoke test of the cell and
the source of its motion figures.

    gesturelink cell demo --tool 2 --station s1 --record runs/cell.gif
"""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np

from edge.cell.config import SimCellConfig
from edge.cell.robot import Skill
from edge.cell.sim import SimCell, tool_error_m

log = logging.getLogger(__name__)


def fetch_and_return(cfg: SimCellConfig, tool: int, station: str, max_s: float = 120.0) -> dict[str, Any]:
    """Fetch `tool` to `station`, return it, and report each skill's simulated and wall time, the tool's final
    distance from its slot and the arm's distance from home."""
    cell = SimCell(cfg)  # the sim itself, not any Robot: the figures are the simulated arm's
    rows = []
    try:
        for skill in (Skill("fetch", tool, station), Skill("return", tool, station)):
            rows.append(_timed(cell, skill, max_s))
        result = {"skills": rows, "slot_error_mm": round(1000 * tool_error_m(cell, tool), 2),
                  "home_error_rad": round(float(np.max(np.abs(cell.arm.joints() - cfg.home_joints_rad))), 4),
                  "tool_at": cell.state().tool_at, "joint_speed_limit_rad_s": cfg.joint_speed_limit_rad_s}
    finally:
        cell.close()
    return result


def _timed(cell: SimCell, skill: Skill, max_s: float) -> dict[str, Any]:
    t0, w0, events = cell.time_s, time.perf_counter(), {}
    cell.start(skill)
    while cell.time_s - t0 < max_s:
        for report in cell.step(cell.cfg.time_step_s):
            events[report.kind] = round(report.time_s - t0, 3)
            if report.kind == "failed":
                return {"skill": skill.describe(), "failed": report.reason, **events}
        if "done" in events:
            break
    return {"skill": skill.describe(), "sim_s": round(cell.time_s - t0, 3),
            "wall_s": round(time.perf_counter() - w0, 3), **events}


def format_result(result: dict[str, Any]) -> str:
    lines = []
    for row in result["skills"]:
        if "failed" in row:
            lines.append(f"{row['skill']:<22} FAILED: {row['failed']}")
            continue
        goal = "delivered" if "delivered" in row else "returned"
        lines.append(f"{row['skill']:<22} {goal} at {row.get(goal, float('nan')):6.2f} s, "
                     f"done at {row['sim_s']:6.2f} s simulated, {row['wall_s']:5.2f} s wall")
    lines.append(f"tool {result['tool_at']}; slot error {result['slot_error_mm']} mm; "
                 f"arm {result['home_error_rad']} rad from home; "
                 f"joint speed limit {result['joint_speed_limit_rad_s']} rad/s")
    return "\n".join(lines)
