"""SHREC'21 files: sequences (one frame of 20 x 7 values per line), annotations and submissions.

Annotation and submission lines share one format: `seqID;LABEL;start;end;LABEL;start;end;...;`, frames 1-based,
end inclusive. The training annotations have CRLF endings, trailing spaces, unsorted rows, and one known defect
(sequence 64: `TAP;1135;162`, an end before its start), which `DefectPolicy` decides about explicitly.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

import numpy as np

from edge import vocabulary
from edge.errors import InputError
from edge.skeleton import NUM_JOINTS, VALUES_PER_JOINT

log = logging.getLogger(__name__)

FRAME_RATE_HZ = 50.0  # SHREC'21 capture rate; the files carry no timestamps
VALUES_PER_FRAME = NUM_JOINTS * VALUES_PER_JOINT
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

    REPAIR = "repair"  # restore the end's dropped leading digits from the start (162 after 1135 -> 1162); warn
    DROP = "drop"  # leave the interval out (its frames then count as "no gesture"); warn
    ERROR = "error"  # refuse the file


@dataclass(frozen=True)
class Defect:
    path: str
    line: int
    sequence: int
    written: Interval  # as written (end < start)
    action: DefectPolicy
    result: Interval | None  # what was kept: the repaired interval, or None when dropped

    def __str__(self) -> str:
        kept = "dropped" if self.result is None else f"repaired to {self.result.start};{self.result.end}"
        w = self.written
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
    """(T, 20, 7) float32 frames of a SHREC'21 sequence file: per joint x, y, z (m), then quaternion x, y, z, w."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(path, f"cannot read sequence: {e}") from None
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()  # files end with a blank line
    if not lines:
        raise InputError(path, "sequence has no frames")
    try:
        flat = np.array(" ".join(lines).replace(";", " ").split(), dtype=np.float32)
    except ValueError:
        flat = None
    if flat is None or flat.size != len(lines) * VALUES_PER_FRAME or not np.isfinite(flat).all():
        _locate_bad_frame(path, lines)  # slow path: find the line and field at fault
    return flat.reshape(len(lines), NUM_JOINTS, VALUES_PER_JOINT)


def _locate_bad_frame(path: Path, lines: list[str]) -> None:
    for n, line in enumerate(lines, start=1):
        fields = line.strip().rstrip(";").split(";")
        if len(fields) != VALUES_PER_FRAME:
            raise InputError(path, f"expected {VALUES_PER_FRAME} values, found {len(fields)}", line=n)
        for i, f in enumerate(fields):
            try:
                v = float(f)
            except ValueError:
                v = None
            if v is None or not np.isfinite(v):
                joint, k = divmod(i, VALUES_PER_JOINT)
                raise InputError(path, f"not a finite number: {f!r}", line=n, field=f"joint {joint} value {k}")
    raise InputError(path, "malformed sequence")  # unreachable unless the fast parse disagreed with float()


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


def read_annotations(path: str | Path, policy: DefectPolicy = DefectPolicy.REPAIR) -> Annotations:
    """Read a ground-truth annotation file: tolerant of CRLF, trailing spaces and unsorted rows; strict otherwise."""
    return _read_intervals(Path(path), policy=policy, strict_order=False)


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


def _read_intervals(path: Path, policy: DefectPolicy, strict_order: bool) -> Annotations:
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(path, f"cannot read: {e}") from None
    sequences: dict[int, tuple[Interval, ...]] = {}
    defects: list[Defect] = []
    last = 0
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        fields = line.rstrip(";").split(";")
        seq = _parse_int(path, n, "sequence id", fields[0])
        if seq in sequences:
            raise InputError(path, f"sequence {seq} appears twice", line=n, field="sequence id")
        if strict_order and seq < last:
            raise InputError(path, f"sequence {seq} after {last}: ids must ascend", line=n, field="sequence id")
        last = seq
        body = fields[1:] if fields[1:] != [""] else []
        if len(body) % 3:
            raise InputError(path, f"{len(body)} fields after the id; expected LABEL;start;end triples", line=n)
        intervals = []
        for k in range(0, len(body), 3):
            iv = _parse_interval(path, n, k // 3 + 1, body[k : k + 3])
            if iv.end < iv.start:
                defect = _handle_defect(path, n, seq, iv, policy)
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
        raise InputError(path, f"not an integer: {text!r}", line=line, field=field) from None
    if value < 1:
        raise InputError(path, f"must be >= 1, got {value}", line=line, field=field)
    return value


def _parse_interval(path: Path, line: int, number: int, fields: list[str]) -> Interval:
    label = fields[0].strip()
    if not vocabulary.is_gesture(label):
        known = ", ".join(vocabulary.GESTURE_NAMES)
        raise InputError(path, f"unknown class {label!r} (known: {known})", line=line, field=f"gesture {number} label")
    start = _parse_int(path, line, f"gesture {number} start", fields[1])
    end = _parse_int(path, line, f"gesture {number} end", fields[2])
    return Interval(start, end, label)


def _handle_defect(path: Path, line: int, seq: int, iv: Interval, policy: DefectPolicy) -> Defect:
    if policy is DefectPolicy.ERROR:
        raise InputError(path, f"{iv.label};{iv.start};{iv.end}: end before start", line=line, field="interval")
    result = None
    if policy is DefectPolicy.REPAIR:
        result = _repair(iv)
        if result is None:
            raise InputError(path, f"{iv.label};{iv.start};{iv.end}: end before start, not repairable", line=line)
    return Defect(str(path), line, seq, iv, policy, result)


def _repair(iv: Interval) -> Interval | None:
    """Restore the leading digits a typo dropped from `end`: the smallest start-prefix + end that is >= start."""
    s, e = str(iv.start), str(iv.end)
    for cut in range(len(s) - len(e), len(s) + 1):
        if cut < 0:
            continue
        candidate = int(s[:cut] + e) if s[:cut] + e else 0
        if candidate >= iv.start:
            return Interval(iv.start, candidate, iv.label)
    return None


def _write_atomic(path: Path, text: str) -> None:
    """Write through a temporary file and rename, so a crash never leaves half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)
