"""Decoding: window probabilities to gesture events. One implementation, used by the live runtime and by the offline
evaluator alike, so the two cannot disagree.

Two layers:
- `decide`: the published rule. The window's argmax class C stands only if P(C) >= threshold(C); otherwise the window
  is "no gesture", and the decision says why.
- `Decoder`: a causal state machine over decisions. A gesture opens after `open_windows` consecutive windows decide
  it (per category: a held static shape can afford to wait, a 14-frame EXPAND cannot; a class may wait longer or
  shorter than its category: a GRAB's first windows look like the closing before an EXPAND), is reported at that
  moment (the onset event), and closes after `close_windows` windows that do not decide it (the offset event). It
  never looks at a window after the one it is reporting on.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from edge import vocabulary
from edge.config import Config

NO = vocabulary.NO_GESTURE_INDEX


CATEGORIES = tuple(sorted({c.value for c in vocabulary.Category} - {"none"}))


def _check_categories(v: dict[str, int], lo: int, hi: int, unit: str, classes: bool = False) -> dict[str, int]:
    """A per-category setting (and per class where `classes`: a gesture's name overrides its category), each value
    in [lo, hi]."""
    known = CATEGORIES + (vocabulary.GESTURE_NAMES if classes else ())
    for cat, n in v.items():
        if cat not in known:
            what = "category or gesture" if classes else "category"
            raise ValueError(f"unknown {what} {cat!r}; known: {', '.join(known)}")
        if not lo <= n <= hi:
            raise ValueError(f"{cat}: {n} {unit}; {lo} to {hi}")
    return v


class DecoderConfig(Config):
    threshold_scale: float = Field(1.0, gt=0, le=1.5, description="lambda: thresholds are lambda x alpha(C)")
    smoothing: int = Field(1, ge=1, le=40, description="causal moving average over this many windows' probabilities")
    open_windows: dict[str, int] = Field(
        default_factory=lambda: {"static": 2, "coarse": 1, "fine": 1},
        description="consecutive deciding windows before a gesture is reported, per category; a gesture's own name "
                    "(\"GRAB\": 20) overrides its category",
    )
    close_windows: int = Field(2, ge=1, le=100, description="windows not deciding the gesture before it closes")

    @field_validator("open_windows")
    @classmethod
    def _per_category(cls, v: dict[str, int]) -> dict[str, int]:
        return _check_categories(v, 1, 100, "windows", classes=True)

    onset_shift: int | dict[str, int] = Field(
        0, description="frames added to the first window's start -> onset (one number, or one per category: a "
                       "static shape is reported from its window's last frames, a motion once most of it is in)")

    @field_validator("onset_shift")
    @classmethod
    def _shifts(cls, v: int | dict[str, int]) -> int | dict[str, int]:
        if isinstance(v, dict):
            return _check_categories(v, -200, 200, "frames")
        if not -200 <= v <= 200:
            raise ValueError(f"onset_shift: {v} frames; -200 to 200")
        return v

    def open_for(self, label: str) -> int:
        """Consecutive deciding windows before `label` is reported: its own setting, else its category's."""
        ow = self.open_windows
        return ow[label] if label in ow else ow.get(vocabulary.category(label).value, 1)

    def shift_for(self, category: str) -> int:
        s = self.onset_shift
        return s.get(category, 0) if isinstance(s, dict) else s

    offset_shift: int = Field(0, ge=-200, le=200, description="frames taken off the last window's end -> offset")


@dataclass(frozen=True)
class Decision:
    """What one window decided: a gesture, or "no gesture" and why."""

    label: str
    index: int
    score: float  # probability of the argmax class
    threshold: float  # the threshold it had to reach (0 when the argmax is "no gesture")
    reason: str | None = None  # why it is "no gesture"

    @property
    def is_gesture(self) -> bool:
        return self.index != NO


def decide(probs: np.ndarray, thresholds: np.ndarray) -> Decision:
    """The published rule: argmax C, kept if P(C) >= threshold(C), else "no gesture"."""
    c = int(np.argmax(probs))
    p = float(probs[c])
    if c == NO:
        return Decision(vocabulary.NO_GESTURE, NO, p, 0.0, "no-gesture class has the highest probability")
    label, thr = vocabulary.CLASSES[c], float(thresholds[c])
    if p < thr:
        return Decision(vocabulary.NO_GESTURE, NO, p, thr, f"{label} {p:.3f} below its threshold {thr:.3f}")
    return Decision(label, c, p, thr)


@dataclass(frozen=True)
class DecoderEvent:
    kind: Literal["onset", "offset"]
    label: str
    score: float  # best probability of the label over the event so far
    threshold: float
    onset_frame: int  # estimated first frame of the gesture (1-based)
    reported_frame: int  # last frame the decoder had seen when it emitted this
    end_frame: int | None = None  # estimated last frame, on offset


@dataclass
class _Active:
    label: str
    index: int
    onset: int
    last_end: int
    score: float
    threshold: float
    misses: int = 0


class Decoder:
    """Causal window-decision to event decoder. Feed `step` one window at a time, in order."""

    def __init__(self, thresholds: np.ndarray, window: int, cfg: DecoderConfig | None = None):
        self.cfg = cfg or DecoderConfig()
        self.thresholds = np.asarray(thresholds, dtype=np.float32) * self.cfg.threshold_scale
        self.window = window
        self.reset()

    def reset(self) -> list[DecoderEvent]:
        """Forget the history (a gap or a lost hand); closes an open gesture first."""
        closed = self.finish() if hasattr(self, "_active") else []
        self._history: deque[np.ndarray] = deque(maxlen=self.cfg.smoothing)
        self._active: _Active | None = None
        self._candidate: tuple[int, int, int] | None = None  # (class index, count, first window end)
        return closed

    def step(self, probs: np.ndarray, end_frame: int) -> list[DecoderEvent]:
        """Decide the window that ends at `end_frame` (1-based) and return the events it causes."""
        return self.advance(self.decide_next(probs), end_frame)

    def decide_next(self, probs: np.ndarray) -> Decision:
        """The next window's decision: its probabilities smoothed with the windows before it, then the published
        rule. What it decides depends on the thresholds and the smoothing alone, never on the state machine."""
        self._history.append(np.asarray(probs, dtype=np.float32))
        smoothed = self._history[0] if len(self._history) == 1 else np.mean(self._history, axis=0)
        return decide(smoothed, self.thresholds)

    def advance(self, d: Decision, end_frame: int) -> list[DecoderEvent]:
        """The state machine: the window ending at `end_frame` decided `d`; the events that causes."""
        events: list[DecoderEvent] = []
        if self._active is not None:
            a = self._active
            if d.index == a.index:
                a.last_end, a.misses, a.score = end_frame, 0, max(a.score, d.score)
                return events
            a.misses += 1
            if a.misses < self.cfg.close_windows:
                return events
            events.append(self._close(end_frame))
        events.extend(self._maybe_open(d, end_frame))
        return events

    def finish(self) -> list[DecoderEvent]:
        """Close an open gesture at the end of the stream."""
        if self._active is None:
            return []
        return [self._close(self._active.last_end)]

    def _maybe_open(self, d: Decision, end_frame: int) -> list[DecoderEvent]:
        if not d.is_gesture:
            self._candidate = None
            return []
        c = self._candidate
        self._candidate = (d.index, c[1] + 1, c[2]) if c and c[0] == d.index else (d.index, 1, end_frame)
        index, count, first_end = self._candidate
        if count < self.cfg.open_for(d.label):
            return []
        cat = vocabulary.category(d.label).value
        onset = max(1, first_end - self.window + 1 + self.cfg.shift_for(cat))
        self._active = _Active(d.label, index, onset, end_frame, d.score, d.threshold)
        self._candidate = None
        return [DecoderEvent("onset", d.label, d.score, d.threshold, onset, end_frame)]

    def _close(self, reported: int) -> DecoderEvent:
        a, self._active = self._active, None
        end = max(a.onset, a.last_end - self.cfg.offset_shift)
        return DecoderEvent("offset", a.label, a.score, a.threshold, a.onset, reported, end)


@dataclass(frozen=True)
class DecodedGesture:
    """A closed gesture: its interval for a submission and the frame at which it was reported."""

    label: str
    start: int
    end: int
    reported_frame: int
    score: float


def pair_events(events: list[DecoderEvent]) -> list[DecodedGesture]:
    """Closed gestures from a stream's onset/offset events (each offset closes the onset before it)."""
    out, onset = [], None
    for ev in events:
        if ev.kind == "onset":
            onset = ev
        elif onset is not None:
            out.append(DecodedGesture(ev.label, ev.onset_frame, ev.end_frame, onset.reported_frame, ev.score))
            onset = None
    return out


def decode_windows(probs: np.ndarray, ends: np.ndarray, thresholds: np.ndarray, window: int,
                   cfg: DecoderConfig | None = None) -> list[DecodedGesture]:
    """Decode a whole sequence's window probabilities (in order) with the streaming decoder."""
    return decode_decisions(decide_windows(probs, thresholds, cfg), ends, thresholds, window, cfg)


def decide_windows(probs: np.ndarray, thresholds: np.ndarray, cfg: DecoderConfig | None = None) -> list[Decision]:
    """Every window's decision, in order (`Decoder.decide_next`): the part of decoding that only the thresholds and
    the smoothing change, so a search over the other settings computes it once (export.evaluate.tune)."""
    dec = Decoder(thresholds, 1, cfg)
    return [dec.decide_next(p) for p in probs]


def decode_decisions(decisions: list[Decision], ends: np.ndarray, thresholds: np.ndarray, window: int,
                     cfg: DecoderConfig | None = None) -> list[DecodedGesture]:
    """Decode a whole sequence from its windows' decisions (`decide_windows` with the same thresholds and cfg)."""
    dec = Decoder(thresholds, window, cfg)
    events: list[DecoderEvent] = []
    for d, e in zip(decisions, ends):
        events.extend(dec.advance(d, int(e)))
    events.extend(dec.finish())
    return pair_events(events)
