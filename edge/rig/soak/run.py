"""`make soak`: the whole pipeline for N minutes at real time, each part in its own process, and an independent
count of everything on the bus.

    router      gesturelink router --listen tcp/127.0.0.1:<free port>
    controller  gesturelink controller --mode client ... --action-log OUT/actions.jsonl   (the pybullet cell inside)
    runtime     gesturelink run --source synthetic --scores ...     (station s1: a synthetic hand at real time, all 17
                gestures at random, scores on; what it recognises goes to the controller like any station's input)
    operator    python -m edge.rig.soak.operator OUT/operator.json  (station s2: fetch, keep, return, again, by
                keyboard commands; it confirms the holds the runtime's station makes)
    soak        this process: the independent subscriber (edge.rig.soak.monitor, fed by the harness's recorder), RSS
                and CPU of every process and the status queries every 10 s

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
from pathlib import Path
from typing import Any

import zenoh

from edge import bus, wire
from edge.rig.harness import ControllerSpec, DemoError, LocalCell, OperatorSpec, RuntimeSpec
from edge.rig.processes import Child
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
    cap = cfg.minutes * 60 + 600  # an orphaned process still ends
    cell = LocalCell(cfg.out, cfg.cell, cap, cfg.startup_timeout_s, cfg.stop_timeout_s, echo=echo)
    cell.recorder.listen(lambda key, payload, _: monitor.message(key, payload))
    status_end: dict[str, Any] = {}
    try:
        with cell:
            status_end = _system(cfg, cell, monitor, timeline, echo)
    except DemoError as e:
        failures.append(str(e))
    except KeyboardInterrupt:
        failures.append("interrupted")
    operator = _read_json(cfg.out / "operator-report.json")
    summary = summarise(cfg, cell.kids, monitor, timeline, operator, status_end, failures)
    (cfg.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    picture(cfg.out / "soak.png", timeline)
    return summary


def _system(cfg: SoakConfig, cell: LocalCell, monitor: Monitor, timeline: list, echo) -> dict[str, Any]:
    run_s = cfg.minutes * 60
    up = cell.recorder.alive
    controller = cell.start(ControllerSpec(cell=cfg.cell, cobot=cfg.cobot, action_log=cfg.out / "actions.jsonl"))
    state_key = wire.cobot_key(cfg.cell, cfg.cobot, "state")
    cell.wait(lambda: monitor.keys.get(state_key) is not None, controller)
    echo(f"[{cell.elapsed_s():6.1f} s] controller and cell up (pid {controller.proc.pid})")
    runtime = cell.start(RuntimeSpec(cell=cfg.cell, station=cfg.station, source="synthetic", seed=cfg.seed,
                                     model=cfg.model, scores=True, wait_for_subscriber_s=10.0))
    cell.wait(lambda: cfg.station in up, runtime)
    echo(f"[{cell.elapsed_s():6.1f} s] edge runtime up at {cfg.station} (pid {runtime.proc.pid})")
    operator = cell.start(OperatorSpec(job=_operator_job(cfg, cell.endpoint, run_s)))
    cell.wait(lambda: cfg.operator.station in up, operator)
    echo(f"[{cell.elapsed_s():6.1f} s] operator up at {cfg.operator.station} (pid {operator.proc.pid});"
         f" soaking for {cfg.minutes:g} min")
    _soak(cfg, cell, timeline, operator, echo)
    status = _statuses(cfg, cell.session)
    for _ in range(20):  # what is still in flight
        cell.pump(0.05)
    monitor.inbox_drops = cell.recorder.drops
    return status


def _soak(cfg: SoakConfig, cell: LocalCell, timeline: list, operator: Child, echo) -> None:
    """Until the operator has finished (its duration, then what it still waits for); sample every period."""
    t0 = time.monotonic()
    meters: dict[str, CpuMeter] = {}
    next_sample = t0
    limit = t0 + cfg.minutes * 60 + cfg.operator.task_timeout_s + 60
    while operator.proc.poll() is None and time.monotonic() < limit:
        cell.pump(0.05)
        cell.check()
        if time.monotonic() >= next_sample:
            next_sample += cfg.sample_every_s
            timeline.append(_sample(cfg, cell, meters, time.monotonic() - t0))
            row = timeline[-1]
            echo(f"[{row['t_s'] / 60:5.1f} min] RSS MB " + "  ".join(f"{k} {v:.1f}" for k, v in row["rss_mb"].items()
                                                                      if v is not None))
    cell.check()
    timeline.append(_sample(cfg, cell, meters, time.monotonic() - t0))


def _sample(cfg: SoakConfig, cell: LocalCell, meters: dict[str, CpuMeter], t_s: float) -> dict[str, Any]:
    pids = {c.name: c.proc.pid for c in cell.kids.children if c.proc.poll() is None} | {"soak": os.getpid()}
    row: dict[str, Any] = {"t_s": round(t_s, 1), "rss_mb": {}, "cpu_percent": {}}
    now = time.monotonic()
    for name, pid in pids.items():
        s = sample(pid)
        row["rss_mb"][name] = None if s is None else round(s.rss_mb, 2)
        pct = None if s is None else meters.setdefault(name, CpuMeter()).percent(now, s)
        row["cpu_percent"][name] = None if pct is None else round(pct, 1)
    row["latency_ms"] = {name: reply.get("latency_ms", {}) for name, reply in _statuses(cfg, cell.session).items()}
    return row


def _statuses(cfg: SoakConfig, session: zenoh.Session) -> dict[str, Any]:
    out = {}
    for name, key in (("runtime", wire.station_key(cfg.cell, cfg.station, "status")),
                      ("controller", wire.cobot_key(cfg.cell, cfg.cobot, "status"))):
        replies = bus.query_json(session, key, timeout_s=2.0)
        out[name] = replies[0] if replies else {}
    return out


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
