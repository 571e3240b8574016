"""End to end over a loopback router, each part a real process, as `make soak` and `make demo` start them:

    router      gesturelink router --listen tcp/127.0.0.1:<free port>
    controller  gesturelink controller --mode client ... --action-log OUT/actions.jsonl   (the pybullet cell inside)
    runtime     gesturelink run --source replay --input OUT/e2e.jsonl --speed 1 ... --json OUT/run.json
    subscriber  this process: the harness's recorder on gesturelink/<cell>/**, each sample stamped as it arrives

A synthetic operator (edge.synth's scripted) performs CROSS then OK, `pairs` times: the controller issues a hold and a
resume for them at once (they bypass the task queue), so every recognised gesture has a command to time. Per
gesture, from the arrival at the source of the frame that completed it (the runtime reports that moment for each
event, `run --json`'s event_arrival_us) to: its publication, its arrival at the controller (the action log), at the
subscriber, the controller's command for it, and that command at the subscriber. All of it is compute and
transport. What the decoder waited for is the algorithmic delay, apart: the sensor time from the onset the decoder
estimated to the frame it reported at, and from the performed gesture (its start for a static one, its end for a
dynamic one) to that frame. Every process runs on this box and reads the same wall clock.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pydantic import Field

from edge import vocabulary, wire
from edge.rig.bench.latency import percentiles
from edge.config import Config
from edge.rig.demo.performance import Performance, write_labels
from edge.rig.harness import ControllerSpec, DemoError, LocalCell, RuntimeSpec
from edge.rig.soak.monitor import Monitor


class EndToEndConfig(Config):
    pairs: int = Field(4, ge=1, le=50, description="CROSS then OK, this many times")
    gap_s: float = Field(1.0, gt=0, le=10, description="s of non-gesture motion before each gesture and after the last")
    seed: int = Field(2, ge=0, description="the synthetic operator; with seed 2 the shipped models recognise "
                                           "every CROSS and OK of 4 pairs offline (`demo --rehearse` checks)")
    cell: wire.Id = "cell1"
    station: wire.Id = "s1"
    cobot: wire.Id = "arm1"
    startup_timeout_s: float = Field(60.0, gt=0, description="s each process may take to come up")
    settle_s: float = Field(1.5, ge=0, description="s after the replay ends for what is still in flight")
    stop_timeout_s: float = Field(20.0, gt=0, description="s a process may take to exit after SIGINT")


def run(model: Path, out: Path, cfg: EndToEndConfig, frame_rate_hz: float,
        echo: Callable[[str], None] = print) -> dict[str, Any]:
    """Run the four processes over the replay; the figures (per event, and their percentiles)."""
    out.mkdir(parents=True, exist_ok=True)
    perf = write_labels(["CROSS", "OK"] * cfg.pairs, cfg.gap_s, cfg.seed, out / "e2e.jsonl")
    received: list[tuple[str, bytes, int]] = []
    cap = perf.duration_s + 4 * cfg.startup_timeout_s  # a process orphaned by a killed benchmark still ends
    cell = LocalCell(out, cfg.cell, cap, cfg.startup_timeout_s, cfg.stop_timeout_s)
    cell.recorder.listen(lambda *sample: received.append(sample))
    with cell:
        _system(model, out, cfg, perf, cell, received, echo)
    return analyse(model, out, cfg, perf, received, frame_rate_hz) | {
        "processes": cell.stopped(), "replay_s": round(perf.duration_s, 2)}


def _system(model: Path, out: Path, cfg: EndToEndConfig, perf: Performance, cell: LocalCell,
            received: list, echo: Callable[[str], None]) -> None:
    controller = cell.start(ControllerSpec(cell=cfg.cell, cobot=cfg.cobot, action_log=out / "actions.jsonl"))
    state = wire.cobot_key(cfg.cell, cfg.cobot, "state")
    cell.wait(lambda: cell.recorder.last(state) is not None, controller)
    echo(f"end to end: router on {cell.endpoint} and controller up after {cell.elapsed_s():.1f} s; "
         f"replaying {perf.duration_s:.1f} s")
    runtime = cell.start(RuntimeSpec(cell=cfg.cell, station=cfg.station, input=perf.path, model=model,
                                     wait_for_subscriber_s=10, json_out=out / "run.json", may_exit=True))
    deadline = time.monotonic() + perf.duration_s + 2 * cfg.startup_timeout_s
    while runtime.proc.poll() is None:
        cell.check()
        if time.monotonic() > deadline:
            raise DemoError(f"runtime still replaying after {perf.duration_s:.0f} s of replay: "
                            f"{runtime.last_line()} (log: {runtime.log_path})")
        cell.pump(0.05)
    cell.check()  # a runtime that failed says so here
    settle = time.monotonic() + cfg.settle_s
    while time.monotonic() < settle:
        cell.pump(0.05)
    if cell.recorder.drops:
        raise DemoError(f"the benchmark's subscriber dropped {cell.recorder.drops} samples: its times are "
                        "incomplete")


# the figures, per event: (name, what it measures); each is ms from the completing frame's arrival at the source
TIMES = (("published", "the runtime published it (resample, features, inference, decoder)"),
         ("at_controller", "it reached the controller's loop (its action log)"),
         ("at_subscriber", "it reached the subscriber process"),
         ("command_issued", "the controller issued the cobot command for it"),
         ("command_at_subscriber", "that command reached the subscriber process"))


def analyse(model: Path, out: Path, cfg: EndToEndConfig, perf: Performance,
            received: list[tuple[str, bytes, int]], frame_rate_hz: float) -> dict[str, Any]:
    """Per event, its times from the completing frame's arrival (ms); their percentiles; the bus's counts."""
    doc = json.loads((out / "run.json").read_text())
    events = [wire.GestureEvent.model_validate(e) for e in doc["events"]]
    arrivals = doc["event_arrival_us"]
    seen, commands, answers, monitor = _received(cfg, received)
    at_controller = _controller_arrivals(out / "actions.jsonl", cfg.station)
    rows = []
    for ev, arrival in zip(events, arrivals):
        cmd = commands.get(ev.seq)
        answer = answers.get(ev.seq)
        when = {"published": ev.published_time_us, "at_controller": at_controller.get(ev.seq),
                "at_subscriber": seen.get(ev.seq), "command_issued": cmd[0].issued_time_us if cmd else None,
                "command_at_subscriber": cmd[1] if cmd else None}
        rows.append({
            "seq": ev.seq, "label": ev.label, "category": ev.category, "onset_frame": ev.onset_frame,
            "detection_frame": ev.detection_frame,
            "algorithmic_ms": round((ev.detection_frame - ev.onset_frame) * 1e3 / frame_rate_hz, 1),
            "reaction_ms": _reaction_ms(ev, perf),
            "command": cmd[0].action if cmd else None,
            "answer": None if answer is None else f"{answer.event}" + (f": {answer.reason}" if answer.reason else ""),
            **{f"{k}_ms": None if t is None else round((t - arrival) / 1e3, 3) for k, t in when.items()},
        })
    summary = {k: _stats([r[f"{k}_ms"] for r in rows]) for k, _ in TIMES}
    for k in ("algorithmic_ms", "reaction_ms"):
        summary[k.removesuffix("_ms")] = _stats([r[k] for r in rows])
    for cat in ("static", "coarse", "fine"):  # the reaction goals differ by category
        summary[f"reaction {cat}"] = _stats([r["reaction_ms"] for r in rows if r["category"] == cat])
    bus_counts = monitor.finish()["keys"]
    return {"model": f"{model.name} ({doc['model_id']})", "performed": [g.label for g in perf.gestures], "events": rows,
            "recognised": len(rows), "commands": sum(r["command"] is not None for r in rows), "ms": summary,
            "what": dict(TIMES), "bus": {"gaps": sum(c["gaps"] for c in bus_counts.values()),
                                         "duplicates": sum(c["duplicates"] for c in bus_counts.values())}}


def _received(cfg: EndToEndConfig, received: list[tuple[str, bytes, int]]):
    """What the subscriber saw: each gesture's arrival (by seq), the command and the answer caused by each; and
    the soak's independent count of every key (gaps, duplicates) over the same samples."""
    seen: dict[int, int] = {}
    commands: dict[int, tuple[wire.CobotCommand, int]] = {}
    answers: dict[int, wire.CobotEvent] = {}
    monitor = Monitor(cfg.cell, cfg.cobot)
    mine = {wire.station_key(cfg.cell, cfg.station, t) for t in ("gesture", "hold")}
    command_key, event_key = (wire.cobot_key(cfg.cell, cfg.cobot, t) for t in ("command", "event"))
    for key, payload, recv_us in received:
        monitor.message(key, payload)
        if key in mine:
            msg = wire.decode_hold(payload, key) if key.endswith("/hold") else wire.decode(wire.GestureEvent,
                                                                                           payload, key)
            if isinstance(msg, wire.GestureEvent):
                seen.setdefault(msg.seq, recv_us)
        elif key == command_key:
            cmd = wire.decode(wire.CobotCommand, payload, key)
            if cmd.origin == "gesture" and cmd.station == cfg.station and cmd.cause_seq is not None:
                commands.setdefault(cmd.cause_seq, (cmd, recv_us))
        elif key == event_key:
            ev = wire.decode(wire.CobotEvent, payload, key)
            if ev.station == cfg.station and ev.cause_seq is not None:
                answers.setdefault(ev.cause_seq, ev)
    return seen, commands, answers, monitor


