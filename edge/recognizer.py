"""Streaming recognition: frames in, gesture events out. The live runtime and the offline `detect` both run exactly
this, frame by frame, whichever of the two kinds of model the contract names:

- a window model: a ring buffer of per-frame features yields a whole window every `stride` frames, and ONNX Runtime
  scores it;
- a stream model (edge.model.StreamState): every `stride` frames, the new frames go in with the cached tokens of
  the frames before them; the graph encodes only the new frames and runs the temporal encoder over the window, so a
  frame's graph convolution is computed once however many windows it belongs to.

Either way the shared decoder turns the window probabilities into events.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from edge import features
from edge.decoder import Decision, Decoder, DecoderConfig, DecoderEvent
from edge.model import OnnxModel, StreamState
from edge.skeleton import NUM_JOINTS
from edge.timing import StageTimer


@dataclass(frozen=True)
class Step:
    """What one pushed frame did: the window it completed and scored, if one was due (its number from 0 since the
    recognizer started, its probabilities and the decoder's decision on it), and the events the decoder emitted."""

    window: int | None = None  # None: no window ended at this frame
    probs: np.ndarray | None = None  # (num_classes,) probabilities of that window
    decision: Decision | None = None
    events: tuple[DecoderEvent, ...] = ()

    @property
    def scored(self) -> bool:
        return self.window is not None


NOTHING = Step()  # a frame that completed no window


class Recognizer:
    def __init__(self, model: OnnxModel, decoder: DecoderConfig | None = None, timer: StageTimer | None = None):
        c = model.contract
        self.model, self.window, self.stride = model, c.window, c.stride
        self.decoder = Decoder(model.thresholds, c.window, decoder or c.decoder)
        self.timer = timer or StageTimer()
        self._stream = StreamState(model) if c.kind == "stream" else None
        # A window model's ring of per-frame features: each written twice, W apart, so the last W frames are always
        # one contiguous slice. (A stream model keeps its own tokens instead.)
        self._ring = np.zeros((2 * c.window, NUM_JOINTS, features.CHANNELS), dtype=np.float32) \
            if self._stream is None else None
        self._windows = 0  # windows scored so far: the next one's number
        self._count = 0
        self._prev: np.ndarray | None = None

    def reset(self) -> list[DecoderEvent]:
        """Start over after a gap or a lost hand; an open gesture is closed at its last seen frame."""
        self._count, self._prev = 0, None
        if self._stream is not None:
            self._stream.reset()
        return self.decoder.reset()

    def push(self, frame: np.ndarray, frame_index: int) -> Step:
        """Add one (20, >=3) frame at `frame_index` (1-based, the model's frame rate); what that did."""
        with self.timer.section("window"):
            f = features.frame_features(frame[None], previous=self._prev)[0]
            self._prev = frame
            x = self._next_window(f) if self._stream is None else None
        if self._stream is None and x is None:
            return NOTHING
        with self.timer.section("infer"):
            probs = self.model.infer(x)[0] if self._stream is None else self._stream.push(f)
        if probs is None:  # a stream model between windows
            return NOTHING
        with self.timer.section("decode"):
            decision = self.decoder.decide_next(probs)
            events = self.decoder.advance(decision, frame_index)
        self._windows += 1
        return Step(self._windows - 1, probs, decision, tuple(events))

    def _next_window(self, f: np.ndarray) -> np.ndarray | None:
        """A window model: `f` into the ring; the (1, W, 20, 9) window ending at it when one is due, else None."""
        slot = self._count % self.window
        self._ring[slot] = f
        self._ring[slot + self.window] = f
        self._count += 1
        if self._count < self.window or (self._count - self.window) % self.stride:
            return None
        start = self._count % self.window
        return features.window_features(self._ring[start : start + self.window])[None]

    def finish(self) -> list[DecoderEvent]:
        return self.decoder.finish()
