"""Safety drills on the real processes: a router, the controller with its simulated cell and the edge runtime, each
in its own process on loopback, as an integrator would run them when commissioning a cell.

    gesturelink drill freeze --trials 10 --json runs/drill-freeze.json   # SIGSTOP the runtime while the arm moves
    gesturelink drill flood --holds 12 --flood 10000 --json runs/drill-flood.json

freeze: the arm fetches or returns a tool for station s1; at a random moment of the motion the station's runtime is
frozen (SIGSTOP: what a hung process, a frozen box or a pulled cable look like from the network). Measured: time
from the freeze to the controller's deadman hold, and how far the grasp point travelled after the freeze (from the
cobot's state stream at 50 Hz, interpolated at the freeze). Then SIGCONT and an operator's resume.

flood: another session floods one station's gesture key with valid events while station s1's own publisher (the
runtime's StationBus, hold lane and all) sends CROSS; measured: how many holds the controller applied and how long
after publication, from its action log.

The runtime streams a still sensor with no hand in view (a recording of "no hand" frames): it heartbeats as it would
on the floor, but performs no gesture that could move the arm on its own during the drill.
"""

from __future__ import annotations

import json
import logging
import os
import random
import signal
import subprocess
import sys
import threading
import time
from contextlib import ExitStack
from pathlib import Path
from typing import Any, Callable

import numpy as np
import zenoh

from edge import bus, vocabulary, wire
from edge.rig.harness import ControllerSpec, LocalCell, RuntimeSpec
from edge.rig.processes import Children, free_port
from edge.errors import GesturelinkError
from edge.runtime import recording
from edge.runtime.publish import PublishConfig, StationBus

log = logging.getLogger(__name__)

CELL, COBOT, STATION = "cell1", "arm1", "s1"


class DrillError(GesturelinkError):
    exit_code = 1


def _now_us() -> int:
    return time.time_ns() // 1000


def _wait(pred: Callable[[], Any], timeout_s: float, what: str, kids: Children | None = None) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if kids is not None:
            kids.check()
        got = pred()
        if got:
            return got
        time.sleep(0.005)
    raise DrillError(f"drill: {what} within {timeout_s:g} s")


def still_sensor(path: Path, seconds: float, rate_hz: float = 50.0) -> Path:
    """A recording of a sensor that sees no hand, for `seconds`: heartbeats without gestures."""
    header = recording.make_header({"type": "drill", "what": "no hand in view"}, rate_hz)
    step = round(1e6 / rate_hz)
    lines = [json.dumps(header)] + [json.dumps({"t_us": i * step, "joints": None})
                                    for i in range(int(seconds * rate_hz))]
    path.write_text("\n".join(lines) + "\n")
    return path


class Cell:
    """The local cell (edge.rig.harness) for station s1: router, controller and runtime processes, and this
    process's own session on the router, following the cobot's state and events as they arrive."""

    def __init__(self, out: Path, seconds: float, state_period_s: float = 0.02):
        self.out, self.seconds, self.state_period_s = out, seconds, state_period_s
        self.stack = ExitStack()
        self.states: list[wire.CobotState] = []
        self.events: list[wire.CobotEvent] = []
        self._lock = threading.Lock()
        self._seq = 0

    def __enter__(self) -> "Cell":
        try:
            return self._start()
        except BaseException:  # a process that died, a timeout, Ctrl-C: stop whatever was started, then say why
            self.__exit__(None, None, None)
            raise

    def _start(self) -> "Cell":
        state_key, event_key = (wire.cobot_key(CELL, COBOT, t) for t in ("state", "event"))
        lc = self.stack.enter_context(LocalCell(self.out, CELL, cap_s=self.seconds + 120, record=(state_key,
                                                                                                  event_key),
                                                live=True))
        self.kids, self.ep, self.session = lc.kids, lc.endpoint, lc.session
        self._lock = lc.recorder.lock
        lc.recorder.listen(self._sample)
        self.actions = self.out / "actions.jsonl"
        lc.start(ControllerSpec(cell=CELL, cobot=COBOT, action_log=self.actions, state_period_s=self.state_period_s))
        sensor = still_sensor(self.out / "still.jsonl", self.seconds)
        self.runtime = lc.start(RuntimeSpec(cell=CELL, station=STATION, input=sensor))
        self.keys = self.session.declare_publisher(wire.station_key(CELL, STATION, "keys"), encoding=bus.JSON,
                                                   express=True)
        _wait(lambda: self.keys.matching_status.matching and self.states, 60, "the controller did not come up",
              self.kids)
        _wait(lambda: "deadman armed for station s1" in (self.out / "logs" / "controller.log").read_text(), 30,
              "no heartbeat from the runtime reached the controller", self.kids)
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stack.close()  # a frozen runtime is continued before it is stopped (edge.rig.processes)

    def _sample(self, key: str, payload: bytes, arrival_us: int) -> None:
        kind = wire.CobotState if key.endswith("/state") else wire.CobotEvent
        msg = wire.decode(kind, payload, key)
        (self.states if kind is wire.CobotState else self.events).append(msg)  # under the recorder's lock

    def key(self, action: str, tool: int | None = None) -> int:
        self._seq += 1
        cmd = wire.CobotCommand(seq=self._seq, cell=CELL, cobot=COBOT, action=action, tool=tool, station=STATION,
                                origin="keyboard", issued_time_us=_now_us())
        self.keys.put(cmd.to_bytes())
        return self._seq

    def state(self) -> wire.CobotState:
        with self._lock:
            return self.states[-1]

    def event_after(self, t_us: int, kind: str, prefix: str = "") -> wire.CobotEvent | None:
        with self._lock:
            return next((e for e in self.events if e.time_us >= t_us and e.event == kind
                         and (e.reason or "").startswith(prefix)), None)

    def tcp_at(self, t_us: int) -> np.ndarray:
        """The grasp point at `t_us`, interpolated between the two states around it."""
        with self._lock:
            states = [s for s in self.states if s.tcp_m is not None]
        before = max((s for s in states if s.time_us <= t_us), key=lambda s: s.time_us)
        after = min((s for s in states if s.time_us >= t_us), key=lambda s: s.time_us, default=before)
        if after.time_us == before.time_us:
            return np.asarray(before.tcp_m)
        w = (t_us - before.time_us) / (after.time_us - before.time_us)
        return (1 - w) * np.asarray(before.tcp_m) + w * np.asarray(after.tcp_m)


