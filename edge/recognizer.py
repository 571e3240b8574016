"""Streaming recognition: frames in, gesture events out. The live runtime and the offline `detect` both run exactly
this, frame by frame, whichever of the two kinds of model the contract names:

- a window model: a ring buffer of per-frame features yields a whole window every `stride` frames, and ONNX Runtime
  scores it;
- a stream model (`StreamState`): every `stride` frames, the new frames go in with the cached tokens of the frames
  before them; the graph encodes only the new frames and runs the temporal encoder over the window, so a frame's
  graph convolution is computed once however many windows it belongs to.

Either way the shared decoder turns the window probabilities into events.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from edge import features
from edge.decoder import Decision, Decoder, DecoderConfig, DecoderEvent
from edge.model import OnnxModel
from edge.skeleton import NUM_JOINTS
from edge.timing import StageTimer


class StreamState:
    """A stream model's state over one stream: the tokens and palm positions of the last W frames (each written
    twice, W apart, so the last W are one contiguous slice) and the frames of the stride in progress."""

    def __init__(self, model: OnnxModel):
        c = model.contract
        if c.kind != "stream":
            raise ValueError(f"{model.path}: a {c.kind} model, not a stream model")
        self.model, self.window, self.stride = model, c.window, c.stride
        self._tokens = np.zeros((2 * c.window, c.token_dim), dtype=np.float32)
        self._palm = np.zeros((2 * c.window, 3), dtype=np.float32)
        self._pending = np.zeros((1, c.stride, NUM_JOINTS, features.CHANNELS), dtype=np.float32)
        self.reset()

    def reset(self) -> None:
        self._count = 0  # frames pushed since the start (or the last reset)

    def push(self, feats: np.ndarray) -> np.ndarray | None:
        """One frame's (20, 9) features; the probabilities of the window ending at it when one is due, else None.
        A step runs every `stride` frames from the first; its probabilities count once W frames are in (before
        that, the tokens it returns are all it is for)."""
        W, S = self.window, self.stride
        k = self._count % S
        self._pending[0, k] = feats
        slot = self._count % W
        self._palm[slot] = self._palm[slot + W] = feats[0, 6:9]
        self._count += 1
        if k != S - 1:
            return None
        start = self._count % W  # the window's first frame in the ring: frames count-W+1 .. count
        cache_start = (self._count - S) % W  # the cache: the W frames before the S new ones
        probs, tokens = self.model.step(self._pending, self._tokens[None, cache_start : cache_start + W],
                                        self._palm[None, start : start + W])
        for j in range(S):
            slot = (self._count - S + j) % W
            self._tokens[slot] = self._tokens[slot + W] = tokens[0, j]
        return probs[0] if self._count >= W else None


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
