"""Our recording format: what any source saw, with the sensor's timestamps, replayable at the recorded rate.

JSON lines (UTF-8), so a recording grows frame by frame (a crash or Ctrl-C keeps everything written so far), any
language reads it, and `head -1` shows where it came from:

    line 1   header  {"format": "gesturelink-recording", "version": 1, "frame_rate_hz": 120.0 | null,
                      "source": {"type": "leap", ...}, "joints": ["palm", ...], "values": ["x", "y", "z", "qx",
                      "qy", "qz", "qw"], "units": {...}, "created": "2026-01-01T12:00:00+00:00"}
    line 2.. frame   {"t_us": 1234567, "joints": [140 numbers]}    20 joints x 7 values, row-major, metres
                     {"t_us": 1234575, "joints": null}             the sensor saw no (configured) hand
                     {"t_us": 1234583, "joints": [...], "mirrored": true}   a left hand, mirrored (edge.frames)

Joints are in the training frame (edge.frames), whatever the sensor's mounting. Version 2 added "mirrored"
(optional, default false); version 1 files read as before.

`t_us` is the sensor's clock in microseconds: an integer, 0 <= t_us <= 2^53 (exact in the resampler's float
arithmetic; 285 years), strictly increasing (the writer skips a repeat or reversal, so a file holding one was edited
and is refused, naming the line). A jump forward is allowed: replay treats any gap longer than the resampler's limit
as a reset and never sleeps through it (edge.runtime.replay). Joint values are JSON numbers (not strings), finite
and in the range of edge.skeleton.out_of_range. A tracking glitch (edge.glitch: a hand beyond the sensor's reach,
or a jump no hand makes) is written and read like any frame, for the runtime to drop; a file that is mostly
glitches is refused. `frame_rate_hz` is the nominal rate when the source knows
one (a file, the synthetic hand), else null: the timestamps are what replay follows.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import IO, Any

import numpy as np

from edge import glitch
from edge.errors import InputError, read_lines
from edge.runtime.base import FRAME_SHAPE, Sample
from edge.skeleton import JOINTS, NUM_JOINTS, VALUES_PER_JOINT, describe_value, out_of_range

FORMAT = "gesturelink-recording"
VERSION = 2
READS = (1, 2)
VALUES = ("x", "y", "z", "qx", "qy", "qz", "qw")
UNITS = {"position": "m", "rotation": "unit quaternion x, y, z, w", "t_us": "microseconds, sensor clock"}
MAX_T_US = 2**53
MAX_RATE_HZ = 1000.0  # no hand tracker streams faster; a Leap does 15-120 Hz
FLUSH_EVERY_S = 1.0  # at most a second of frames lost if the box loses power mid-recording

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Recording:
    header: dict[str, Any]
    times_us: np.ndarray  # (N,) int64, strictly increasing
    joints: np.ndarray  # (N, 20, 7) float32; rows where `present` is False are zeros
    present: np.ndarray  # (N,) bool: False is the "no hand" marker
    mirrored: np.ndarray  # (N,) bool: a left hand mirrored into the training hand (LEFT and RIGHT swap meaning)


def make_header(source: dict[str, Any], frame_rate_hz: float | None) -> dict[str, Any]:
    return {
        "format": FORMAT,
        "version": VERSION,
        "frame_rate_hz": frame_rate_hz,
        "source": source,
        "joints": list(JOINTS),
        "values": list(VALUES),
        "units": UNITS,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }


def is_recording(path: Path) -> bool:
    """Whether `path` starts like one of our recordings (a SHREC'21 sequence starts with a number)."""
    try:
        with path.open("rb") as f:
            return f.read(1) == b"{"
    except OSError:
        return False


class RecordingWriter:
    """Append samples to a new recording; use as a context manager so the file is always closed."""

    def __init__(self, path: str | Path, header: dict[str, Any]):
        self.path = Path(path)
        self.header = header
        self.frames = 0
        self._file: IO[str] | None = None
        self._last_t: int | None = None
        self._flushed = 0.0

    def __enter__(self) -> "RecordingWriter":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("w", encoding="utf-8")
        self._file.write(json.dumps(self.header) + "\n")
        log.info("Recording to %s (source %s)", self.path, self.header["source"].get("type"))
        return self

    def __exit__(self, exc_type: Any, *exc: Any) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
            if exc_type is not None and exc_type is not KeyboardInterrupt and self.frames == 0:
                self.path.unlink(missing_ok=True)  # the source failed before its first frame: leave no empty file
                return
            log.info("Closed %s: %d frames", self.path, self.frames)

    def write(self, sample: Sample) -> bool:
        """Write one sample; a timestamp that does not increase is skipped (False), never written out of order."""
        assert self._file is not None, "use RecordingWriter as a context manager"
        if self._last_t is not None and sample.time_us <= self._last_t:
            return False
        self._last_t = sample.time_us
        if sample.joints is None:
            body = "null"
        else:  # 9 significant digits: float32 values read back bit-identical
            body = "[" + ",".join(f"{v:.9g}" for v in np.asarray(sample.joints, np.float32).ravel().tolist()) + "]"
        mirrored = ',"mirrored":true' if sample.mirrored else ""
        self._file.write(f'{{"t_us":{int(sample.time_us)},"joints":{body}{mirrored}}}\n')
        self.frames += 1
        now = time.monotonic()
        if now - self._flushed > FLUSH_EVERY_S:
            self._file.flush()
            self._flushed = now
        return True


def read_recording(path: str | Path) -> Recording:
    """Read a whole recording; anything malformed is an InputError naming the file, the line and the field."""
    path = Path(path)
    lines = read_lines(path, "recording")
    if not lines:
        raise InputError(path, "empty file, expected a gesturelink recording")
    header = _parse_header(path, lines[0])
    body = [(n, line) for n, line in enumerate(lines[1:], start=2) if line.strip()]
    times = np.empty(len(body), dtype=np.int64)
    joints = np.zeros((len(body),) + FRAME_SHAPE, dtype=np.float32)
    present = np.zeros(len(body), dtype=bool)
    mirrored = np.zeros(len(body), dtype=bool)
    for i, (n, line) in enumerate(body):
        times[i], frame, mirrored[i] = _parse_frame(path, n, line)
        if i and times[i] <= times[i - 1]:
            raise InputError(path, f"t_us {times[i]} does not increase (previous {times[i - 1]})", line=n, field="t_us")
        if frame is not None:
            joints[i], present[i] = frame, True
    if not len(body):
        raise InputError(path, "recording has no frames")
    glitch.check_file(path, times, joints, present, line_of=lambda frame: body[frame - 1][0])
    return Recording(header, times, joints, present, mirrored)


def _parse_header(path: Path, line: str) -> dict[str, Any]:
    try:
        header = json.loads(line)
    except (ValueError, RecursionError):
        header = None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise InputError(path, f"not a {FORMAT} file (first line must be its JSON header)", line=1)
    version = header.get("version")
    if type(version) is not int or version not in READS:
        raise InputError(path, f"version {_short(version)}, this build reads {READS}", line=1, field="version")
    rate = header.get("frame_rate_hz")
    if rate is not None and not (_is_number(rate) and 0 < rate <= MAX_RATE_HZ):
        raise InputError(path, f"must be a number in (0, {MAX_RATE_HZ:g}] or null, got {_short(rate)}", line=1,
                         field="frame_rate_hz")
    if header.get("joints", list(JOINTS)) != list(JOINTS):
        raise InputError(path, "joint layout differs from edge.skeleton.JOINTS", line=1, field="joints")
    return header


def _parse_frame(path: Path, n: int, line: str) -> tuple[int, np.ndarray | None, bool]:
    try:
        doc = json.loads(line)
    except (ValueError, RecursionError) as e:  # RecursionError: arrays nested thousands deep
        raise InputError(path, f"not JSON: {str(e)[:80]}", line=n) from None
    if not isinstance(doc, dict) or not {"t_us", "joints"} <= set(doc) <= {"t_us", "joints", "mirrored"}:
        raise InputError(path, "expected an object with t_us, joints and optionally mirrored", line=n)
    mirrored = doc.get("mirrored", False)
    if not isinstance(mirrored, bool):
        raise InputError(path, f"must be true or false, got {_short(mirrored)}", line=n, field="mirrored")
    t = doc["t_us"]
    if not isinstance(t, int) or isinstance(t, bool) or not 0 <= t <= MAX_T_US:
        raise InputError(path, f"must be an integer 0..2^53, got {_short(t)}", line=n, field="t_us")
    values = doc["joints"]
    if values is None:
        return t, None, False
    size = NUM_JOINTS * VALUES_PER_JOINT
    if not isinstance(values, list) or len(values) != size:
        raise InputError(path, f"expected a list of {size} numbers or null, got {_short(values)}", line=n,
                         field="joints")
    for i, v in enumerate(values):
        if not _is_number(v):  # "0.1" is text, not a number; json.loads takes NaN and Infinity, which are not finite
            raise InputError(path, f"not a finite number: {_short(v)}", line=n, field=f"joints[{i}]")
    frame = np.array(values, dtype=np.float64)
    bad = np.flatnonzero(out_of_range(frame))
    if bad.size:
        i = int(bad[0])
        raise InputError(path, f"{values[i]!r} is not finite or out of range ({describe_value(i)})", line=n,
                         field=f"joints[{i}]")
    return t, frame.astype(np.float32).reshape(FRAME_SHAPE), mirrored


def _is_number(v: Any) -> bool:
    """A JSON number as json.loads gives it: int or float, not bool; finite (a huge int is out of range anyway)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    return math.isfinite(v) if isinstance(v, float) else abs(v) < 2**63


def _short(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."
