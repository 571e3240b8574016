"""SHREC'21 files: sequences (one frame of 20 x 7 values per line), annotations and submissions.

Annotation and submission lines share one format: `seqID;LABEL;start;end;LABEL;start;end;...;`, frames 1-based,
end inclusive. The training annotations have CRLF endings, trailing spaces, unsorted rows, and one known defect
(sequence 64: `TAP;1135;162`, an end before its start), which `DefectPolicy` decides about explicitly.

The repair rule (REPAIR, the default): an end that lost its leading digits gets them back from the start (the
smallest number >= start ending in the written digits: 162 after 1135 is 1162). The result is used only when it is
plausible: inside its sequence (when the sequence lengths are known) and no longer than the longest well-formed
gesture of its class in the same file. Otherwise the interval stays in the ground truth as written, which is what the
official script's arithmetic scores: with end < start, overlap / (end - start) is >= 1 for every prediction in the
sequence (both are negative, the overlap at least as much), so each prediction there "overlaps" it. Every defect,
repaired or not, is logged as a warning and listed in `Annotations.defects`.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

import numpy as np

from edge import glitch, skeleton, vocabulary
from edge.errors import InputError, read_lines
from edge.skeleton import NUM_JOINTS, VALUES_PER_JOINT

log = logging.getLogger(__name__)

FRAME_RATE_HZ = 50.0  # SHREC'21 capture rate; the files carry no timestamps
VALUES_PER_FRAME = NUM_JOINTS * VALUES_PER_JOINT
MAX_INDEX = 10_000_000  # largest sequence id or frame number read: 55 hours at 50 Hz, far past any real file
DATA_ENV = "GESTURELINK_DATA"  # folder holding training_set/ (or a SHREC'21-format folder itself)


@dataclass(frozen=True, order=True)
class Interval:
    """One gesture in a sequence: frames 1-based, `end` inclusive."""

    start: int
    end: int
    label: str

    @property
    def frames(self) -> int:
        return self.end - self.start + 1


class DefectPolicy(StrEnum):
    """What to do with an annotated interval whose end is before its start."""

    REPAIR = "repair"  # restore the end's dropped leading digits when plausible (162 after 1135 -> 1162), else keep
    #                    the interval as written, as the official script scores it; warn either way
    DROP = "drop"  # leave the interval out (its frames then count as "no gesture"); warn
    ERROR = "error"  # refuse the file


@dataclass(frozen=True)
class Defect:
    path: str
    line: int
    sequence: int
    written: Interval  # as written (end < start)
    action: DefectPolicy
    result: Interval | None  # what was kept: the repaired interval, `written` itself (not repaired), None (dropped)
    why: str = ""  # why a repair was not used

    def __str__(self) -> str:
        w = self.written
        if self.result is None:
            kept = "dropped"
        elif self.result == w:
            kept = (f"kept as written, as the official script scores it (every prediction in the sequence overlaps "
                    f"it): {self.why}")
        else:
            kept = f"repaired to {self.result.start};{self.result.end}"
        return f"{self.path}:{self.line}: sequence {self.sequence}: {w.label};{w.start};{w.end} ends before it starts; {kept}"


@dataclass(frozen=True)
class Annotations:
    """Ground truth (or a submission) per sequence id, intervals sorted by start; and the defects found."""

    path: str
    sequences: dict[int, tuple[Interval, ...]]
    defects: tuple[Defect, ...] = ()

    @property
    def num_gestures(self) -> int:
        return sum(len(v) for v in self.sequences.values())


# ---- sequences -----------------------------------------------------------------------------------------------------


def read_sequence(path: str | Path) -> np.ndarray:
    """(T, 20, 7) float32 frames of a SHREC'21 sequence file: per joint x, y, z (m), then quaternion x, y, z, w.

    Every line holds exactly 140 values (a trailing `;` allowed), each finite and in the range of
    edge.skeleton.out_of_range; anything else is an InputError naming the line and the joint value. Tracking
    glitches (edge.glitch) are returned with the rest, for the consumer to drop; a file that is mostly glitches is
    an InputError naming their count."""
    path = Path(path)
    lines = read_lines(path, "sequence")
    while lines and not lines[-1].strip():
        lines.pop()  # files end with a blank line
    if not lines:
        raise InputError(path, "sequence has no frames")
    rows = [line.strip().removesuffix(";").split(";") for line in lines]
    for n, fields in enumerate(rows, start=1):  # counted per line: 141 + 139 values must not read as two frames
        if len(fields) != VALUES_PER_FRAME:
            raise InputError(path, f"expected {VALUES_PER_FRAME} values, found {len(fields)}", line=n)
    try:
        flat = np.array([f for fields in rows for f in fields], dtype=np.float64)
    except ValueError:
        flat = None
    if flat is None or skeleton.out_of_range(flat).any():
        _locate_bad_value(path, rows)
    frames = flat.astype(np.float32).reshape(len(lines), NUM_JOINTS, VALUES_PER_JOINT)
    glitch.check_file(path, frame_times_us(len(frames)), frames, np.ones(len(frames), dtype=bool))
    return frames


def frame_times_us(n: int, rate_hz: float = FRAME_RATE_HZ) -> np.ndarray:
    """(n,) int64 sensor times of a SHREC'21 file's frames, which carry none: frame i (from 0) at i / rate."""
    return np.round(np.arange(n) * (1e6 / rate_hz)).astype(np.int64)


def _locate_bad_value(path: Path, rows: list[list[str]]) -> None:
    """The slow path, once the fast parse has failed: raise for the first value that is not a number in range."""
    for n, fields in enumerate(rows, start=1):
        for i, f in enumerate(fields):
            try:
                v = float(f)
            except ValueError:
                raise InputError(path, f"not a number: {f!r}", line=n, field=skeleton.describe_value(i)) from None
            one = np.zeros(VALUES_PER_FRAME)
            one[i] = v
            if skeleton.out_of_range(one)[i]:
                limit = skeleton.POSITION_LIMIT_M if i % VALUES_PER_JOINT < 3 else skeleton.QUATERNION_LIMIT
                raise InputError(path, f"{f.strip()} is not finite or beyond +-{limit:g}", line=n,
                                 field=skeleton.describe_value(i))
    raise AssertionError("the fast parse failed but every value reads")  # float() and numpy agree on syntax


def write_sequence(path: str | Path, frames: np.ndarray) -> None:
    """Write (T, 20, 7) frames in the SHREC'21 format; float32 values read back identical (9 significant digits)."""
    frames = np.asarray(frames, dtype=np.float32).reshape(len(frames), VALUES_PER_FRAME)
    rows = (";".join(f"{v:.9g}" for v in row.tolist()) + ";" for row in frames)
    _write_atomic(Path(path), "\n".join(rows) + "\n\n")


