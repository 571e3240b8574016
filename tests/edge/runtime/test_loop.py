"""The loop end to end, in process: a lost hand resets the window and the open gesture, and what follows is
recognized exactly as a fresh stream would be; the benchmark returns its figures (never asserted on: timings vary)."""

import numpy as np

from edge import shrec, vocabulary
from edge.decoder import decide_windows, pair_events
from edge.detect import detect_sequence
from edge.model import OnnxModel
from edge.recognizer import Recognizer
from edge.rig.bench import loop as bench
from edge.runtime import recording
from edge.runtime.base import Sample
from edge.runtime.config import load_config
from edge.runtime.loop import run
from tests.edge.netutil import endpoint


def test_a_lost_hand_resets_and_each_segment_decodes_like_a_fresh_stream(tmp_path, tiny_model, sequence):
    frames = shrec.read_sequence(sequence / "sequences" / "1.txt")[:400]
    path = tmp_path / "lost.jsonl"
    with recording.RecordingWriter(path, recording.make_header({"type": "test"}, 50.0)) as w:
        for i in range(420):  # frames 0-199 tracked, 200-219 no hand, 220-419 tracked again
            joints = None if 200 <= i < 220 else frames[i if i < 200 else i - 20]
            w.write(Sample(i * 20_000, joints, 0.0))
    cfg = load_config(None, {"cell": "c1", "station": "s1", "model": str(tiny_model), "source.type": "replay",
                             "source.input": str(path), "source.speed": 0, "zenoh.listen": [endpoint()]})
    result = run(cfg)
    assert result.counters["resets"] == 1 and result.counters["samples"] == 420
    assert result.counters["frames"] == 400  # no frame is invented while the hand is away

    model = OnnxModel(tiny_model)
    first = detect_sequence(model, frames[:200])
    second = detect_sequence(model, frames[200:400])
    expected = [(g.label, g.start, g.reported_frame) for g in first]
    expected += [(g.label, g.start + 220, g.reported_frame + 220) for g in second]  # frame numbers are sensor time
    live = [(e.label, e.onset_frame, e.detection_frame) for e in result.events]
    assert sorted(live) == sorted(expected) and live


def test_the_recognizer_returns_what_each_frame_did(tiny_model, sequence):
    """Each push says whether a window ended there, its number, probabilities and decision, and the events: the
    events of all the pushes are what detect finds, the decisions what the decoder decides on those windows."""
    frames = shrec.read_sequence(sequence / "sequences" / "1.txt")[:300]
    model = OnnxModel(tiny_model)
    c = model.contract
    rec = Recognizer(model)
    steps = [rec.push(f, i) for i, f in enumerate(frames, 1)]
    at = [i for i, s in enumerate(steps, 1) if s.scored]
    assert at[0] >= c.window and set(np.diff(at)) == {c.stride}
    scored = [s for s in steps if s.scored]
    assert [s.window for s in scored] == list(range(len(scored)))
    assert all(s.probs.shape == (len(vocabulary.CLASSES),) for s in scored)
    assert not any(s.events or s.probs is not None or s.decision for s in steps if not s.scored)
    assert [s.decision for s in scored] == decide_windows(np.stack([s.probs for s in scored]), model.thresholds,
                                                          c.decoder)
    events = [e for s in steps for e in s.events] + rec.finish()
    assert pair_events(events) == detect_sequence(model, frames) and events


def test_benchmark_returns_its_figures(tiny_model):
    figures = bench.run(tiny_model, duration_s=1.0, sensor_hz=120.0)
    assert figures["sensor_hz"] == 120.0 and figures["model"]["frame_rate_hz"] == 50.0
    assert {"achieved_sensor_fps", "achieved_model_fps", "lag_ms", "stages_ms", "keeps_up", "cpu_fraction"} <= set(
        figures)
    assert {"read", "window", "infer", "decode", "publish"} <= set(figures["stages_ms"])
    assert set(figures["lag_ms"]) == {"p50", "p95", "p99", "max"}
    assert figures["counters"]["samples"] >= 100  # ~1 s at 120 fps (the count, not the timing)
    assert isinstance(figures["keeps_up"], bool) and np.isfinite(figures["achieved_sensor_fps"])


class _LiveStream:
    """A live source with a misbehaving clock, as a Leap service restart or a USB hiccup gives one (only the
    hardware is replaced: the loop, resampler, recognizer and Zenoh are real)."""

    nominal_rate_hz = None
    drops = 0

    def __init__(self, times, frames):
        self.times, self.frames = times, frames

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        pass

    def describe(self):
        return {"type": "test-live"}

    def samples(self):
        for t, f in zip(self.times, self.frames):
            yield Sample(t, f, 0.0)


def test_the_time_rule_on_a_live_stream_is_counted_in_status(tiny_model, sequence):
    frames = shrec.read_sequence(sequence / "sequences" / "1.txt")[:60]
    times = [i * 20_000 for i in range(20)]  # 0.00 .. 0.38 s
    times += [times[-1], times[-1] - 5_000]  # a repeat, then a frame 5 ms out of order: both dropped
    times += [10**12 + i * 20_000 for i in range(20)]  # a jump forward of 11.5 days: a gap
    times += [i * 20_000 for i in range(18)]  # the sensor's clock restarts at 0: a clock reset
    cfg = load_config(None, {"cell": "c1", "station": "s1", "model": str(tiny_model), "source.type": "replay",
                             "source.input": "unused", "zenoh.listen": [endpoint()]})
    result = run(cfg, source=_LiveStream(times, frames))
    c = result.counters  # the same counters the status queryable answers with (Loop._counters)
    assert (c["gaps"], c["clock_resets"], c["repeats"], c["out_of_order"]) == (1, 1, 1, 1)
    assert c["resets"] == 2 and c["drops"] == 2 and c["samples"] == 60 and c["frames"] == 58
