"""What the display costs the edge box: the runtime's CPU with and without its hand stream, and the stream's bytes.

    gesturelink rig display-cost --seconds 30 --repeats 2 --json runs/display-cost.json

Each run starts `gesturelink run --source synthetic --speed 1` (the synthetic operator in real time, 50 Hz, the
shipped model) as its own process, listening on loopback, with a subscriber on its hand key in this process (a
publisher with no subscriber sends nothing, so the stream is only paid for when someone watches). After a warm-up,
the runtime's CPU time (user + system, all its threads, from /proc) is read over a fixed window of wall time, and
the hand key's payload bytes and messages are counted over the same window. Runs alternate with and without
--hand-stream, so a drift of the machine's load falls on both.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

from edge import bus, wire
from edge.rig.processes import free_port

TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")
WARMUP_S = 5.0  # model loaded, first windows run, allocations settled


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process so far, all threads (/proc/<pid>/stat fields 14 and 15)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) * TICK_S


def one_run(hand: bool, seconds: float, model: Path, port: int) -> dict[str, Any]:
    ep = f"tcp/127.0.0.1:{port}"
    args = [sys.executable, "-m", "edge.cli", "run", "--source", "synthetic", "--speed", "1", "--seed", "0",
            "--cell", "c1", "--station", "s1", "--listen", ep, "--model", str(model)] + (["--hand-stream"] * hand)
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    counted = {"bytes": 0, "messages": 0}
    lock, counting = threading.Lock(), threading.Event()

    def on_hand(sample) -> None:  # only counts: no work in a Zenoh callback
        if counting.is_set():
            with lock:
                counted["bytes"] += len(sample.payload)
                counted["messages"] += 1

    try:
        time.sleep(1.0)  # the runtime's listener up before we connect (the session retries, but keeps it simple)
        with bus.open_session(bus.ZenohConfig(mode="peer", connect=[ep])) as session, \
                session.declare_subscriber(wire.station_key("c1", "s1", "hand"), on_hand):
            time.sleep(WARMUP_S)
            if proc.poll() is not None:
                raise RuntimeError(f"the runtime exited with status {proc.returncode}: {' '.join(args)}")
            before, t0 = cpu_s(proc.pid), time.monotonic()
            counting.set()
            time.sleep(seconds)
            counting.clear()
            after, wall = cpu_s(proc.pid), time.monotonic() - t0
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return {"hand_stream": hand, "wall_s": round(wall, 2),
            "cpu_percent_of_one_core": round(100 * (after - before) / wall, 2),
            "hand_bytes_per_s": round(counted["bytes"] / wall, 1),
            "hand_messages_per_s": round(counted["messages"] / wall, 2),
            "hand_bytes_per_message": round(counted["bytes"] / max(1, counted["messages"]), 1)}


def measure(seconds: float, repeats: int, model: Path) -> dict[str, Any]:
    """`repeats` runs without and with the hand stream, alternating; their figures and the means."""
    runs = [one_run(hand, seconds, model, free_port()) for _ in range(repeats) for hand in (False, True)]
    mean = lambda hand, k: sum(r[k] for r in runs if r["hand_stream"] == hand) / repeats  # noqa: E731
    return {"seconds": seconds, "repeats": repeats, "model": str(model), "cpus": os.cpu_count(), "runs": runs,
            "cpu_percent_without": round(mean(False, "cpu_percent_of_one_core"), 2),
            "cpu_percent_with": round(mean(True, "cpu_percent_of_one_core"), 2),
            "hand_bytes_per_s": round(mean(True, "hand_bytes_per_s"), 1),
            "hand_messages_per_s": round(mean(True, "hand_messages_per_s"), 2)}


def lines(result: dict[str, Any]) -> list[str]:
    """What each run measured, and the means."""
    out = [f"hand stream {'on ' if r['hand_stream'] else 'off'}: runtime CPU {r['cpu_percent_of_one_core']:5.2f} % "
           f"of one core over {r['wall_s']:.0f} s; hand key {r['hand_bytes_per_s']:7.1f} B/s, "
           f"{r['hand_messages_per_s']:.2f} msg/s" for r in result["runs"]]
    return out + [f"mean: CPU {result['cpu_percent_without']:.2f} % without, {result['cpu_percent_with']:.2f} % with "
                  f"the hand stream; {result['hand_bytes_per_s']:.0f} B/s ({result['hand_messages_per_s']:.1f} msg/s) "
                  "on the key"]