def _moving_fast(cell: Cell, min_speed_m_s: float = 0.05) -> bool:
    with cell._lock:
        recent = [s for s in cell.states[-6:] if s.tcp_m is not None]
    if len(recent) < 2 or recent[-1].mode != "moving":
        return False
    dt = (recent[-1].time_us - recent[0].time_us) / 1e6
    return dt > 0 and np.linalg.norm(np.subtract(recent[-1].tcp_m, recent[0].tcp_m)) / dt >= min_speed_m_s


def freeze(trials: int, out: Path, seed: int = 0, echo: Callable[[str], None] = print) -> dict[str, Any]:
    rng = random.Random(seed)
    rows = []
    with Cell(out, seconds=60 + 25 * trials) as cell:
        tool_out = False
        for trial in range(trials):
            if cell.state().mode == "idle":  # give the arm a task for s1: fetch tool 2 there, or take it back
                cell.key("return" if tool_out else "fetch", None if tool_out else 2)
                tool_out = not tool_out
            _wait(lambda: _moving_fast(cell), 60, "the arm did not move for s1", cell.kids)
            time.sleep(rng.uniform(0.1, 0.6))
            t_freeze = _now_us()
            os.kill(cell.runtime.proc.pid, signal.SIGSTOP)
            held = _wait(lambda: cell.event_after(t_freeze, "held", "deadman"), 5, "no deadman hold", cell.kids)
            _wait(lambda: cell.state().time_us > held.time_us + 200_000, 5, "no state after the hold")
            moved = float(np.linalg.norm(cell.tcp_at(cell.state().time_us) - cell.tcp_at(t_freeze)))
            os.kill(cell.runtime.proc.pid, signal.SIGCONT)
            time.sleep(0.3)  # heartbeats flow again; the hold stays until the resume
            t_resume = _now_us()
            cell.key("resume")
            _wait(lambda: cell.event_after(t_resume, "resumed"), 5, "the resume was not taken", cell.kids)
            rows.append({"trial": trial, "hold_ms": (held.time_us - t_freeze) / 1e3, "moved_mm": moved * 1e3,
                         "reason": held.reason})
            echo(f"trial {trial}: held {rows[-1]['hold_ms']:.0f} ms after the freeze, the grasp point moved "
                 f"{rows[-1]['moved_mm']:.1f} mm after it ({held.reason})")
        cell.kids.check()
    lat = np.asarray([r["hold_ms"] for r in rows])
    moved = np.asarray([r["moved_mm"] for r in rows])
    return {"drill": "freeze", "trials": trials, "hold_ms": _pct(lat), "moved_mm": _pct(moved), "rows": rows}


def flood(holds: int, n_flood: int, out: Path, flooded: str = "s2", echo: Callable[[str], None] = print
          ) -> dict[str, Any]:
    with Cell(out, seconds=120) as cell, \
            StationBus(bus.ZenohConfig(mode="client", connect=[cell.ep]), CELL, STATION, PublishConfig()) as genuine:
        _wait(lambda: genuine.matched, 10, "the genuine station found no subscriber")
        key = wire.station_key(CELL, flooded, "gesture")
        # the flooder is another session in its own process, as an attacker's or a faulty box's would be
        flooder = start_flooder(connect=cell.ep, key=key, n=n_flood)
        t0 = _now_us()
        sent = []
        for i in range(holds):
            ev = _event(STATION, 50_000 + i, "CROSS")
            genuine.publish_gesture(ev)
            sent.append(ev)
            time.sleep(0.02)
        if flooder.wait(60) != 0:
            raise DrillError(f"drill: the flooding process exited with status {flooder.returncode}")
        flood_s = (_now_us() - t0) / 1e6

        def applied() -> dict[int, int]:
            found = {}
            for line in cell.actions.read_text().splitlines():
                rec = json.loads(line)
                if rec["kind"] == "command" and rec.get("action") == "hold" and rec.get("station") == STATION:
                    found[rec["cause_seq"]] = rec["t_us"]
            return found

        try:
            _wait(lambda: len(applied()) >= holds, 30, "not every hold was applied")
        except DrillError:
            pass
        done = applied()
        cell.kids.check()
    lat = np.asarray([(done[e.seq] - e.published_time_us) / 1e3 for e in sent if e.seq in done])
    result = {"drill": "flood", "flooded_key": key, "flood": n_flood, "flood_s": flood_s, "holds": holds,
              "applied": len(lat), "hold_ms": _pct(lat)}
    echo(f"{len(lat)} of {holds} holds applied during a {n_flood}-message flood on {key} ({flood_s:.2f} s); "
         f"publication to applied: {_fmt(result['hold_ms'])}")
    return result


