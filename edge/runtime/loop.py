"""The live loop: source -> drop tracking glitches (edge.glitch) -> resample to the model's rate -> recognizer (ring,
features, ONNX Runtime, the shared decoder) -> Zenoh. One thread does all of it, in order, so a frame's fate never
depends on thread scheduling; Zenoh's own threads only ever copy bytes.

    cfg = load_config("deploy/edge-s1.toml", {"source.type": "replay", "source.input": "data/.../1.txt"})
    result = run(cfg)          # returns when the source ends or on Ctrl-C, after undeclaring everything

Every stage is timed (read, resample, window, infer, decode, publish; plus `lag`, from a frame's arrival to the
end of its processing) and the p50/p95/p99 are logged on exit, Ctrl-C included.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from edge import cpu, frames, glitch, vocabulary, wire
from edge.decoder import DecoderEvent
from edge.errors import InputError
from edge.model import OnnxModel, load_model as load_checked
from edge.recognizer import Recognizer, Step
from edge.runtime.base import Sample, Source
from edge.runtime.config import RuntimeConfig
from edge.runtime.publish import StationBus
from edge.runtime.resample import Frame, Reset, Resampler
from edge.runtime.source import open_source
from edge.timing import StageTimer

log = logging.getLogger(__name__)

KEEP_EVENTS = 10_000  # events kept in the result (a run of weeks publishes more; they are all on the bus anyway)


@dataclass
class RunResult:
    model_id: str
    model_sha256: str
    counters: dict[str, int]
    latency_ms: dict[str, dict[str, float]]
    wall_s: float
    interrupted: bool = False
    events: list[wire.GestureEvent] = field(default_factory=list)
    # per event, in the same order: when the sensor frame that completed it arrived (wall clock, Unix us), so a
    # subscriber in another process can tell the time the frames took (algorithmic) from compute and transport
    arrivals_us: list[int] = field(default_factory=list)
    glitches: list[str] = field(default_factory=list)  # the first tracking glitches dropped (edge.glitch), described

    def summary(self) -> str:
        c = self.counters
        rate = c["samples"] / self.wall_s if self.wall_s > 0 else 0.0
        dropped = glitch.summary(c["glitches"], self.glitches)
        return (f"{c['samples']} sensor frames ({rate:.1f}/s), {c['frames']} model frames, {c['windows']} windows, "
                f"{c['events']} gestures, {c['resets']} resets, {c['drops']} dropped, in {self.wall_s:.1f} s"
                + (f"; {dropped}" if dropped else "")
                + (f"; {c['unmatched_events']} gestures reached NO subscriber" if c.get("unmatched_events") else ""))

    def to_json(self) -> dict:
        """What `run --json` writes: the summary's figures, the stage timings and every gesture published."""
        return {"model_id": self.model_id, "model_sha256": self.model_sha256, "wall_s": round(self.wall_s, 3),
                "interrupted": self.interrupted, "counters": self.counters, "latency_ms": self.latency_ms,
                "events": [json.loads(e.to_bytes()) for e in self.events], "event_arrival_us": self.arrivals_us,
                "glitches": self.glitches}


def load_model(cfg: RuntimeConfig) -> OnnxModel:
    """The model named by the config; a missing or foreign file is one line naming it."""
    if not cfg.model.is_file():
        raise InputError(cfg.model, "model file not found (set --model, or `model` in the config file)")
    return load_checked(cfg.model, cfg.inference)  # an int8 file that fails its probe here: the fp32 beside it


def run(cfg: RuntimeConfig, stop: threading.Event | None = None, model: OnnxModel | None = None,
        source: Source | None = None) -> RunResult:
    """Recognize live until the source ends, `stop` is set, or Ctrl-C; everything declared is undeclared on return."""
    model = model or load_model(cfg)
    source = source or open_source(cfg.source, max_gap_s=cfg.resample.max_gap_ms / 1e3)
    with source, StationBus(cfg.zenoh, cfg.cell, cfg.station, cfg.publish) as station, \
            cpu.pinned_thread(cfg.inference_cpu):
        station.model_check = model.check.short() if model.check else None
        station.wait_for_subscriber()
        return Loop(cfg, model, source, station).run(stop or threading.Event())


