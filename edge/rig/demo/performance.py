"""The synthetic operator's performance: built by edge.synth.scripted, written as a gesturelink recording for the
edge runtime to replay, and rehearsed offline (the runtime's own Recognizer over the same frames, so what the live
run will recognise is known in a second).

    perf = write(ScriptConfig(), Path("runs/demo/performance.jsonl"))
    found = rehearse(Path("models/gesture.int8.onnx"), ScriptConfig())
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

from edge import vocabulary
from edge.synth.sequence import scripted
from edge.decoder import DecodedGesture
from edge.rig.demo.config import ScriptConfig
from edge.detect import detect_sequence
from edge.model import OnnxModel
from edge.runtime import recording
from edge.runtime.base import Sample
from edge.shrec import FRAME_RATE_HZ, Interval

log = logging.getLogger(__name__)

FRAME_US = round(1e6 / FRAME_RATE_HZ)  # the synthetic hand's rate, 50 Hz: frame i is stamped i x 20 ms


@dataclass(frozen=True)
class Performed:
    label: str
    start_s: float  # replay time of its first frame (the replay's first frame is 0 s)
    end_s: float  # replay time of its last frame


@dataclass(frozen=True)
class Performance:
    path: Path
    gestures: tuple[Performed, ...]
    duration_s: float  # replay time of the last frame


def _at_s(frame_1based: int) -> float:
    return (frame_1based - 1) * FRAME_US / 1e6


def performed(intervals: tuple[Interval, ...]) -> tuple[Performed, ...]:
    return tuple(Performed(iv.label, _at_s(iv.start), _at_s(iv.end)) for iv in intervals)


def write(script: ScriptConfig, path: Path) -> Performance:
    """Synthesize the script and write it as a recording (every frame present, stamped from 0 us)."""
    return write_labels(script.labels, script.gaps_s, script.seed, path, script.linger_s)


def write_labels(labels: list[str], gaps_s: float | list[float], seed: int, path: Path,
                 linger_s: float = 0.0) -> Performance:
    """Any gestures in this order (edge.synth.scripted: `gaps_s` before each and after the last), then `linger_s`
    of rest (see `performed_frames`), as a recording."""
    frames, intervals = performed_frames(labels, gaps_s, seed, linger_s)
    source = {"type": "synthetic", "scripted": labels, "gaps_s": gaps_s, "seed": seed, "linger_s": linger_s}
    with recording.RecordingWriter(path, recording.make_header(source, FRAME_RATE_HZ)) as writer:
        for i, frame in enumerate(frames):
            writer.write(Sample(i * FRAME_US, frame, 0.0))
    perf = Performance(path, performed(intervals), _at_s(len(frames)))
    log.info("Wrote the performance to %s: %s over %.1f s (seed %d)", path,
             ", ".join(f"{g.label} {g.start_s:.2f}-{g.end_s:.2f} s" for g in perf.gestures), perf.duration_s, seed)
    return perf


def performed_frames(labels: list[str], gaps_s: float | list[float], seed: int, linger_s: float = 0.0
                     ) -> tuple[list, tuple[Interval, ...]]:  # fmt: skip
    """The script's frames, then `linger_s` more of the last gap's motion played backwards and forwards in turn.
    Not a longer last gap: the synthetic hand draws its noise over the whole sequence, so any change of length
    changes every frame, and with it what the model recognises."""
    s = scripted(labels, gaps_s=gaps_s, seed=seed)
    frames = list(s.frames)
    last_gap = gaps_s if isinstance(gaps_s, (int, float)) else gaps_s[-1]
    rest = frames[len(frames) - max(2, round(last_gap * FRAME_RATE_HZ)):]
    extra, forward = round(linger_s * FRAME_RATE_HZ), False
    while extra > 0:  # each pass starts where the last ended: the hand never jumps
        run = (rest if forward else rest[::-1])[1:]
        frames += run[:extra]
        extra -= len(run[:extra])
        forward = not forward
    return frames, s.intervals


def rehearse(model: Path | OnnxModel, script: ScriptConfig) -> tuple[tuple[Performed, ...], list[DecodedGesture]]:
    """The script's gestures and what the runtime's recognizer finds in the same frames as the replay, offline."""
    frames, intervals = performed_frames(script.labels, script.gaps_s, script.seed, script.linger_s)
    return performed(intervals), detect_sequence(model if isinstance(model, OnnxModel) else OnnxModel(model),
                                                 frames)


def exactly(labels: list[str], found: list[DecodedGesture]) -> bool:
    """The script recognised exactly: its gestures, in order, nothing missed and nothing extra."""
    return [g.label for g in found] == list(labels)


def reaction_s(found: DecodedGesture, gestures: tuple[Performed, ...]) -> float:
    """When `found` was reported, from the performed gesture it overlaps most: after its start for a static
    gesture, after its end for a dynamic one (negative: before it ended); nan when it overlaps none."""
    start, end = _at_s(found.start), _at_s(found.end)
    best = max(gestures, key=lambda g: min(end, g.end_s) - max(start, g.start_s), default=None)
    if best is None or min(end, best.end_s) < max(start, best.start_s):
        return float("nan")
    static = vocabulary.category(best.label) is vocabulary.Category.STATIC
    return _at_s(found.reported_frame) - (best.start_s if static else best.end_s)


def format_rehearsal(gestures: tuple[Performed, ...], found: list[DecodedGesture]) -> str:
    lines = [f"performed   {g.label:<8} {g.start_s:6.2f}-{g.end_s:6.2f} s" for g in gestures]
    lines += [f"recognised  {g.label:<8} {_at_s(g.start):6.2f}-{_at_s(g.end):6.2f} s, reported at "
              f"{_at_s(g.reported_frame):6.2f} s, score {g.score:.3f}" for g in found]
    return "\n".join(lines)


def in_order(labels: list[str], found: list[DecodedGesture]) -> bool:
    """Whether `labels` are among the recognised gestures, in this order (others may come between)."""
    it = iter(g.label for g in found)
    return all(label in it for label in labels)