def _event(station: str, seq: int, label: str) -> wire.GestureEvent:
    now = _now_us()
    return wire.GestureEvent(seq=seq, cell=CELL, station=station, label=label,
                             category=vocabulary.category(label).value, score=0.9, threshold=0.5, onset_frame=0,
                             onset_time_us=0, detection_frame=1, detection_time_us=0, published_time_us=now,
                             model_id="drill", model_sha256="0" * 64)


def _pct(a: np.ndarray) -> dict[str, float]:
    if not len(a):
        return {}
    p = np.percentile(a, (50, 99))
    return {"p50": round(float(p[0]), 2), "p99": round(float(p[1]), 2), "max": round(float(a.max()), 2)}


def _fmt(p: dict[str, float]) -> str:
    return ", ".join(f"{k} {v:g}" for k, v in p.items()) + " ms" if p else "none"


def status_cost(minutes: float, calls: int = 200, echo: Callable[[str], None] = print) -> dict[str, Any]:
    """The controller's status reply, prepared after `minutes` of timer history at its 240 Hz loop rate (the
    stages it times, filled with durations like its own), timed over `calls` calls."""
    from edge.controller.config import ControllerConfig
    from edge.controller.service import ControllerService

    cfg = ControllerConfig(zenoh=bus.ZenohConfig(listen=[f"tcp/127.0.0.1:{free_port()}"]))
    rng = np.random.default_rng(0)
    with ControllerService(cfg) as svc:
        n = int(240 * 60 * minutes)
        for stage in ("receive", "act", "publish"):
            for d in rng.gamma(2.0, 2e-4, n):
                svc.timer.add(stage, float(d))
        for d in rng.gamma(2.0, 2e-3, int(20 * 60 * minutes)):
            svc.timer.add("input_age", float(d))
        costs = []
        for _ in range(calls):
            t = time.perf_counter()
            svc._prepare_status()
            costs.append((time.perf_counter() - t) * 1e3)
    result = {"drill": "status", "minutes": minutes, "samples_per_stage": n, "calls": calls,
              "status_ms": _pct(np.asarray(costs))}
    echo(f"status reply after {minutes:g} min of history ({n} samples per stage): {_fmt(result['status_ms'])}")
    return result


def start_flooder(**args: Any) -> subprocess.Popen:
    """The flooding process (`_flood_main`'s arguments), started and ready: it floods from the next instant."""
    proc = subprocess.Popen([sys.executable, "-m", "edge.rig.drill", json.dumps(args)], stdout=subprocess.PIPE,
                            text=True)
    assert proc.stdout is not None
    if proc.stdout.readline().strip() != "ready":
        proc.kill()
        raise DrillError("drill: the flooding process did not start")
    return proc


def _flood_main(connect: str, key: str, n: int, priority: str = "data", label: str = "ONE", pad: int = 0,
                seconds: float = 0.0) -> None:
    """The flooding process: connect (`connect` is an endpoint or a client config file, for a role's credentials),
    say "ready", then put `n` valid events on `key` as fast as it can (or keep going for `seconds`), at `priority`
    (a zenoh.Priority name), each padded with `pad` bytes of JSON whitespace (still a valid event, if anyone parsed
    it)."""
    station = key.split("/")[2]
    cfg = (bus.ZenohConfig(config_file=Path(connect)) if connect.endswith(".json5")
           else bus.ZenohConfig(mode="client", connect=[connect]))
    with bus.open_session(cfg) as session:
        pub = session.declare_publisher(key, encoding=bus.JSON, priority=getattr(zenoh.Priority, priority.upper()))
        deadline = time.monotonic() + 10
        while not pub.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.01)
        print("ready", flush=True)
        padding, end, i = b" " * pad, time.monotonic() + seconds, 0
        while i < n or time.monotonic() < end:
            pub.put(padding + _event(station, 100_000 + i, label).to_bytes())
            i += 1
        time.sleep(0.2)  # let the last puts leave before the session closes


def write(result: dict[str, Any], path: Path | None) -> None:
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":  # the flooding process: its arguments as one JSON object (see `start_flooder`)
    _flood_main(**json.loads(sys.argv[1]))
