"""Per-stage timing of a loop: `with timer.section("infer"): ...`, then p50/p95/p99 per stage."""

from __future__ import annotations

import time
from collections import defaultdict
from contextlib import contextmanager

import numpy as np


class StageTimer:
    def __init__(self, keep: int = 100_000):
        self.keep = keep  # per stage; a day at 50 Hz would be 4 M samples, so old ones are dropped in halves
        self.samples: dict[str, list[float]] = defaultdict(list)

    @contextmanager
    def section(self, stage: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.add(stage, time.perf_counter() - t0)

    def add(self, stage: str, seconds: float) -> None:
        s = self.samples[stage]
        s.append(seconds)
        if len(s) > self.keep:
            del s[: self.keep // 2]

    def summary_ms(self) -> dict[str, dict[str, float]]:
        out = {}
        for stage, s in self.samples.items():
            if s:
                a = np.asarray(s) * 1000.0
                out[stage] = {"n": float(len(a)), "p50": float(np.percentile(a, 50)),
                              "p95": float(np.percentile(a, 95)), "p99": float(np.percentile(a, 99))}
        return out

    def format(self) -> str:
        rows = [f"{'stage':<10}{'n':>9}{'p50 ms':>10}{'p95 ms':>10}{'p99 ms':>10}"]
        for stage, v in self.summary_ms().items():
            rows.append(f"{stage:<10}{int(v['n']):>9}{v['p50']:>10.3f}{v['p95']:>10.3f}{v['p99']:>10.3f}")
        return "\n".join(rows)
