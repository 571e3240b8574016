"""`make demo`: the whole system on one machine, each part in its own process, talking Zenoh on loopback.

    router      gesturelink router --listen tcp/127.0.0.1:<free port>
    controller  gesturelink controller --mode client ... --action-log OUT/actions.jsonl --record OUT/cell.gif
                (the simulated pybullet cell runs inside it, as on the plant)
    edge        gesturelink run --source replay --input OUT/performance.jsonl --speed 1 --mode client ...
                (with --hand-stream --scores when the display runs)
    display     gesturelink display --bind HOST:PORT --mode client ... (the operator's page; its URL is printed)
    observer    this process: a Zenoh client on gesturelink/<cell>/**, printing the timeline

A synthetic operator (edge.synth's scripted, a fixed seed) performs TWO, GRAB and, once the tool is at the station,
EXPAND; the recording is replayed at the recorded rate. The verdict is the tool back in its slot.
"""

from __future__ import annotations

import importlib.util
import json
import logging
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from edge.controller.config import GrammarConfig
from edge.errors import GesturelinkError
from edge.rig.demo.config import DemoConfig
from edge.rig.demo.observer import Observer
from edge.rig.demo.performance import Performance, write
from edge.rig.harness import ControllerSpec, DemoError, DisplaySpec, LocalCell, RuntimeSpec
from edge.rig.processes import Child

log = logging.getLogger(__name__)

INTERRUPTED = "interrupted (Ctrl-C or SIGTERM); every process stopped"
REPLAY_OVER_S = 3.0  # after the replay ends, messages still in flight get this long to arrive


@dataclass
class DemoResult:
    ok: bool
    reason: str | None
    wall_s: float
    outputs: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @property
    def exit_code(self) -> int:
        return 0 if self.ok else 130 if self.reason == INTERRUPTED else 1

    def summary(self) -> str:
        lines = [f"ok: {self.reason}" if self.ok else f"FAILED: {self.reason}"]
        lines += [f"{name:<9} {path}" for name, path in self.outputs.items()] + self.notes
        return "\n".join(lines + [f"wall time {self.wall_s:.1f} s"])


def run(cfg: DemoConfig, echo: Callable[[str], None] = print) -> DemoResult:
    """Run the demo; the result says whether the tool went out and came back, and why not if not."""
    started = time.monotonic()
    require_model(cfg.model)
    if cfg.display is not None and importlib.util.find_spec("uvicorn") is None:
        raise GesturelinkError("the demo's display needs the display extra (pip install -e '.[display]'), "
                               "or run without it: --display off")
    cfg.out.mkdir(parents=True, exist_ok=True)
    perf = write(cfg.script, cfg.out / "performance.jsonl")
    observer = Observer(cfg, perf, echo)
    cap = cfg.max_wall_s + 2 * cfg.stop_timeout_s  # a process orphaned by a killed demo still ends
    cell = LocalCell(cfg.out, cfg.cell, cap, cfg.startup_timeout_s, cfg.stop_timeout_s, echo=echo)
    cell.started = started
    observer.listen(cell.recorder)
    try:
        with cell:
            reason = _system(cfg, perf, observer, cell, echo, started)
    except DemoError as e:
        reason = str(e)
    except KeyboardInterrupt:
        reason = INTERRUPTED
    ok = reason is None
    if ok:
        ret = observer.command("return")
        back = observer.event("returned", ret)
        assert ret is not None and back is not None and observer.t0_us is not None  # what ok means
        reason = f"tool {ret.tool} is back in its slot, {(back.time_us - observer.t0_us) / 1e6:.1f} s into the replay"
    result = DemoResult(ok, reason, 0.0, notes=[f"{name}: {how}" for name, how in cell.stopped().items()
                                                if how and "KILLED" in how])
    _outputs(cfg, result)
    result.wall_s = time.monotonic() - started
    _write_timeline(cfg, perf, observer, cell, result)
    return result


def require_model(path: Path) -> None:
    """Say in one line (exit 2) that the model is missing, before anything starts."""
    if not path.is_file():
        raise GesturelinkError(f"{path}: model not found (the shipped one is inside the package, found by default; "
                               "another one: --model PATH)")


def _system(cfg: DemoConfig, perf: Performance, observer: Observer, cell: LocalCell,
            echo: Callable[[str], None], started: float) -> str | None:
    """Start the parts in order, each once the one before is up; follow the story; the reason it failed."""
    display = (cell.start_display(DisplaySpec(cell=cfg.cell, station=cfg.station, bind=cfg.display,
                                              model=cfg.model)) if cfg.display is not None else None)
    controller = cell.start(ControllerSpec(cell=cfg.cell, cobot=cfg.cobot, action_log=cfg.out / "actions.jsonl",
                                           record=cfg.out / "cell.gif", gif_every_n_steps=cfg.gif_every_n_steps))
    cell.wait(lambda: observer.state is not None, controller)
    state = observer.state
    assert state is not None
    echo(f"[{time.monotonic() - started:5.1f} s] controller up: cobot {cfg.cobot} {state.mode}, tools at "
         f"{state.tool_at} (pid {controller.proc.pid})")
    if display is not None:
        child, port = display
        cell.wait_for_port(port, child)
        echo(f"[{time.monotonic() - started:5.1f} s] display up: http://{display_host(cfg)}:{port}/ "
             f"(pid {child.proc.pid})")
    runtime = cell.start(RuntimeSpec(cell=cfg.cell, station=cfg.station, input=perf.path, model=cfg.model,
                                     wait_for_subscriber_s=10, hand_stream=bool(cfg.display),
                                     scores=bool(cfg.display), may_exit=True))
    cell.wait(lambda: observer.t0_us is not None, runtime)
    echo(f"[{time.monotonic() - started:5.1f} s] edge runtime up: station {cfg.station} alive, replaying "
         f"{perf.path} ({perf.duration_s:.1f} s) with {cfg.model.name} (pid {runtime.proc.pid})")
    observer.begin(f"\n{'t (s)':>7}  {'what':<10}  detail (t = 0: the replay's first frame)")
    _follow(cfg, perf, observer, cell, runtime, started)
    echo("")
    return verdict(cfg, observer)


