"""One benchmark variant (an engine, a model file, a thread setting) measured in a process of its own, so its load
time and peak memory are its own. Memory is the kernel's count of the process's resident pages: once the imports are
done, the peak is reset (/proc/self/clear_refs, "5") and the resident set read; after the model has loaded and run,
the peak (VmHWM) is the variant's peak, and its excess over the resident set before loading is what loading and
running the model cost. ONNX Runtime allocates outside Python's heap, so tracemalloc would miss it; a fresh process
also keeps one variant's arena out of the next one's figures. Where the peak cannot be reset (not Linux), the peak
since the start (ru_maxrss) is reported, and the growth is then a lower bound.

    python -m edge.rig.bench.variant '{"engine": "ort", "model": "models/gesture.int8.onnx", "threads": 1, ...}'

prints one JSON line of figures; `measure(variant)` runs it and reads that line.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path
from collections.abc import Callable
from typing import Any, Literal

from pydantic import Field

from edge.config import Config


class Variant(Config):
    engine: Literal["ort", "torch"] = Field(description="ort: the shipped file on ONNX Runtime; torch: the same "
                                            "architecture in eager PyTorch (measured by export.torch_bench, the train "
                                            "extra)")
    model: Path = Field(description="the ONNX file (torch: its contract says the shapes)")
    threads: int = Field(1, ge=1, le=16, description="intra-op threads")
    spinning: bool = Field(False, description="ORT's busy-wait between ops (off: the runtime's setting)")
    calls: int = Field(2000, ge=10, description="timed calls (windows, or stream steps)")
    frames: int = Field(0, ge=0, description="frames then pushed through the whole recognizer (0: none)")
    idle_calls: int = Field(0, ge=0, description="calls then timed each after one model frame asleep (0: none)")
    max_s: float = Field(30.0, gt=0, description="s the timed calls may take together; past it the calls so far "
                                                 "are the figures (n says how many)")
    seed: int = 0


def _status_mb(field: str) -> float | None:
    try:
        with open("/proc/self/status") as f:
            return next(int(line.split()[1]) for line in f if line.startswith(f"{field}:")) / 1024
    except (OSError, StopIteration, ValueError):
        return None


def reset_peak() -> float:
    """Reset the peak resident set to the current one; the current one, MB."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        pass
    return _status_mb("VmRSS") or peak_rss_mb()


def peak_rss_mb() -> float:
    """The peak resident set since the last reset (VmHWM), MB; without /proc, since the start (ru_maxrss)."""
    return _status_mb("VmHWM") or resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB on Linux


# torch's OpenMP threads busy-wait at every barrier unless told otherwise: the torch rows' "no spinning", the same
# setting as ORT's allow_spinning off (with the other core busy, spinning 2 threads ran 100x slower here)
PASSIVE_OPENMP = {"OMP_WAIT_POLICY": "PASSIVE"}


# the process each engine is measured in: torch's rows belong to export (the train extra), which edge never imports
WORKERS = {"ort": "edge.rig.bench.variant", "torch": "export.torch_bench"}


def measure(v: Variant) -> dict[str, Any]:
    """The variant's figures from its own process, or {"error": one line} when it failed."""
    args = [sys.executable, "-m", WORKERS[v.engine], v.model_dump_json()]
    env = {**os.environ, **(PASSIVE_OPENMP if v.engine == "torch" and not v.spinning else {})}
    timeout_s = 3 * v.max_s + 120  # the warm-up, the recognizer and the imports besides the timed calls
    try:
        done = subprocess.run(args, capture_output=True, text=True, timeout=timeout_s, env=env)
    except subprocess.TimeoutExpired:
        return {"error": f"no result within {timeout_s:g} s"}
    lines = done.stdout.strip().splitlines()
    if done.returncode != 0 or not lines:
        last = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        return {"error": f"exit status {done.returncode}: {last[:300]}"}
    return json.loads(lines[-1])


def _ort(v: Variant) -> tuple[Any, Any, dict[str, Any]]:
    from edge.rig.bench.latency import model_call, unit
    from edge.model import OnnxModel, OrtConfig

    model = OnnxModel(v.model, OrtConfig(intra_op_threads=v.threads, allow_spinning=v.spinning))
    c = model.contract
    info = {"kind": c.kind, "stride": c.stride, "window": c.window, "quantization": c.quantization,
            "unit": unit(c.kind, c.stride)}
    return model, model_call(model, v.seed), info


def timed(v: Variant, load: Callable[[], tuple[Any, Callable[[], Any], dict[str, Any]]]) -> dict[str, Any]:
    """The figures of one variant in this process: `load()` (timed: the model, or None, its call and what it is),
    the timed calls, the recognizer's and the after-idle figures where there is a model, the peak memory."""
    from edge.rig.bench import latency

    before_mb = reset_peak()
    t0 = time.perf_counter()
    model, call, info = load()
    load_ms = (time.perf_counter() - t0) * 1e3
    ms = latency.timed(call, v.calls, max_s=v.max_s)
    out = latency.percentiles(ms) | info | {"histogram": latency.histogram(ms), "load_ms": load_ms}
    if v.frames and model is not None:
        out["recognizer"] = latency.recognizer_step(model, v.frames, v.seed)
    if v.idle_calls and model is not None:
        idle_s = 1 / model.contract.frame_rate_hz
        out["after_idle"] = latency.percentiles(latency.after_idle(call, v.idle_calls, idle_s)) | {
            "idle_ms": idle_s * 1e3}
    peak = peak_rss_mb()
    return out | {"peak_rss_mb": round(peak, 1), "rss_delta_mb": round(peak - before_mb, 1)}


def main(spec: str) -> dict[str, Any]:
    v = Variant.model_validate_json(spec)
    if v.engine != "ort":
        raise SystemExit(f"{v.engine}: measured by {WORKERS[v.engine]}, not here")
    import onnxruntime  # noqa: F401 - imported before the baseline, so the baseline is the bare runtime

    return timed(v, lambda: _ort(v))


if __name__ == "__main__":
    print(json.dumps(main(sys.argv[1])))