class Loop:
    def __init__(self, cfg: RuntimeConfig, model: OnnxModel, source: Source, station: StationBus):
        self.cfg, self.model, self.source, self.station = cfg, model, source, station
        self.contract = model.contract
        self.timer = StageTimer()
        self.recognizer = Recognizer(model, timer=self.timer)  # times window / infer / decode into our timer
        self.resampler = Resampler(self.contract.frame_rate_hz, cfg.resample)
        self.glitches = glitch.GlitchFilter[Sample]()  # tracking glitches never reach the resampler: lost frames
        # resets: every window reset (gap, hand lost, clock reset); the time rule's cases are counted apart (gaps,
        # clock_resets, repeats, out_of_order: edge.runtime.resample), and drops is what source and resampler dropped;
        # glitches: sensor frames no hand can have made, dropped before the resampler (edge.glitch); no_sensor: 1
        # from a lost device until frames return
        self.counters = {"samples": 0, "frames": 0, "windows": 0, "events": 0, "resets": 0, "drops": 0,
                         "glitches": 0, "sensor_lost": 0, "no_sensor": 0}
        self.mirrored = False  # the frames come from a mirrored left hand (edge.frames): LEFT and RIGHT swap back
        self.events: list[wire.GestureEvent] = []
        self.arrivals_us: list[int] = []  # the frame arrival behind each kept event (RunResult.arrivals_us)
        self._arrival_s = 0.0  # time.monotonic() when the sample being processed arrived
        self.seq = 0  # per station, from 0 at every start; the liveliness token tells a controller we restarted
        self.started = time.monotonic()
        self._status_at = 0.0
        self._hand_due_us: float = 0.0  # sensor time of the next hand frame to publish (the display's stream)
        self._hand_seq = 0

    def run(self, stop: threading.Event) -> RunResult:
        interrupted = False
        try:
            log.info("Recognizing for %s/%s: model %s at %.0f Hz (window %d, stride %d), source %s",
                     self.cfg.cell, self.cfg.station, self.contract.model_id, self.contract.frame_rate_hz,
                     self.contract.window, self.contract.stride, self.source.describe())
            self.refresh_status()  # the queryable answers from the start, not from the first frame
            for sample in self._timed_samples(stop):
                self.step(sample)
            self.glitches.finish()  # a jump the stream never confirmed is a glitch
            self._emit(self.recognizer.finish(), None)  # the stream ended: close an open gesture
        except KeyboardInterrupt:
            interrupted = True
            log.info("Interrupted: shutting down")
        finally:
            result = self.result(interrupted)
            log.info("Stopped: %s\n%s", result.summary(), self.timer.format())
        return result

    def _timed_samples(self, stop: threading.Event) -> Iterator[Sample]:
        """The source's samples, timing `read` as the work of producing one, not the wait for the sensor."""
        it = iter(self.source.samples())
        while not stop.is_set():
            before = time.monotonic()
            sample = next(it, None)
            if sample is None:
                return
            self.timer.add("read", max(0.0, time.monotonic() - max(before, sample.arrival_s)))
            yield sample

    def step(self, sample: Sample) -> None:
        """One sensor frame: resample, recognize every model frame it completes, publish what that decides."""
        self.counters["samples"] += 1
        self._arrival_s = sample.arrival_s
        self.station.health.frame(sample.has_hand)  # the heartbeat stops if we get stuck inside this frame
        with self.timer.section("resample"):
            passed = self.glitches.push(sample, sample.time_us, sample.joints)  # a jump's frames come out late
            items = [item for s in passed for item in self.resampler.push(s)]
        for item in items:
            if isinstance(item, Reset):
                self._reset(item)
            else:
                self._frame(item)
        self.timer.add("lag", max(0.0, time.monotonic() - sample.arrival_s))
        # the display's hand after the gestures: a gesture this frame completed never waits for a hand frame's
        # serialisation (a display at 25 Hz does not notice the millisecond)
        if self.cfg.publish.hand and passed and passed[-1].time_us >= self._hand_due_us:
            with self.timer.section("hand"):
                self._publish_hand(passed[-1])
        if time.monotonic() - self._status_at >= self.cfg.publish.status_every_s:
            self.refresh_status()
        self.station.health.done()

    def _frame(self, frame: Frame) -> None:
        self.counters["frames"] += 1
        if self.counters["no_sensor"]:
            self.counters["no_sensor"] = 0
            log.info("Sensor frames again at t=%d us: recognizing", frame.time_us)
            self.refresh_status()
        self.mirrored = frame.mirrored
        step = self.recognizer.push(frame.joints, frame.index + 1)  # the recognizer counts frames from 1
        self._emit(step.events, frame)  # first: a gesture never waits for the window's scores to be serialised
        if step.scored:
            self.counters["windows"] += 1
            if self.cfg.publish.scores:
                with self.timer.section("publish"):
                    self.station.publish_scores(self._scores(frame, step))

    def _publish_hand(self, sample: Sample) -> None:
        """The sensor's frame as it came (before resampling: what the sensor sees), at most hand_rate_hz of sensor
        time; "no hand" frames too, so a display can tell "no hand" from "no sensor"."""
        period_us = 1e6 / self.cfg.publish.hand_rate_hz
        behind = sample.time_us - self._hand_due_us >= period_us  # first frame, or after a gap: start afresh
        self._hand_due_us = (sample.time_us if behind else self._hand_due_us) + period_us
        mm = None if sample.joints is None else np.round(sample.joints[:, :3].astype(np.float64) * 1e3, 1)
        positions = None if mm is None else mm.ravel().tolist()
        self.station.publish_hand(wire.HandFrame(cell=self.cfg.cell, station=self.cfg.station, seq=self._hand_seq,
                                                 time_us=max(0, sample.time_us), positions_mm=positions))
        self._hand_seq += 1

    def _reset(self, r: Reset) -> None:
        self.counters["resets"] += 1
        closed = self.recognizer.reset()
        shut = ", ".join(f"{e.label} (onset frame {e.onset_frame})" for e in closed) or "no open gesture"
        log.info("Reset at t=%d us: %s (%s); window cleared, closed %s", r.time_us, r.reason, r.detail, shut)
        self._emit(closed, None)
        if r.reason == "sensor lost":
            self.counters["sensor_lost"] += 1
            self.counters["no_sensor"] = 1
            self.refresh_status()  # "no sensor" goes out now, not at the next frame, which may be hours away

    def _emit(self, events: Sequence[DecoderEvent], frame: Frame | None) -> None:
        """Publish each onset (the moment the operator's gesture is reported); offsets only close it locally."""
        for ev in events:
            if ev.kind != "onset":
                log.debug("Gesture %s ended at frame %s", ev.label, ev.end_frame)
                continue
            with self.timer.section("publish"):
                msg = self._gesture(ev)
                self.station.publish_gesture(msg)
            self.seq += 1
            self.counters["events"] += 1
            if len(self.events) < KEEP_EVENTS:
                self.events.append(msg)
                self.arrivals_us.append(time.time_ns() // 1000 - round((time.monotonic() - self._arrival_s) * 1e6))
            log.info("Published %s #%d on '%s': score %.3f >= threshold %.3f, onset frame %d, reported at %d",
                     msg.label, msg.seq, self.station.keys["gesture"], msg.score, msg.threshold, msg.onset_frame,
                     msg.detection_frame)

    def _time_us(self, frame_1based: int) -> int:
        return max(0, int(round(self.resampler.time_of(frame_1based - 1))))

    def _gesture(self, ev: DecoderEvent) -> wire.GestureEvent:
        return wire.GestureEvent(
            seq=self.seq, cell=self.cfg.cell, station=self.cfg.station, label=frames.unmirror_label(ev.label,
                                                                                          self.mirrored),
            category=vocabulary.category(ev.label).value, score=_prob(ev.score), threshold=_prob(ev.threshold),
            onset_frame=ev.onset_frame, onset_time_us=self._time_us(ev.onset_frame),
            detection_frame=ev.reported_frame, detection_time_us=self._time_us(ev.reported_frame),
            published_time_us=time.time_ns() // 1000, model_id=self.contract.model_id,
            model_sha256=self.model.sha256,
        )

    def _scores(self, frame: Frame, step: Step) -> wire.WindowScores:
        probs = np.clip(np.asarray(step.probs, dtype=np.float64), 0.0, 1.0)
        return wire.WindowScores(
            cell=self.cfg.cell, station=self.cfg.station, window=step.window,
            end_frame=frame.index + 1, end_time_us=max(0, int(round(frame.time_us))), probabilities=probs.tolist(),
        )

    def refresh_status(self) -> None:
        """Prepare the reply the status queryable hands out (its callback only copies it)."""
        self._status_at = time.monotonic()
        self.station.set_status(wire.StatusReply(
            component="edge", cell=self.cfg.cell, id=self.cfg.station, uptime_s=self._status_at - self.started,
            model_id=self.contract.model_id, model_sha256=self.model.sha256, model_check=self.station.model_check,
            counters=self._counters(),
            latency_ms=self.timer.recent_ms(), warnings=self.station.warnings(),
        ))

    def _counters(self) -> dict[str, int]:
        self.counters["drops"] = self.source.drops + self.resampler.dropped
        self.counters["glitches"] = self.glitches.count
        return {**self.counters, **self.resampler.counts, **self.station.counters}

    def result(self, interrupted: bool) -> RunResult:
        return RunResult(self.contract.model_id, self.model.sha256, self._counters(), self.timer.summary_ms(),
                         time.monotonic() - self.started, interrupted, list(self.events), list(self.arrivals_us),
                         [str(g) for g in self.glitches.glitches])


def _prob(p: float) -> float:
    return min(1.0, max(0.0, float(p)))
