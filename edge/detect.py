"""Offline detection: the shipped pipeline over every sequence of a SHREC'21-format folder, frame by frame in order,
written as an official submission (and, optionally, the frame at which each gesture was reported).

The frames take the runtime's path: tracking glitches dropped (edge.glitch), the file's own 50 Hz grid resampled
across the holes they leave (edge.runtime.resample: interpolated, or a reset past its gap limit), so `detect` and
`run --source replay` find the same events in the same file, glitches or not."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

from edge import glitch, scoring, shrec
from edge.decoder import DecodedGesture, DecoderEvent, pair_events
from edge.model import OnnxModel, OrtConfig
from edge.recognizer import Recognizer
from edge.runtime.base import Sample
from edge.runtime.resample import Reset, Resampler

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Detection:
    found: dict[int, list[DecodedGesture]]  # per sequence id
    glitches: dict[int, glitch.GlitchFilter[Sample]]  # per sequence id: the glitch frames dropped, counted


def detect_stream(model: OnnxModel, frames, rate_hz: float = shrec.FRAME_RATE_HZ
                  ) -> tuple[list[DecodedGesture], glitch.GlitchFilter[Sample]]:
    """The gestures in a sequence of frames at `rate_hz` (1-based frame numbers), and the glitches dropped."""
    rec, resampler, glitches = Recognizer(model), Resampler(rate_hz), glitch.GlitchFilter[Sample]()
    events: list[DecoderEvent] = []
    times = shrec.frame_times_us(len(frames), rate_hz).tolist()
    for t, frame in zip(times, frames):
        for sample in glitches.push(Sample(t, frame, 0.0), t, frame):
            for item in resampler.push(sample):  # on the file's grid: each frame passes unchanged, a hole is filled
                events.extend(rec.reset() if isinstance(item, Reset) else rec.push(item.joints, item.index + 1).events)
    glitches.finish()
    events.extend(rec.finish())
    return pair_events(events), glitches


def detect_sequence(model: OnnxModel, frames) -> list[DecodedGesture]:
    return detect_stream(model, frames)[0]


def detect_folder(folder: str | Path, model_path: str | Path, out: str | Path, delays: str | Path | None = None,
                  ort_cfg: OrtConfig | None = None, progress=None) -> Detection:
    model = OnnxModel(model_path, ort_cfg)
    if abs(model.contract.frame_rate_hz - shrec.FRAME_RATE_HZ) > 1e-6:
        log.warning("model runs at %.1f Hz, SHREC'21 files are %.0f Hz", model.contract.frame_rate_hz,
                    shrec.FRAME_RATE_HZ)
    found: dict[int, list[DecodedGesture]] = {}
    dropped: dict[int, glitch.GlitchFilter[Sample]] = {}
    for sid, path in shrec.sequence_files(folder).items():
        if progress is not None:
            progress(f"sequence {sid}")
        found[sid], dropped[sid] = detect_stream(model, shrec.read_sequence(path))
        log.info("sequence %d: %s", sid, ", ".join(f"{g.label}@{g.start}-{g.end}" for g in found[sid]) or "-")
        if dropped[sid].count:
            log.warning("sequence %d: %s", sid, glitch.summary(dropped[sid].count, dropped[sid].glitches))
    shrec.write_submission(out, {sid: [shrec.Interval(g.start, g.end, g.label) for g in gs] for sid, gs in found.items()})
    if delays is not None:
        rows = [{"sequence": sid, "label": g.label, "start": g.start, "end": g.end, "reported_frame": g.reported_frame}
                for sid, gs in found.items() for g in gs]
        scoring.write_delays(delays, rows, model.contract.frame_rate_hz)
    return Detection(found, dropped)


def glitch_summary(detection: Detection) -> str:
    """'2 glitch frames dropped (sequence 6 frame 401: ...; ...)' over a folder, or '' for none."""
    named = [f"sequence {sid} {g}" for sid, f in sorted(detection.glitches.items()) for g in f.glitches]
    return glitch.summary(sum(f.count for f in detection.glitches.values()), named)
