"""The words an operator reads, written once: what was recognised, what the controller commanded, what the cobot
does. The operator display, the labels on the cell's GIF and the demo's timeline all say it the same way.

    gesture("TWO", 0.949)                 -> "TWO 0.95"
    task(cmd)                             -> "fetch tool 2 -> s1"  (a CobotCommand)
    task_words("return", 2, "s1")         -> "return tool 2 from s1"  (the robot's Skill words itself so too)
    mode("moving", "fetch tool 2 -> s1")  -> "moving: fetch tool 2 -> s1"
"""

from __future__ import annotations

from edge import wire


def gesture(label: str, score: float) -> str:
    return f"{label} {score:.2f}"


def task_words(action: str, tool: int | None, station: str | None) -> str:
    """A task for the arm, whoever names it: the controller's command, its events' reasons, the robot's state."""
    if action == "fetch":
        return f"fetch tool {tool} -> {station}"
    if action == "return":
        if tool is None:  # the grammar resolves it (the tool at the station), the robot takes the one in hand
            return f"return the tool from {station}" if station else "return the tool in hand"
        return f"return tool {tool}" + (f" from {station}" if station else "")
    return action


def task(cmd: wire.CobotCommand | None) -> str:
    return "-" if cmd is None else task_words(cmd.action, cmd.tool, cmd.station)


def mode(mode: str, task: str | None) -> str:
    return f"{mode}: {task}" if task else mode
