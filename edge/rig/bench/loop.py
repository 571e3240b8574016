"""Can the loop keep up with a Leap on one core? A live-paced replay at the sensor's top rate (120 fps), resampled
to the model's rate, through the real runtime (ONNX Runtime, decoder, Zenoh publishers), pinned to one CPU core.

    gesturelink benchmark --out runs/benchmark.json      (edge.rig.bench.run calls `run` for its "live loop" figures)

`run` is a pure function returning a dict of figures: achieved sensor and model frame rates, lag from a frame's
arrival to the end of its processing, and every stage's p50/p95/p99. "Keeps up" means nothing was dropped and the p99
lag stays under one model frame period: every frame is done before the next one is due.
"""

from __future__ import annotations

import logging
import os
import platform
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from edge import cpu, shrec
from edge.bus import ZenohConfig
from edge.model import OrtConfig
from edge.runtime import recording
from edge.runtime.base import Sample
from edge.runtime.config import DEFAULT_MODEL, RuntimeConfig
from edge.runtime import loop
from edge.runtime.publish import PublishConfig
from edge.runtime.replay import ReplayConfig
from edge.runtime.resample import interpolate
from edge.skeleton import FINGERS, NUM_JOINTS, ROOT, VALUES_PER_JOINT

log = logging.getLogger(__name__)


def run(model: str | Path = DEFAULT_MODEL, input: str | Path | None = None, duration_s: float = 10.0,
              sensor_hz: float = 120.0, core: int | None = 0, ort: OrtConfig | None = None,
              scores: bool = True) -> dict[str, Any]:
    """Run the loop against a `sensor_hz` live-paced replay of `input` (default: SHREC'21 sequence 1 when unpacked,
    else a synthetic moving hand) for `duration_s`, pinned to CPU `core` (None: not pinned); `scores`: every
    window's probabilities published too (the worst case), else what the runtime publishes by default."""
    cfg = RuntimeConfig(
        cell="bench", station="s1", model=Path(model), inference=ort or OrtConfig(),
        source=ReplayConfig(input=Path("unused"), speed=1.0),
        publish=PublishConfig(scores=scores),
        zenoh=ZenohConfig(listen=["tcp/127.0.0.1:0"]),  # no peer to find: the publishers' cost without the network
    )
    loaded = loop.load_model(cfg)  # a bad model path fails here, before any work
    times, joints, what = _frames(input, duration_s)
    core = core if hasattr(os, "sched_setaffinity") else None  # pinning is Linux's; elsewhere the figures say None
    with tempfile.TemporaryDirectory() as tmp, cpu.pinned_thread(core, field="core") as pinned:
        path = Path(tmp) / "bench.jsonl"
        _write_upsampled(path, times, joints, sensor_hz, what)
        cfg = cfg.model_copy(update={"source": ReplayConfig(input=path, speed=1.0)})
        cpu0 = time.process_time()
        result = loop.run(cfg, model=loaded)
        cpu_s = time.process_time() - cpu0
    lat = result.latency_ms
    period_ms = 1e3 / loaded.contract.frame_rate_hz
    lag = lat.get("lag", {"p50": 0.0, "p95": 0.0, "p99": 0.0})
    return {
        "host": {"machine": platform.machine(), "processor": platform.processor(), "cpus": os.cpu_count(),
                 "pinned_core": pinned},
        "model": {"path": str(model), "id": result.model_id, "sha256": result.model_sha256,
                  "frame_rate_hz": loaded.contract.frame_rate_hz, "window": loaded.contract.window,
                  "stride": loaded.contract.stride, "intra_op_threads": cfg.inference.intra_op_threads},
        "input": what,
        "sensor_hz": sensor_hz,
        "duration_s": round(result.wall_s, 3),
        "achieved_sensor_fps": round(result.counters["samples"] / result.wall_s, 2),
        "achieved_model_fps": round(result.counters["frames"] / result.wall_s, 2),
        "windows_per_s": round(result.counters["windows"] / result.wall_s, 2),
        "counters": result.counters,
        "lag_ms": {k: round(v, 4) for k, v in lag.items() if k != "n"},
        "stages_ms": {s: {k: round(v, 4) for k, v in p.items() if k != "n"} for s, p in lat.items() if s != "lag"},
        "cpu_fraction": round(cpu_s / result.wall_s, 3),  # of one core, all threads (Zenoh's included)
        "scores_published": scores,
        "keeps_up": result.counters["drops"] == 0 and lag["p99"] < period_ms,
    }


def _frames(input: str | Path | None, duration_s: float) -> tuple[np.ndarray, np.ndarray, str]:
    """(times_us, (T, 20, 7) joints, description) of the benchmark's motion, at least `duration_s` long."""
    if input is None:
        try:
            input = shrec.sequence_files(shrec.training_set())[1]
        except Exception as e:  # noqa: BLE001 - no data unpacked: fall back, and say so in the figures
            log.info("No SHREC'21 sequence for the benchmark (%s); using a synthetic moving hand", e)
            return _moving_hand(duration_s)
    from edge.runtime.replay import load

    times, joints, present, _, _ = load(ReplayConfig(input=Path(input)))
    keep = (times - times[0] <= duration_s * 1e6) & present  # a benchmark of tracking, not of resets
    return times[keep] - times[keep][0], joints[keep], str(input)


def _moving_hand(duration_s: float, rate_hz: float = 50.0) -> tuple[np.ndarray, np.ndarray, str]:
    """A rigid hand fan (palm plus five straight digits) swinging and curling: motion, not a gesture."""
    n = int(duration_s * rate_hz) + 1
    t = np.arange(n) / rate_hz
    base = np.zeros((NUM_JOINTS, VALUES_PER_JOINT), dtype=np.float32)
    base[:, 6] = 1.0  # identity quaternions
    for digit, chain in enumerate(FINGERS.values()):
        angle = np.radians(-40 + 20 * digit)
        for k, joint in enumerate(chain):
            r = 0.07 + 0.025 * k
            base[joint, :3] = (r * np.sin(angle), 0.0, r * np.cos(angle))
    frames = np.repeat(base[None], n, axis=0)
    frames[:, :, 0] += 0.05 * np.sin(2 * np.pi * 0.5 * t)[:, None]
    frames[:, :, 1] += 0.03 * np.sin(2 * np.pi * 1.3 * t)[:, None] * (np.arange(NUM_JOINTS) != ROOT)
    return np.round(t * 1e6).astype(np.int64), frames, "synthetic moving hand"


def _write_upsampled(path: Path, times: np.ndarray, joints: np.ndarray, hz: float, what: str) -> None:
    """Write the motion as a `hz` recording (interpolated), as a Leap at that rate would have delivered it."""
    out_t = np.arange(0, times[-1] + 1, 1e6 / hz)
    header = recording.make_header({"type": "benchmark", "from": what}, hz)
    with recording.RecordingWriter(path, header) as w:
        for t in out_t:
            i = min(int(np.searchsorted(times, t, side="right")) - 1, len(times) - 2)
            alpha = (t - times[i]) / (times[i + 1] - times[i])
            w.write(Sample(int(round(t)), interpolate(joints[i], joints[i + 1], float(alpha)), 0.0))
