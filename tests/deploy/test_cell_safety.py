"""The safety contract on the real processes (router with the shipped access control, controller, runtime,
keyboard), as an integrator or an attacker holding one station's credentials meets it: a hold stays its station's
through a restart of that station's runtime; another station's traffic, of any priority, lane or size, never
delays a station's hold beyond the goal (p99 <= 100 ms); a frozen keyboard-only station is held by the deadman.

The hold latency bound is the safety goal itself (ARCHITECTURE.md, "Safety, in one place"): a few ms is typical
on loopback, so 100 ms leaves a wide margin for a loaded CI box while still failing the 0.3-2 s of a flood that
wins."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from edge import bus, wire
from edge.rig import drill
from edge.rig.processes import Children
from edge.runtime.publish import PublishConfig, StationBus
from tests.edge.netutil import wait_until

from .cell import CELL, Cell, Events, Keys, client, write_client

HOLD_GOAL_MS = 100.0
HOLDS = 20


def _log_count(cell: Cell, text: str) -> int:
    return cell.controller_log().count(text)


def test_a_manual_hold_stays_its_stations_through_a_restart_of_its_runtime(tmp_path):
    sensor = drill.still_sensor(tmp_path / "still.jsonl", 120)
    with Children(tmp_path / "logs") as kids:
        cell = Cell(tmp_path, kids)
        ctrl = cell.controller()
        with client(tmp_path, cell.ep, "monitor") as monitor:
            events = Events(monitor)
            assert wait_until(lambda: cell.controller_status(monitor) is not None, 60), ctrl.last_line()
            runtime = cell.runtime(sensor)
            assert wait_until(lambda: _log_count(cell, "deadman armed for station s1"), 60), runtime.last_line()
            s1, s2 = Keys(tmp_path, cell.ep, "s1"), Keys(tmp_path, cell.ep, "s2")
            s1.send("fetch", 2)
            events.wait("started", "s1")
            mark = events.mark()
            s1.send("hold")
            events.wait("held", "s1", mark)
            mark = events.mark()
            s2.send("resume")
            assert "still held" in events.wait("rejected", "s2", mark).reason

            runtime.proc.send_signal(signal.SIGINT)  # s1's runtime restarts: the hold must stay s1's
            assert runtime.proc.wait(30) == 0
            runtime.stopped = "stopped by the test"
            assert wait_until(lambda: _log_count(cell, "station s1 lost"), 10)
            cell.runtime(sensor, "runtime-again")
            assert wait_until(lambda: _log_count(cell, "deadman armed for station s1") >= 2, 60)
            mark = events.mark()
            s2.send("resume")
            rejected = events.wait("rejected", "s2", mark)
            assert "hold from s1" in rejected.reason and not events.find("resumed", after=mark), rejected.reason
            s1.send("resume")
            assert events.wait("resumed", "s1", mark).reason == "resume from s1"
            s1.close()
            s2.close()
        kids.check()


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError(f"no VmRSS for pid {pid}")


def _holds_during_a_flood(tmp_path: Path, **flood) -> tuple[np.ndarray, float, int]:
    """s1's runtime publisher sends HOLDS CROSS on its hold lane while edge-s2, with its own credentials, floods
    (drill.start_flooder's arguments); (publication to applied, ms, for each hold applied; the controller's RSS
    growth, MB, peak during the flood over before it; how many of s2's inputs the controller acted on)."""
    with Children(tmp_path / "logs") as kids:
        cell = Cell(tmp_path, kids)
        ctrl = cell.controller()
        with client(tmp_path, cell.ep, "monitor") as monitor:
            assert wait_until(lambda: cell.controller_status(monitor) is not None, 60), ctrl.last_line()
        s1_cfg = bus.ZenohConfig(config_file=write_client(tmp_path, cell.ep, "edge-s1"))
        with StationBus(s1_cfg, CELL, "s1", PublishConfig()) as s1:
            assert wait_until(lambda: s1._hold.matching_status.matching, 20)
            time.sleep(0.5)  # the controller settles after the new station's liveliness and heartbeats
            rss0 = peak = _rss_mb(ctrl.proc.pid)
            flooder = drill.start_flooder(connect=str(write_client(tmp_path, cell.ep, "edge-s2")), **flood)
            sent = []
            try:
                time.sleep(0.3)  # the flood is under way
                for i in range(HOLDS):
                    ev = drill._event("s1", 1000 + i, "CROSS")
                    s1.publish_gesture(ev)
                    sent.append(ev)
                    peak = max(peak, _rss_mb(ctrl.proc.pid))
                    time.sleep(0.05)
            finally:
                flooder.kill()
                flooder.wait(10)

            def applied() -> dict[int, int]:
                return {r["cause_seq"]: r["t_us"] for r in cell.logged("command")
                        if r.get("action") == "hold" and r.get("station") == "s1"}

            wait_until(lambda: len(applied()) == HOLDS, 10)
            peak = max(peak, _rss_mb(ctrl.proc.pid))
            done = applied()
            from_s2 = len([r for r in cell.logged("input") if r["station"] == "s2"])
        kids.check()
    lat = np.asarray([(done[e.seq] - e.published_time_us) / 1e3 for e in sent if e.seq in done])
    print(f"{len(lat)} of {HOLDS} holds applied, ms: p50 {np.percentile(lat, 50):.1f} p99 "
          f"{np.percentile(lat, 99):.1f} max {lat.max():.1f}; controller RSS {rss0:.0f} -> peak {peak:.0f} MB; "
          f"{from_s2} inputs of s2 acted on")
    assert len(lat) == HOLDS, f"{HOLDS - len(lat)} of s1's holds never applied"
    return lat, peak - rss0, from_s2


@pytest.mark.parametrize("lane, label", [("gesture", "ONE"), ("hold", "CROSS")])
def test_another_stations_real_time_flood_never_delays_a_hold(tmp_path, lane, label):
    """edge-s2 floods its own gesture key, or its own hold lane with CROSS, at REAL_TIME, as the ACL lets it."""
    lat, _, from_s2 = _holds_during_a_flood(tmp_path, key=wire.station_key(CELL, "s2", lane), n=0, seconds=4.0,
                                            priority="real_time", label=label)
    assert np.percentile(lat, 99) <= HOLD_GOAL_MS
    assert from_s2 > 100  # the flood did reach the controller, which took it within s2's budget


def test_oversized_payloads_from_another_station_neither_delay_a_hold_nor_grow_the_controller(tmp_path):
    """40 valid events padded to 10 MB on edge-s2's gesture key (REAL_TIME): refused by size, never parsed."""
    lat, growth_mb, _ = _holds_during_a_flood(tmp_path, key=wire.station_key(CELL, "s2", "gesture"), n=40,
                                           pad=10_000_000, priority="real_time")
    assert np.percentile(lat, 99) <= HOLD_GOAL_MS
    assert growth_mb < 64, f"the controller grew {growth_mb:.0f} MB"


def test_a_frozen_keyboard_only_station_is_held_within_the_deadman(tmp_path):
    script = tmp_path / "keys.txt"
    script.write_text("0 1\n0.2 g\n")
    with Children(tmp_path / "logs") as kids:
        cell = Cell(tmp_path, kids)
        ctrl = cell.controller()
        with client(tmp_path, cell.ep, "monitor") as monitor:
            events = Events(monitor)
            assert wait_until(lambda: cell.controller_status(monitor) is not None, 60), ctrl.last_line()
            keyboard = cell.keyboard(script, "s2")
            events.wait("started", "s2", timeout_s=60)
            time.sleep(0.3)  # the arm is on its way to s2
            mark, t_freeze = events.mark(), time.time_ns() // 1000
            keyboard.proc.send_signal(signal.SIGSTOP)
            try:
                held = events.wait("held", "s2", mark, timeout_s=12)
            finally:
                keyboard.proc.send_signal(signal.SIGCONT)
            after_ms = (held.time_us - t_freeze) / 1e3
            print(f"held {after_ms:.0f} ms after the keyboard froze: {held.reason}")
            # the deadman is 250 ms; the liveliness lease, what held it before, is about 8.8 s
            assert after_ms < 1500 and held.reason.startswith("deadman"), (after_ms, held.reason)
        kids.check()
