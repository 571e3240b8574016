"""The protective hold with the real processes (router, controller with its cell, runtime): a frozen runtime is held
by the deadman, a flood never keeps a hold from being applied, and a router killed mid-task holds the arm, comes
back, and nothing sent during the outage runs late. Figures come from `gesturelink drill`; here only outcomes."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
from pathlib import Path

from edge.rig import drill
from edge.rig.processes import wait_for_port
from tests.edge.netutil import wait_until


def test_a_frozen_runtime_is_held_by_the_deadman(tmp_path):
    result = drill.freeze(2, tmp_path, echo=lambda line: None)
    assert [r["reason"].startswith("deadman: station s1 silent for") for r in result["rows"]] == [True, True]


def test_every_hold_is_applied_during_a_flood_from_another_session(tmp_path):
    result = drill.flood(12, 10_000, tmp_path, "s2", echo=lambda line: None)
    assert result["applied"] == 12


def test_a_flood_on_the_same_station_key_cannot_push_its_holds_out(tmp_path):
    result = drill.flood(12, 10_000, tmp_path, "s1", echo=lambda line: None)
    assert result["applied"] == 12


def _log(cell: drill.Cell) -> list[dict]:
    return [json.loads(line) for line in cell.actions.read_text().splitlines()]


def test_router_killed_mid_task_holds_the_arm_and_nothing_from_the_outage_runs_late(tmp_path):
    with drill.Cell(tmp_path, seconds=120) as cell:
        cell.key("fetch", 2)
        assert wait_until(lambda: drill._moving_fast(cell), 30)
        router = cell.kids.children[0]
        router.proc.send_signal(signal.SIGKILL)
        router.proc.wait(10)
        router.stopped = "killed by the test"
        assert wait_until(lambda: any(r["kind"] == "command" and r.get("action") == "hold" for r in _log(cell)), 10)
        lost_seq = cell.key("fetch", 3)  # sent into the outage: must never run, not even after reconnection
        port = int(cell.ep.rsplit(":", 1)[1])
        back = cell.kids.start("router-again", ["router", "--listen", cell.ep])
        wait_for_port(port, back, cell.kids, 30)
        controller_log = tmp_path / "logs" / "controller.log"
        assert wait_until(lambda: controller_log.read_text().count("station s1 alive") >= 2, 30)
        assert wait_until(lambda: cell.keys.matching_status.matching, 30)
        assert wait_until(lambda: controller_log.read_text().count("deadman armed for station s1") >= 2, 10)
        seq = cell.key("resume")
        assert wait_until(lambda: any(r["kind"] == "event" and r.get("event") == "resumed" for r in _log(cell)), 10)
        inputs = [r["seq"] for r in _log(cell) if r["kind"] == "input" and r["origin"] == "keyboard"]
        assert lost_seq not in inputs and seq in inputs
        assert os.kill(cell.runtime.proc.pid, 0) is None  # the runtime reconnected by itself and still runs
        cell.kids.check()


def _drill(tmp_path, env=None):
    return subprocess.Popen([sys.executable, "-m", "edge.cli", "drill", "freeze", "--trials", "1", "--out",
                             str(tmp_path / "drill")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, **(env or {})})


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] == "Z"  # exited, not yet reaped


def _without_the_cell_extra(tmp_path) -> dict[str, str]:
    """An environment whose pybullet import fails as it does on a box without the cell extra."""
    shadow = tmp_path / "no-cell-extra"
    shadow.mkdir(exist_ok=True)
    (shadow / "pybullet.py").write_text("raise ModuleNotFoundError(\"No module named 'pybullet'\", name='pybullet')\n")
    return {"PYTHONPATH": f"{shadow}:{os.environ.get('PYTHONPATH', '')}"}


def test_the_controller_without_the_cell_extra_says_so_before_joining_the_bus(tmp_path):
    r = subprocess.run([sys.executable, "-m", "edge.cli", "controller", "--listen", "tcp/127.0.0.1:0"],
                       capture_output=True, text=True, timeout=60, env={**os.environ, **_without_the_cell_extra(tmp_path)})
    assert r.returncode == 2 and "needs the cell extra" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert "Opening Zenoh session" not in r.stderr


def test_drill_without_the_cell_extra_says_so_starts_nothing_and_exits(tmp_path):
    proc = _drill(tmp_path, _without_the_cell_extra(tmp_path))
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 2 and "needs the cell extra" in err and "Traceback" not in err, err
    assert "Started" not in err  # checked before any process or session: nothing to leave behind


def test_sigint_while_the_drill_starts_its_cell_stops_every_process_and_exits(tmp_path):
    proc = _drill(tmp_path)
    err: list[str] = []
    threading.Thread(target=lambda: err.extend(proc.stderr), daemon=True).start()
    try:
        assert wait_until(lambda: any("Started runtime" in ln for ln in err), 60), err
        pids = [int(m) for ln in err for m in re.findall(r"Started \w+ \(pid (\d+)\)", ln)]
        assert len(pids) == 3  # router, controller, runtime
        proc.send_signal(signal.SIGINT)
        assert proc.wait(30) != 0
        assert wait_until(lambda: all(_gone(p) for p in pids), 10), [p for p in pids if not _gone(p)]
    finally:
        if proc.poll() is None:
            proc.kill()
