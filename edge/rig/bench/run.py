"""The benchmark's one run: every measurement in order, one at a time (each alone on the box), then the figures
written as JSON, the Markdown table beside it and the pictures (the plots extra).

    figures = run(BenchConfig(quick=True))        # runs/benchmark.json, runs/benchmark.md, runs/benchmark*.png
"""

from __future__ import annotations

import datetime
import importlib.util
import json
import logging
import os
import platform
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime as ort
from pydantic import Field

from edge.rig.bench import latency, limit, report
from edge.rig.bench.variant import Variant, measure
from edge.config import Config
from edge.model import DEFAULT_MODEL, SHIPPED_MODELS, ModelContract, OnnxModel, check_file

log = logging.getLogger(__name__)

PUBLISHED_MS = 89.0  # Caputo et al., SHREC'21: the reference method's time per window, as published (not measured)
QUICK = {"calls": 200, "frames": 500, "idle_calls": 30, "live_s": 2.0, "e2e_pairs": 1, "torch_threads": [1]}


def shipped_models() -> list[Path]:
    """Every model file shipped: the stream and window graphs, fp32 and int8."""
    return sorted(SHIPPED_MODELS.glob("gesture*.onnx"))


class BenchConfig(Config):
    out: Path = Field(Path("runs/benchmark.json"), description="the figures; the .md and .png files go beside it")
    models: list[Path] = Field(default_factory=shipped_models, description="model files, each measured as its "
                               "contract's kind runs it (window: per window; stream: per step)")
    calls: int = Field(2000, ge=10, description="timed calls per variant")
    frames: int = Field(5000, ge=0, description="frames pushed through the recognizer per model (0: none)")
    idle_calls: int = Field(200, ge=0, description="calls per model (first thread setting) timed each after one "
                            "model frame asleep, as the live loop makes them, and as many of the machine's "
                            "reference product (0: none)")  # fmt: skip
    live_s: float = Field(10.0, ge=0, description="s of the live loop against a paced 120 fps replay, per model "
                          "kind (0: none)")  # fmt: skip
    e2e_pairs: int = Field(10, ge=0, le=50, description="CROSS/OK pairs performed end to end, per model kind "
                           "(0: none); 20 events per kind, so the p99 is not one event's")  # fmt: skip
    threads: list[int] = Field(default_factory=lambda: [1, 2], description="ORT intra-op threads per variant")
    torch_threads: list[int] = Field(default_factory=lambda: [1, 2], description="torch eager rows' threads "
                                     "(only where torch imports; [] for none)")
    torch_calls: int = Field(500, ge=10, description="timed calls per torch eager row (at most `calls`): a 2-thread "
                             "eager call takes ~10 ms here, and 2000 of them a third of a minute")  # fmt: skip
    matmul_n: int = Field(512, ge=64, le=4096, description="N of the N x N matrix products the limit is rated on")

    @classmethod
    def quick(cls, **kw: Any) -> "BenchConfig":
        return cls(**(QUICK | kw))


def steps(cfg: BenchConfig) -> int:
    """How many times `run` calls `progress` (the CLI's bar)."""
    contracts = {p: OnnxModel(p).contract for p in cfg.models}
    torch = len(cfg.torch_threads) * sum(1 for c in contracts.values() if c.quantization == "fp32")
    loops = len(loop_models(contracts))
    return 1 + len(cfg.models) * len(cfg.threads) + torch + loops * (2 * (cfg.live_s > 0) + (cfg.e2e_pairs > 0))


def loop_models(contracts: dict[Path, ModelContract]) -> list[Path]:
    """The files the live loop and the end to end run: what the runtime loads by default (by name: a folder of
    candidates too), then the int8 file of each other kind (the stream model); one file given: that one."""
    models = list(contracts)
    if len(models) == 1:
        return models
    picked = [next((p for p in models if p.name == DEFAULT_MODEL.name), models[-1])]
    kinds = {contracts[picked[0]].kind}
    for p, c in contracts.items():
        if c.kind not in kinds and c.quantization.startswith("int8"):
            picked.append(p)
            kinds.add(c.kind)
    return picked


def run(cfg: BenchConfig, progress: Callable[[str], None] = lambda step: None) -> dict[str, Any]:
    started = datetime.datetime.now(datetime.timezone.utc)
    fig: dict[str, Any] = {"machine": machine(), "started_utc": started.isoformat(timespec="seconds"),
                           "settings": json.loads(cfg.model_dump_json()), "models": [p.name for p in cfg.models]}
    fig["model_check"] = {p.name: _model_check(p) for p in cfg.models}
    contracts = {p: OnnxModel(p, check=False).contract for p in cfg.models}
    progress("matrix-product rate")
    fig["limit"] = _limits(cfg, contracts)
    if cfg.idle_calls:
        fig["limit"]["idle_reference"] = latency.idle_reference(cfg.idle_calls, 1 / contracts[cfg.models[0]].frame_rate_hz)
    fig["rows"] = _rows(cfg, contracts, progress)
    if cfg.torch_threads and not any(r["engine"] == "torch" for r in fig["rows"]):
        fig["torch"] = ("no torch row: torch does not import here (the train extra)"
                        if importlib.util.find_spec("torch") is None else "no torch row: no fp32 file among the models")
    loops = loop_models(contracts)
    fig["live loops"] = []
    if cfg.live_s > 0:
        from edge.rig.bench import loop as runtime_bench

        for live in loops:  # as the runtime publishes by default, then with every window's scores (worst case)
            for scores in (False, True):
                progress(f"{live.name}: live loop{', scores too' if scores else ''}, {cfg.live_s:g} s")
                fig["live loops"].append(runtime_bench.run(live, duration_s=cfg.live_s, scores=scores))
    fig["end_to_end"] = [_end_to_end(cfg, p, contracts[p].frame_rate_hz, progress) for p in loops]
    fig["validation"] = {p.name: c.training.get("validation") for p, c in contracts.items()}
    fig["published_ms"] = PUBLISHED_MS
    fig["machine"]["load_average_end"] = _load()
    fig["failures"] = [f"{r['name']}: {r['error']}" for r in fig["rows"] if "error" in r]
    fig["failures"] += [f"end to end: {e['failed']}" for e in fig["end_to_end"] if "failed" in e]
    write(cfg.out, fig)
    return fig