def _controller_arrivals(path: Path, station: str) -> dict[int, int]:
    """seq -> when each of the station's gestures reached the controller (its action log's input records)."""
    out: dict[int, int] = {}
    if not path.is_file():
        return out
    for line in path.read_text().splitlines():
        rec = json.loads(line)
        if rec.get("kind") == "input" and rec.get("origin") == "gesture" and rec.get("station") == station \
                and rec.get("arrival_us") is not None:
            out.setdefault(rec["seq"], rec["arrival_us"])
    return out


def _reaction_ms(ev: wire.GestureEvent, perf: Performance) -> float | None:
    """Sensor ms from the performed gesture of this label (its start if static, its end if dynamic: the issue's
    reaction goals) to the frame the event was reported at; None when no such gesture was performed near it."""
    reported_s = ev.detection_time_us / 1e6
    candidates = [g for g in perf.gestures if g.label == ev.label and g.start_s - 1.0 <= reported_s]
    if not candidates:
        return None
    g = max(candidates, key=lambda g: g.start_s)
    static = vocabulary.category(ev.label) == vocabulary.Category.STATIC
    return round((reported_s - (g.start_s if static else g.end_s)) * 1e3, 1)


def _stats(values: list[float | None]) -> dict[str, float] | None:
    got = [v for v in values if v is not None]
    if not got:
        return None
    p = percentiles(got)
    return {"n": p["n"], "p50": round(p["p50"], 3), "p99": round(p["p99"], 3), "max": round(max(got), 3)}
