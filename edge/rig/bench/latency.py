"""Per-call latency of a model as its contract runs it, and the whole recognizer per frame.

A window model is called once per window (`OnnxModel.infer` on one (1, W, 20, 9) window); a stream model once per
stride (`OnnxModel.step`: the S newest frames, the W cached tokens and the window's palm). Batch 1, what the live
loop runs, after a warm-up; inputs are random, which costs the same as real ones (no branch in the graph depends on
values).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from edge import features
from edge.model import OnnxModel, OrtConfig
from edge.recognizer import Recognizer
from edge.skeleton import NUM_JOINTS

WARMUP = 100  # calls before timing: ORT's arena and the caches settle in the first few dozen


def percentiles(ms: list[float]) -> dict:
    a = np.asarray(ms)
    return {"n": len(a), "p50": float(np.percentile(a, 50)), "p95": float(np.percentile(a, 95)),
            "p99": float(np.percentile(a, 99)), "mean": float(a.mean())}


def histogram(ms: list[float], bins: int = 40) -> dict:
    """Counts over [min, p99.9] (the rare slower calls are counted in the last bin): what the plots draw."""
    a = np.asarray(ms)
    counts, edges = np.histogram(np.minimum(a, np.percentile(a, 99.9)), bins=bins)
    return {"edges_ms": [round(float(e), 4) for e in edges], "counts": [int(c) for c in counts]}


def unit(kind: str, stride: int) -> str:
    """What one call covers: a window, or a stream step of `stride` new frames."""
    return "window" if kind == "window" else f"step of {stride} frame{'s' if stride > 1 else ''}"


def model_call(model: OnnxModel, seed: int = 0) -> Callable[[], object]:
    """One call of the model as the recognizer makes it, on fixed random inputs of the contract's shapes."""
    c = model.contract
    rng = np.random.default_rng(seed)
    if c.kind == "stream":
        frames = rng.normal(size=(1, c.stride, NUM_JOINTS, features.CHANNELS)).astype(np.float32)
        cache = rng.normal(size=(1, c.window, c.token_dim)).astype(np.float32)
        palm = rng.normal(size=(1, c.window, 3)).astype(np.float32)
        return lambda: model.step(frames, cache, palm)
    x = features.window_features(rng.normal(size=(1, c.window, NUM_JOINTS, features.CHANNELS)).astype(np.float32))
    return lambda: model.infer(x)


def timed(call: Callable[[], object], n: int, warmup: int = WARMUP, max_s: float | None = None) -> list[float]:
    """ms of each of `n` calls, after `warmup` untimed ones; fewer (at least 10) when they take over `max_s` s
    together, so a setting that collapses on a busy box is reported with the calls it managed, not waited for."""
    for _ in range(warmup):
        call()
    ms: list[float] = []
    start = time.perf_counter()
    for _ in range(n):
        t = time.perf_counter()
        call()
        t2 = time.perf_counter()
        ms.append((t2 - t) * 1e3)
        if max_s is not None and len(ms) >= 10 and t2 - start > max_s:
            break
    return ms


def after_idle(call: Callable[[], object], n: int, idle_s: float, warmup: int = 10) -> list[float]:
    """ms of each of `n` calls, each after `idle_s` s asleep: the live loop's rhythm (it sleeps until the next
    frame), where the caches and the CPU have gone cold, unlike back-to-back calls."""
    for _ in range(warmup):
        call()
    ms = []
    for _ in range(n):
        time.sleep(idle_s)
        t = time.perf_counter()
        call()
        ms.append((time.perf_counter() - t) * 1e3)
    return ms


def idle_reference(n: int, idle_s: float, seed: int = 0) -> dict:
    """What waking costs this machine, apart from any model: one (40, 64) x (64, 64) float32 numpy product (a
    window of tokens through one of the encoder's smaller layers) back to back and after `idle_s` asleep."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(40, 64)).astype(np.float32)
    b = rng.normal(size=(64, 64)).astype(np.float32)
    call = lambda: a @ b  # noqa: E731
    return {"what": "a (40, 64) x (64, 64) float32 numpy matmul", "idle_ms": idle_s * 1e3,
            "back_to_back": percentiles(timed(call, n, warmup=50)), "after_idle": percentiles(after_idle(call, n, idle_s))}


def window_latency(path: Path, cfg: OrtConfig, n: int = 2000, seed: int = 0) -> dict:
    """ms per call (a window, or a stream step) at batch 1, after a warm-up; percentiles and the histogram."""
    model = OnnxModel(path, cfg)
    ms = timed(model_call(model, seed), n)
    c = model.contract
    return percentiles(ms) | {"unit": unit(c.kind, c.stride), "histogram": histogram(ms)}


def recognizer_step(model: OnnxModel, frames: int = 5000, seed: int = 0) -> dict:
    """ms per frame pushed through the whole recognizer (features, ring or stream cache, ORT every stride frames,
    decoder): the streaming path's cost per frame, whichever kind the model is."""
    rec = Recognizer(model)
    rng = np.random.default_rng(seed)
    base = rng.normal(scale=0.05, size=(NUM_JOINTS, 7)).astype(np.float32)
    ms = []
    for i in range(1, frames + 1):
        f = base + rng.normal(scale=0.002, size=base.shape).astype(np.float32)
        t = time.perf_counter()
        rec.push(f, i)
        ms.append((time.perf_counter() - t) * 1e3)
    return {"per_frame": percentiles(ms), "stages": rec.timer.summary_ms()}
