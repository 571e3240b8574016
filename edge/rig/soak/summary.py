"""The soak's verdict and its record: per-process RSS and CPU, the bus counts, the operator's commands, the final
latency percentiles; what failed, in one line each."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from edge.rig.processes import Children
from edge.rig.soak import plot
from edge.rig.soak.config import SoakConfig
from edge.rig.soak.monitor import Monitor

FLOOR_S = 60.0  # s over which the lowest RSS is taken, after warm-up and at the end
# the p99s drawn over time: the runtime's frame lag and inference, the controller's input age and physics step
LATENCIES = (("runtime", "lag"), ("runtime", "infer"), ("controller", "input_age"), ("controller", "act"))


def summarise(cfg: SoakConfig, kids: Children, monitor: Monitor, timeline: list[dict[str, Any]],
              operator: dict[str, Any], status_end: dict[str, Any], failures: list[str]) -> dict[str, Any]:
    failures = list(failures)
    processes = _processes(cfg, timeline, failures)
    bus = monitor.finish()
    for key, c in bus["keys"].items():
        for what in ("gaps", "duplicates", "malformed"):
            if c[what]:
                failures.append(f"{key}: {c[what]} {what}")
    if bus["safety_holds"]:
        failures.append(f"{len(bus['safety_holds'])} false safety holds (nothing was frozen): "
                        f"the first at {bus['safety_holds'][0]}")
    if monitor.inbox_drops:
        failures.append(f"the soak's own subscriber dropped {monitor.inbox_drops} samples: its counts are short")
    lost = _lost(operator, monitor, bus, failures)
    return {
        "ok": not failures, "failures": failures, "minutes": cfg.minutes,
        "limits": {"warmup_s": cfg.warmup_s, "rss_growth_limit_mb": cfg.rss_growth_limit_mb,
                   "rss_judged_after_s": cfg.warmup_s + FLOOR_S},
        "rss_judged": bool(processes) and all(p["rss_growth_after_warmup_mb"] is not None
                                              for p in processes.values()),
        "processes": processes, "commands_lost": len(lost), "lost": lost,
        "false_safety_holds": len(bus["safety_holds"]),
        "gaps": sum(c["gaps"] for c in bus["keys"].values()),
        "duplicates": sum(c["duplicates"] for c in bus["keys"].values()),
        "bus": bus, "operator": {k: v for k, v in operator.items() if k != "commands"},
        "latency_ms_end": {name: reply.get("latency_ms", {}) for name, reply in status_end.items()},
        "counters_end": {name: reply.get("counters", {}) for name, reply in status_end.items()},
        "stopped": {c.name: c.stopped for c in kids.children}, "samples": timeline,
    }


def _processes(cfg: SoakConfig, timeline: list[dict[str, Any]], failures: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    names = sorted({n for row in timeline for n in row["rss_mb"]})
    for name in names:
        rows = [(row["t_s"], row["rss_mb"].get(name), row["cpu_percent"].get(name)) for row in timeline]
        rss = [(t, v) for t, v, _ in rows if v is not None]
        cpu = [c for _, _, c in rows if c is not None]
        if not rss:
            continue
        # a leak raises the floor; a transient allocation (a burst of windows, a GC cycle) only a sample or two:
        # the lowest RSS of the last minute against the lowest of the minute after warm-up
        after = [v for t, v in rss if cfg.warmup_s <= t < cfg.warmup_s + FLOOR_S]
        last = [v for t, v in rss if t >= rss[-1][0] - FLOOR_S]
        judged = bool(after) and rss[-1][0] >= cfg.warmup_s + FLOOR_S
        warm, end = (min(after), min(last)) if judged else (None, rss[-1][1])
        growth = round(end - warm, 2) if judged else None
        out[name] = {"rss_mb_start": rss[0][1], "rss_mb_after_warmup": warm, "rss_mb_end": rss[-1][1],
                     "rss_mb_floor_last_minute": end if judged else None, "rss_growth_after_warmup_mb": growth,
                     "cpu_percent_mean": round(sum(cpu) / len(cpu), 1) if cpu else None}
        if growth is not None and growth > cfg.rss_growth_limit_mb:
            failures.append(f"{name}: RSS grew {growth:.1f} MB after warm-up (limit {cfg.rss_growth_limit_mb:g})")
    return out


def _lost(operator: dict[str, Any], monitor: Monitor, bus: dict[str, Any], failures: list[str]) -> list[str]:
    """Every command lost, whichever part lost it: never seen on the bus, never answered, or never done."""
    if not operator:
        failures.append("the operator wrote no report")
        return []
    sent = {(c["station"], c["seq"]) for c in operator.get("commands", [])}
    lost = [f"{s}/{n}: sent, never seen on the bus" for s, n in sorted(sent - monitor.keyboard)]
    lost += [f"{k}: on the bus, never answered" for k in bus["keyboard_unanswered"]]
    lost += [f"{k}: {why} (operator)" for k, why in operator.get("lost", {}).items()]
    if lost:
        failures.append(f"{len(lost)} commands lost: {lost[0]}")
    return lost


def picture(path: Path, timeline: list[dict[str, Any]]) -> Path:
    t_min = [row["t_s"] / 60 for row in timeline]
    names = sorted({n for row in timeline for n in row["rss_mb"]})
    rss = {}
    for n in names:  # growth is what a leak shows: each process against its own first sample
        values = [row["rss_mb"].get(n) for row in timeline]
        first = next((v for v in values if v is not None), None)
        rss[f"{n} ({first:.0f} MB)" if first is not None else n] = [None if v is None or first is None
                                                                     else v - first for v in values]
    lat = {f"{who} {stage} p99": [row["latency_ms"].get(who, {}).get(stage, {}).get("p99") for row in timeline]
           for who, stage in LATENCIES}
    return plot.draw(path, t_min, [("RSS change since the first sample, MB", rss), ("latency p99 from the status queries, ms", lat)])
