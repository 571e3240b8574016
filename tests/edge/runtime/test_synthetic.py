"""The synthetic source: deterministic by seed, 50 Hz sensor timestamps, paced like a replay, and through `run`."""

import numpy as np

from edge.runtime.config import load_config
from edge.runtime.loop import run
from edge.runtime.synthetic import SyntheticConfig, SyntheticSource
from tests.edge.netutil import endpoint
from tests.edge.runtime.test_replay import FakeClock


def _take(cfg, n=120, **kw):
    with SyntheticSource(cfg, **kw) as src:
        it = src.samples()
        return [next(it) for _ in range(n)]


def test_same_seed_same_frames_and_timestamps_other_seed_other_frames():
    a = _take(SyntheticConfig(seed=3, speed=0))
    b = _take(SyntheticConfig(seed=3, speed=0))
    c = _take(SyntheticConfig(seed=4, speed=0))
    assert [s.time_us for s in a] == [i * 20_000 for i in range(120)] == [s.time_us for s in b]
    assert all(np.array_equal(x.joints, y.joints) for x, y in zip(a, b))
    assert not all(np.array_equal(x.joints, y.joints) for x, y in zip(a, c))
    assert a[0].joints.shape == (20, 7) and a[0].joints.dtype == np.float32


def test_paced_at_real_time_and_stops_after_its_duration():
    clock = FakeClock()
    got = _take(SyntheticConfig(seed=1, speed=1.0, duration_s=0.1), n=6, clock=clock, sleep=clock.sleep)
    assert [round(s.arrival_s - 100.0, 6) for s in got] == [0.0, 0.02, 0.04, 0.06, 0.08, 0.1]
    with SyntheticSource(SyntheticConfig(seed=1, speed=0, duration_s=0.1)) as src:
        assert len(list(src.samples())) == 6  # 0..100 ms inclusive


def test_run_from_the_synthetic_source(tiny_model):
    cfg = load_config(None, {"cell": "c1", "station": "s1", "model": str(tiny_model), "source.type": "synthetic",
                             "source.seed": 2, "source.speed": 0, "source.duration_s": 4.0,
                             "zenoh.listen": [endpoint()]})
    result = run(cfg)
    assert result.counters["samples"] == 201 and result.counters["frames"] == 201 and result.counters["windows"] > 0