def _model_check(path: Path) -> str:
    """The file's load-time check on this CPU, one line (a failure is measured anyway: the figures say so)."""
    return check_file(path)[1].line()


def _limits(cfg: BenchConfig, contracts: dict[Path, ModelContract]) -> dict[str, Any]:
    """The one-core rate, and per file its call's multiply-adds and the time they take at that rate."""
    rate = limit.matmul_rate(cfg.matmul_n)
    models = {}
    for path, c in contracts.items():
        macs = limit.graph_macs(path)
        models[path.name] = {"kind": c.kind, "stride": c.stride, "macs": macs,
                             "macs_metadata": c.training.get("macs"),
                             "limit_ms": 2 * macs / (rate["gflops_best"] * 1e9) * 1e3}  # 2 FLOP per multiply-add
    return {"matmul": rate, "models": models}


def _rows(cfg: BenchConfig, contracts: dict[Path, ModelContract], progress) -> list[dict[str, Any]]:
    """Every variant, each in its own process: ORT per file and thread setting (the recognizer with the first),
    then torch eager per fp32 file where torch imports."""
    rows = []
    for path, c in contracts.items():
        for threads in cfg.threads:
            progress(f"{path.name}: ORT, {threads} thread(s)")
            first = threads == cfg.threads[0]
            v = Variant(engine="ort", model=path, threads=threads, calls=cfg.calls,
                        frames=cfg.frames if first else 0, idle_calls=cfg.idle_calls if first else 0)
            rows.append(_row(v, path, c, measure(v)))
    if not (importlib.util.find_spec("torch") and importlib.util.find_spec("export")):
        return rows
    for path, c in contracts.items():
        for threads in cfg.torch_threads if c.quantization == "fp32" else []:
            progress(f"{path.name}: torch eager, {threads} thread(s)")
            v = Variant(engine="torch", model=path, threads=threads, calls=min(cfg.calls, cfg.torch_calls))
            rows.append(_row(v, path, c, measure(v)))
    return rows


def _row(v: Variant, path: Path, c: ModelContract, got: dict[str, Any]) -> dict[str, Any]:
    engine = "torch eager" if v.engine == "torch" else "ORT"
    precision = "int8" if c.quantization.startswith("int8") else "fp32"
    threads = f"{v.threads} thread" + ("s, no spinning" if v.threads > 1 else "")
    return {"name": f"{path.name}: {engine} {precision}, {threads}", "model": path.name, "engine": v.engine,
            "precision": precision, "threads": v.threads, "bytes": path.stat().st_size} | got


def _end_to_end(cfg: BenchConfig, model: Path, rate_hz: float, progress) -> dict[str, Any]:
    if cfg.e2e_pairs == 0:
        return {"model": model.name, "skipped": "not asked for (--e2e-pairs 0)"}
    if importlib.util.find_spec("pybullet") is None:
        return {"model": model.name, "skipped": "the controller's simulated cell needs the cell extra (pybullet)"}
    from edge.rig.bench import e2e  # the soak's monitor, and with it the soak's pictures: the cell extra
    from edge.rig.processes import DemoError

    progress(f"{model.name}: end to end, {cfg.e2e_pairs} CROSS/OK pair(s)")
    work = cfg.out.with_name(f"{cfg.out.stem}-e2e-{model.name.removesuffix('.onnx')}")  # recording, summary, logs
    try:
        return e2e.run(model, work, e2e.EndToEndConfig(pairs=cfg.e2e_pairs), rate_hz, echo=log.info)
    except DemoError as e:  # a process died or never came up: the other figures still stand, and are written
        return {"model": model.name, "failed": str(e)}


def machine() -> dict[str, Any]:
    return {"cpus": os.cpu_count(), "platform": platform.platform(), "processor": _cpu_name(),
            "python": platform.python_version(), "onnxruntime": ort.__version__, "numpy": np.__version__,
            "load_average_start": _load()}


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            return next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


def _load() -> list[float] | None:
    return [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else None


def write(out: Path, fig: dict[str, Any]) -> dict[str, Path]:
    """The JSON, the Markdown table and (with pillow) the pictures; the paths written."""
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(fig, indent=1) + "\n")
    written = {"json": out, "markdown": out.with_suffix(".md")}
    written["markdown"].write_text(report.markdown(fig) + "\n")
    if importlib.util.find_spec("PIL") is not None:
        from edge.rig.bench import plots

        written |= plots.draw(fig, out)
    fig["written"] = {k: str(v) for k, v in written.items()}
    return written