def display_host(cfg: DemoConfig) -> str:
    return (cfg.display or "").rpartition(":")[0].strip("[]")


def _follow(cfg: DemoConfig, perf: Performance, observer: Observer, cell: LocalCell, runtime: Child,
            started: float) -> None:
    """Until the tool is back and the arm home, the cobot fails, the replay is over, or time is up."""
    back_at = over_at = None
    while time.monotonic() - started < cfg.max_wall_s and observer.now_s() < perf.duration_s + cfg.grace_s:
        cell.pump(0.05)
        cell.check()
        if any(e.event == "failed" for e in observer.events):
            return
        ret = observer.command("return")
        if back_at is None and verdict(cfg, observer) is None:
            back_at = time.monotonic()
        if back_at is not None and (observer.event("done", ret) or time.monotonic() - back_at > cfg.settle_s):
            return
        if runtime.proc.poll() is not None:  # the replay is over (a failed runtime raised in check())
            over_at = over_at or time.monotonic()
            if time.monotonic() - over_at > REPLAY_OVER_S:
                return


def verdict(cfg: DemoConfig, observer: Observer) -> str | None:
    """None when the tool went to the station and is back in its slot; else the first step that did not happen."""
    select, fetch_gesture, give_back = cfg.script.labels
    seen = observer.recognised()
    problem = observer.problem()
    why = f" ({problem})" if problem else ""
    for label in (select, fetch_gesture):
        if label not in seen:
            return f"{label} was not recognised (recognised: {', '.join(seen) or 'nothing'})"
    fetch = observer.command("fetch")
    if fetch is None:
        return f"no fetch command was issued{why}"
    wanted = GrammarConfig().tools.get(select)  # the controller runs the default grammar
    if fetch.tool != wanted:
        return f"tool {fetch.tool} was fetched, not {select}'s tool {wanted} (recognised: {', '.join(seen)})"
    if observer.event("delivered", fetch) is None:
        return f"tool {fetch.tool} was not delivered to {fetch.station}{why}"
    if give_back not in seen:
        return f"{give_back} was not recognised (recognised: {', '.join(seen)})"
    ret = observer.command("return")
    if ret is None:
        return f"no return command was issued{why}"
    if observer.event("returned", ret) is None:
        return f"tool {ret.tool} was not returned{why}"
    at = observer.state.tool_at.get(str(ret.tool)) if observer.state else None
    return None if at == "slot" else f"tool {ret.tool} is at {at}, not in its slot{why}"


def _outputs(cfg: DemoConfig, result: DemoResult) -> None:
    """What the demo leaves behind, checked; the GIF copied where asked."""
    result.outputs["timeline"] = str(cfg.out / "timeline.json")
    for name, path in (("actions", cfg.out / "actions.jsonl"), ("gif", cfg.out / "cell.gif")):
        if path.is_file():
            result.outputs[name] = f"{path} ({path.stat().st_size / 1e6:.2f} MB)" if name == "gif" else str(path)
        else:
            result.notes.append(f"{path} was not written")
    gif = cfg.out / "cell.gif"
    if gif.is_file() and gif.stat().st_size > cfg.gif_max_mb * 1e6:
        result.notes.append(f"{gif} is {gif.stat().st_size / 1e6:.1f} MB, over {cfg.gif_max_mb:g} MB")
    if gif.is_file() and cfg.gif_copy is not None:
        cfg.gif_copy.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(gif, cfg.gif_copy)
        result.outputs["gif copy"] = str(cfg.gif_copy)
    result.outputs["logs"] = str(cfg.out / "logs") + "/"


def _write_timeline(cfg: DemoConfig, perf: Performance, observer: Observer, cell: LocalCell,
                    result: DemoResult) -> None:
    doc: dict[str, Any] = {
        "ok": result.ok, "reason": result.reason, "wall_s": round(result.wall_s, 2), "model": str(cfg.model),
        "script": cfg.script.model_dump(), "performance": str(perf.path), "replay_s": perf.duration_s,
        "t0_unix_us": observer.t0_us,
        "performed": [{"label": g.label, "start_s": g.start_s, "end_s": g.end_s} for g in perf.gestures],
        "entries": observer.timeline(),
        "processes": cell.stopped(), "outputs": result.outputs, "notes": result.notes,
    }
    (cfg.out / "timeline.json").write_text(json.dumps(doc, indent=1) + "\n")
