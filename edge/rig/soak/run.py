"""`make soak`: the whole pipeline for N minutes at real time, each part in its own process, and an independent
count of everything on the bus.

    router      gesturelink router --listen tcp/127.0.0.1:<free port>
    controller  gesturelink controller --mode client ... --action-log OUT/actions.jsonl   (the pybullet cell inside)
    runtime     gesturelink run --config OUT/runtime.toml       (station s1: a synthetic hand at real time, all 17
                gestures at random, scores on; what it recognises goes to the controller like any station's input)
    operator    python -m edge.rig.soak.operator OUT/operator.json  (station s2: fetch, keep, return, again, by keyboard
                commands; it confirms the holds the runtime's station makes)
    soak        this process: the independent subscriber (edge.rig.soak.monitor), RSS and CPU of every process and the
                status queries every 10 s

The run fails on any gap or duplicate on any key, any lost command (sent and never seen on the bus, seen and never
answered, accepted and never done) or RSS growth past the bound after warm-up; it writes OUT/summary.json and
OUT/soak.png (RSS and latency over time).
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import zenoh

from edge import bus, wire
from edge.rig.processes import Child, Children, DemoError, start_router, wait_ready
from edge.errors import GesturelinkError
from edge.rig.soak.config import SoakConfig
from edge.rig.soak.monitor import Monitor
from edge.rig.soak.operator import OperatorJob
from edge.rig.soak.procstat import CpuMeter, sample
from edge.rig.soak.summary import picture, summarise

log = logging.getLogger(__name__)


def run(cfg: SoakConfig, echo: Callable[[str], None] = print) -> dict[str, Any]:
    """Run the soak; the summary (also written to OUT/summary.json) says whether it passed and why not."""
    if not cfg.model.is_file():
        raise GesturelinkError(f"{cfg.model}: model not found (--model PATH)")
    cfg.out.mkdir(parents=True, exist_ok=True)
    monitor = Monitor(cfg.cell, cfg.cobot)
    timeline: list[dict[str, Any]] = []
    failures: list[str] = []
    kids = Children(cfg.out / "logs", cfg.stop_timeout_s)
    status_end: dict[str, Any] = {}
    try:
        with kids:
            status_end = _system(cfg, kids, monitor, timeline, echo)
    except DemoError as e:
        failures.append(str(e))
    except KeyboardInterrupt:
        failures.append("interrupted")
    operator = _read_json(cfg.out / "operator-report.json")
    summary = summarise(cfg, kids, monitor, timeline, operator, status_end, failures)
    (cfg.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    picture(cfg.out / "soak.png", timeline)
    return summary


def _system(cfg: SoakConfig, kids: Children, monitor: Monitor, timeline: list, echo) -> dict[str, Any]:
    run_s = cfg.minutes * 60
    cap = f"{run_s + 600:g}"  # an orphaned process still ends
    started = time.monotonic()
    router, endpoint = start_router(kids, cfg.startup_timeout_s, cap)
    echo(f"[{time.monotonic() - started:6.1f} s] router up on {endpoint}")
    inbox, alive = bus.BoundedInbox(65536), bus.BoundedInbox(256)
    with ExitStack() as stack:
        session = stack.enter_context(bus.open_session(bus.ZenohConfig(mode="client", connect=[endpoint])))
        everything = f"{wire.ROOT}/{cfg.cell}/**"
        log.info("Declaring subscriber on '%s' (the independent count)", everything)
        stack.enter_context(session.declare_subscriber(everything, inbox))
        stack.enter_context(session.liveliness().declare_subscriber(f"{wire.ROOT}/{cfg.cell}/*/alive", alive,
                                                                    history=True))
        up: set[str] = set()
        pump = _pump(monitor, inbox, alive, up)
        controller = kids.start("controller", ["controller", "--cell", cfg.cell, "--cobot", cfg.cobot, "--mode",
                                               "client", "--connect", endpoint, "--action-log",
                                               str(cfg.out / "actions.jsonl"), "--duration", cap])
        state_key = wire.cobot_key(cfg.cell, cfg.cobot, "state")
        _wait(lambda: monitor.keys.get(state_key) is not None, controller, kids, pump, cfg.startup_timeout_s)
        echo(f"[{time.monotonic() - started:6.1f} s] controller and cell up (pid {controller.proc.pid})")
        runtime = kids.start("runtime", ["run", "--config", str(_runtime_toml(cfg, endpoint))])
        _wait(lambda: cfg.station in up, runtime, kids, pump, cfg.startup_timeout_s)
        echo(f"[{time.monotonic() - started:6.1f} s] edge runtime up at {cfg.station} (pid {runtime.proc.pid})")
        job = _operator_job(cfg, endpoint, run_s)
        operator = kids.start("operator", [str(job)], may_exit=True, module="edge.rig.soak.operator")
        _wait(lambda: cfg.operator.station in up, operator, kids, pump, cfg.startup_timeout_s)
        echo(f"[{time.monotonic() - started:6.1f} s] operator up at {cfg.operator.station} (pid {operator.proc.pid});"
             f" soaking for {cfg.minutes:g} min")
        _soak(cfg, session, kids, pump, timeline, operator, echo)
        status = _statuses(cfg, session)
        for _ in range(20):  # what is still in flight
            pump(0.05)
        monitor.inbox_drops = inbox.drops
    return status


def _pump(monitor: Monitor, inbox: bus.BoundedInbox, alive: bus.BoundedInbox, up: set[str]):
    def pump(timeout_s: float) -> None:
        for key, _, kind in alive.drain():
            station = key.split("/")[2]
            (up.add if kind == zenoh.SampleKind.PUT else up.discard)(station)
        first = inbox.get(timeout_s)
        for key, payload, _ in ([first] if first else []) + inbox.drain():
            monitor.message(key, payload)
    return pump


def _wait(ready: Callable[[], bool], child: Child, kids: Children, pump, timeout_s: float) -> None:
    wait_ready(ready, child, kids, pump, timeout_s)


def _soak(cfg: SoakConfig, session: zenoh.Session, kids: Children, pump, timeline: list, operator: Child,
          echo) -> None:
    """Until the operator has finished (its duration, then what it still waits for); sample every period."""
    t0 = time.monotonic()
    meters: dict[str, CpuMeter] = {}
    next_sample = t0
    limit = t0 + cfg.minutes * 60 + cfg.operator.task_timeout_s + 60
    while operator.proc.poll() is None and time.monotonic() < limit:
        pump(0.05)
        kids.check()
        if time.monotonic() >= next_sample:
            next_sample += cfg.sample_every_s
            timeline.append(_sample(cfg, session, kids, meters, time.monotonic() - t0))
            row = timeline[-1]
            echo(f"[{row['t_s'] / 60:5.1f} min] RSS MB " + "  ".join(f"{k} {v:.1f}" for k, v in row["rss_mb"].items()
                                                                      if v is not None))
    kids.check()
    timeline.append(_sample(cfg, session, kids, meters, time.monotonic() - t0))


def _sample(cfg: SoakConfig, session: zenoh.Session, kids: Children, meters: dict[str, CpuMeter],
            t_s: float) -> dict[str, Any]:
    pids = {c.name: c.proc.pid for c in kids.children if c.proc.poll() is None} | {"soak": os.getpid()}
    row: dict[str, Any] = {"t_s": round(t_s, 1), "rss_mb": {}, "cpu_percent": {}}
    now = time.monotonic()
    for name, pid in pids.items():
        s = sample(pid)
        row["rss_mb"][name] = None if s is None else round(s.rss_mb, 2)
        pct = None if s is None else meters.setdefault(name, CpuMeter()).percent(now, s)
        row["cpu_percent"][name] = None if pct is None else round(pct, 1)
    row["latency_ms"] = {name: reply.get("latency_ms", {}) for name, reply in _statuses(cfg, session).items()}
    return row


def _statuses(cfg: SoakConfig, session: zenoh.Session) -> dict[str, Any]:
    out = {}
    for name, key in (("runtime", wire.station_key(cfg.cell, cfg.station, "status")),
                      ("controller", wire.cobot_key(cfg.cell, cfg.cobot, "status"))):
        replies = bus.query_json(session, key, timeout_s=2.0)
        out[name] = replies[0] if replies else {}
    return out


def _runtime_toml(cfg: SoakConfig, endpoint: str) -> Path:
    path = cfg.out / "runtime.toml"
    path.write_text(f"""# written by gesturelink soak
[runtime]
cell = "{cfg.cell}"
station = "{cfg.station}"
model = {json.dumps(str(cfg.model))}
[runtime.source]
type = "synthetic"
seed = {cfg.seed}
speed = 1.0
[runtime.publish]
scores = true
wait_for_subscriber_s = 10.0
[runtime.zenoh]
mode = "client"
connect = ["{endpoint}"]
""")
    return path


def _operator_job(cfg: SoakConfig, endpoint: str, run_s: float) -> Path:
    job = OperatorJob(cell=cfg.cell, cobot=cfg.cobot, resume_station=cfg.station, connect=endpoint,
                      duration_s=run_s, report=cfg.out / "operator-report.json", operator=cfg.operator)
    path = cfg.out / "operator.json"
    path.write_text(job.model_dump_json(indent=1) + "\n")
    return path


def _read_json(path: Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