def sequence_files(folder: str | Path) -> dict[int, Path]:
    """`DIR/sequences/<id>.txt` by integer id, ascending."""
    folder = Path(folder)
    seq_dir = folder / "sequences"
    if not seq_dir.is_dir():
        raise InputError(folder, "not a SHREC'21 folder: no sequences/ inside")
    files = {int(p.stem): p for p in seq_dir.glob("*.txt") if p.stem.isdigit()}
    if not files:
        raise InputError(seq_dir, "no <id>.txt sequence files")
    return dict(sorted(files.items()))


def find_annotations(folder: str | Path) -> Path:
    """The annotation file of a SHREC'21-format folder (`annotations*.txt`)."""
    found = sorted(Path(folder).glob("annotations*.txt"))
    if len(found) != 1:
        raise InputError(folder, f"expected one annotations*.txt, found {len(found)}")
    return found[0]


def training_set(root: str | Path | None = None) -> Path:
    """The unpacked SHREC'21 training folder: `root` if given, else $GESTURELINK_DATA, else ./data."""
    base = Path(root or os.environ.get(DATA_ENV) or "data")
    for candidate in (base, base / "training_set"):
        if (candidate / "sequences").is_dir():
            return candidate
    raise InputError(base, f"no SHREC'21 training set here; run `make data` or set {DATA_ENV}")


# ---- annotations and submissions -----------------------------------------------------------------------------------


def read_annotations(path: str | Path, policy: DefectPolicy = DefectPolicy.REPAIR,
                     lengths: dict[int, int] | SequenceLengths | None = None) -> Annotations:
    """Read a ground-truth annotation file: tolerant of CRLF, trailing spaces and unsorted rows; strict otherwise.
    `lengths` (frames per sequence id, e.g. `SequenceLengths(folder)`) lets a repair be checked against its
    sequence."""
    return _read_intervals(Path(path), policy=policy, strict_order=False, lengths=lengths or {})


def read_submission(path: str | Path) -> Annotations:
    """Read a submission: the annotation format, ascending sequence ids, no interval ending before it starts."""
    return _read_intervals(Path(path), policy=DefectPolicy.ERROR, strict_order=True)


def write_submission(path: str | Path, predictions: dict[int, list[Interval] | tuple[Interval, ...]]) -> None:
    """Write the official submission format: one line per sequence, ascending ids, intervals by start."""
    lines = []
    for seq in sorted(predictions):
        body = "".join(f"{iv.label};{iv.start};{iv.end};" for iv in sorted(predictions[seq]))
        lines.append(f"{seq};{body}")
    _write_atomic(Path(path), "\n".join(lines) + "\n")


class SequenceLengths:
    """Frames per sequence id of a SHREC'21-format folder, counted (non-blank lines, values not parsed) only when
    asked, so a reader checking one repair reads one file: `lengths.get(64)` -> 2327, or None without that file."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self._known: dict[int, int | None] = {}

    def get(self, seq: int) -> int | None:
        if seq not in self._known:
            path = self.folder / "sequences" / f"{seq}.txt"
            self._known[seq] = sum(1 for ln in read_lines(path, "sequence") if ln.strip()) if path.is_file() else None
        return self._known[seq]


def _read_intervals(path: Path, policy: DefectPolicy, strict_order: bool,
                    lengths: dict[int, int] | SequenceLengths | None = None) -> Annotations:
    rows: list[tuple[int, int, list[Interval]]] = []  # (line, sequence, intervals as written)
    seen: set[int] = set()
    last = 0
    for n, raw in enumerate(read_lines(path, "annotation file"), start=1):
        line = raw.strip()
        if not line:
            continue
        fields = line.rstrip(";").split(";")
        seq = _parse_int(path, n, "sequence id", fields[0])
        if seq in seen:
            raise InputError(path, f"sequence {seq} appears twice", line=n, field="sequence id")
        if strict_order and seq < last:
            raise InputError(path, f"sequence {seq} after {last}: ids must ascend", line=n, field="sequence id")
        seen.add(seq)
        last = seq
        body = fields[1:] if fields[1:] != [""] else []
        if len(body) % 3:
            raise InputError(path, f"{len(body)} fields after the id; expected LABEL;start;end triples", line=n)
        rows.append((n, seq, [_parse_interval(path, n, k // 3 + 1, body[k : k + 3]) for k in range(0, len(body), 3)]))
    longest: dict[str, int] = {}  # the plausibility bound of a repair: the longest well-formed gesture per class
    for _, _, ivs in rows:
        for iv in ivs:
            if iv.end >= iv.start:
                longest[iv.label] = max(longest.get(iv.label, 0), iv.frames)
    sequences: dict[int, tuple[Interval, ...]] = {}
    defects: list[Defect] = []
    for n, seq, written in rows:
        intervals = []
        for iv in written:
            if iv.end < iv.start:
                defect = _handle_defect(path, n, seq, iv, policy, longest.get(iv.label), (lengths or {}).get(seq))
                defects.append(defect)
                log.warning("%s", defect)
                if defect.result is None:
                    continue
                iv = defect.result
            intervals.append(iv)
        sequences[seq] = tuple(sorted(intervals))
    return Annotations(str(path), dict(sorted(sequences.items())), tuple(defects))


def _parse_int(path: Path, line: int, field: str, text: str) -> int:
    try:
        value = int(text.strip())
    except ValueError:
        raise InputError(path, f"not an integer: {text.strip()[:40]!r}", line=line, field=field) from None
    if not 1 <= value <= MAX_INDEX:
        raise InputError(path, f"must be 1..{MAX_INDEX}, got {value}", line=line, field=field)
    return value


def _parse_interval(path: Path, line: int, number: int, fields: list[str]) -> Interval:
    label = fields[0].strip()
    if not vocabulary.is_gesture(label):
        known = ", ".join(vocabulary.GESTURE_NAMES)
        raise InputError(path, f"unknown class {label!r} (known: {known})", line=line, field=f"gesture {number} label")
    start = _parse_int(path, line, f"gesture {number} start", fields[1])
    end = _parse_int(path, line, f"gesture {number} end", fields[2])
    return Interval(start, end, label)


def _handle_defect(path: Path, line: int, seq: int, iv: Interval, policy: DefectPolicy, longest: int | None,
                   length: int | None) -> Defect:
    if policy is DefectPolicy.ERROR:
        raise InputError(path, f"{iv.label};{iv.start};{iv.end}: end before start", line=line, field="interval")
    if policy is DefectPolicy.DROP:
        return Defect(str(path), line, seq, iv, policy, None)
    fixed = _repair(iv)
    if longest is None:
        why = f"no well-formed {iv.label} in the file to bound a repair to {fixed.start};{fixed.end}"
    elif fixed.frames > longest:
        why = f"a repair to {fixed.start};{fixed.end} is {fixed.frames} frames, longer than the file's longest {iv.label} ({longest})"
    elif length is not None and fixed.end > length:
        why = f"a repair to {fixed.start};{fixed.end} ends past the sequence's {length} frames"
    else:
        return Defect(str(path), line, seq, iv, policy, fixed)
    return Defect(str(path), line, seq, iv, policy, iv, why)


def _repair(iv: Interval) -> Interval:
    """Restore the leading digits a typo dropped from `end`: the smallest number >= start that ends in end's digits
    (1135;162 -> 1162, 1135;16 -> 1216; never a number with more digits spliced in, as 11316 would be)."""
    unit = 10 ** len(str(iv.end))
    candidate = iv.start // unit * unit + iv.end
    if candidate < iv.start:
        candidate += unit
    return Interval(iv.start, candidate, iv.label)


def _write_atomic(path: Path, text: str) -> None:
    """Write through a temporary file and rename, so a crash never leaves half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)
