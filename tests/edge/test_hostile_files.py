"""Property tests (hypothesis) for every file reader: SHREC'21 sequences, annotations, submissions, delays files and
gesturelink recordings. Each generated file either parses into validated, finite values in their stated range, or
fails with an InputError of one line that starts with the file's path (and names the line where there is one);
never another exception, never a hang (pytest-timeout bounds each test)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from edge import scoring, shrec, skeleton, vocabulary
from edge.errors import InputError
from edge.runtime import recording
from tests.edge.hostile import (HOSTILE_JSON_NUMBERS, READER, corrupt, json_values, labels, line_named, one_line,
                                value_text)

pytestmark = pytest.mark.timeout(300)
GOOD = [f"{v:.7g}" for v in (0.2894853, 2.356808, 0.4081321, -0.3671365, -0.7157695, 0.2872085, 0.5199963)] * 20


# ---- SHREC'21 sequences --------------------------------------------------------------------------------------------


def parsed_or_refused(path, data: bytes, read):
    """`data` written to `path` and read: what `read` parsed, or None when it refused it in one line that names
    the file (hypothesis counts each outcome)."""
    path.write_bytes(data)
    try:
        out = read(path)
    except InputError as e:
        event("refused")
        one_line(e, path)
        return None
    event("parsed")
    return out


@st.composite
def sequence_files(draw) -> bytes:
    """Mostly good 140-value lines, each maybe mutated: a value replaced, values added, dropped or moved to the next
    line (the 141 + 139 case), a blank line inside, CRLF, a doubled trailing ';'."""
    lines = [list(GOOD) for _ in range(draw(st.integers(0, 6)))]
    for row in lines:
        for _ in range(draw(st.sampled_from([0, 0, 0, 0, 0, 0, 1, 2]))):
            op = draw(st.sampled_from(["value", "add", "drop", "blank"]))
            if op == "value" and row:
                row[draw(st.integers(0, len(row) - 1))] = draw(value_text())
            elif op == "add":
                row.append(draw(value_text()))
            elif op == "drop" and row:
                row.pop()
            elif op == "blank":
                row.clear()
    if len(lines) > 1 and draw(st.integers(0, 3)) == 0:  # shift one value from a line to the next
        k = draw(st.integers(0, len(lines) - 2))
        if lines[k]:
            lines[k + 1].insert(0, lines[k].pop())
    end = draw(st.sampled_from([";", "", ";;"]))
    eol = draw(st.sampled_from(["\n", "\r\n"]))
    text = eol.join(";".join(r) + (end if r else "") for r in lines) + draw(st.sampled_from(["\n\n", "\n", ""]))
    return corrupt(text.encode(), draw)


def _check_sequence(path, data: bytes) -> None:
    try:
        frames = shrec.read_sequence(path)
    except InputError as e:
        event("refused")
        msg = one_line(e, path)
        n = line_named(msg, path)
        assert n is None or 1 <= n <= data.count(b"\n") + 1
        return
    event("parsed")
    assert frames.dtype == np.float32 and frames.shape[1:] == (20, 7) and len(frames) >= 1
    assert not skeleton.out_of_range(frames).any()
    lines = data.decode().split("\n")
    body = [ln.strip() for ln in lines]
    while body and not body[-1]:
        body.pop()
    # parsed only when every line had exactly 140 values: nothing was read shifted
    assert len(frames) == len(body) and all(len(ln.removesuffix(";").split(";")) == 140 for ln in body)


@READER
@given(data=sequence_files())
def test_sequence_files(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("seq") / "1.txt"
    path.write_bytes(data)
    _check_sequence(path, data)


@READER
@given(data=st.binary(max_size=400))
def test_sequence_files_of_random_bytes(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("seq") / "1.txt"
    path.write_bytes(data)
    _check_sequence(path, data)


def test_the_attackers_sequences(tmp_path):
    """The two found: 141 + 139 values on adjacent lines (read shifted, exit 0), and 1e39 (no line number)."""
    a, b = list(GOOD), list(GOOD)
    b.insert(0, a.pop())
    (tmp_path / "1.txt").write_text(";".join(GOOD) + ";\n" + ";".join(a) + ";\n" + ";".join(b) + ";\n")
    with pytest.raises(InputError, match=r"1\.txt:2: expected 140 values, found 139"):
        shrec.read_sequence(tmp_path / "1.txt")
    c = list(GOOD)
    c[9] = "1e39"
    (tmp_path / "2.txt").write_text(";".join(GOOD) + ";\n" + ";".join(c) + ";\n")
    with pytest.raises(InputError, match=r"2\.txt:2: joint 1 \(thumbA\) z: 1e39 is not finite or beyond \+-1000"):
        shrec.read_sequence(tmp_path / "2.txt")


# ---- annotations and submissions -----------------------------------------------------------------------------------


def _number_field():
    return st.one_of(st.integers(1, 3000).map(str), st.integers(-5, 10**12).map(str), st.sampled_from(
        ["", "x", "1.5", " 12 ", "1e3", "0", "-1", "9" * 30, "١٢"]))


@st.composite
def annotation_files(draw) -> bytes:
    rows = []
    for seq in draw(st.lists(st.integers(1, 6), max_size=5, unique=True)) if draw(st.integers(0, 5)) else draw(
            st.lists(st.integers(1, 6), max_size=5)):
        fields = [str(seq)]
        for _ in range(draw(st.integers(0, 4))):
            start = draw(st.integers(1, 3000))
            end = draw(st.one_of(st.integers(start, start + 300), st.integers(1, start - 1) if start > 1 else
                                 st.just(start), st.integers(1, 99)))  # defects too, some with dropped digits
            label = draw(st.one_of(st.sampled_from(["TAP", "ONE", "GRAB"]), labels))
            fields += [label, str(start), str(end)]
        if draw(st.integers(0, 8)) == 0 and len(fields) > 1:
            fields[draw(st.integers(0, len(fields) - 1))] = draw(_number_field())
        if draw(st.integers(0, 12)) == 0:
            fields.pop()
        rows.append(";".join(fields) + ";" + draw(st.sampled_from(["", " ", "  "])))
    text = draw(st.sampled_from(["\n", "\r\n"])).join(rows) + "\n"
    return corrupt(text.encode(), draw)


def _check_intervals(path, data: bytes, submission: bool) -> None:
    try:
        ann = shrec.read_submission(path) if submission else shrec.read_annotations(path)
    except InputError as e:
        event("refused")
        msg = one_line(e, path)
        n = line_named(msg, path)
        assert n is None or 1 <= n <= data.count(b"\n") + 1
        return
    event("parsed, with defects" if ann.defects else "parsed")
    kept = {d.result for d in ann.defects if d.result is not None}
    written = [iv for ivs in ann.sequences.values() for iv in ivs if iv.end >= iv.start]
    for d in ann.defects:  # what the file itself had well-formed: the output less the repairs
        if d.result is not None and d.result != d.written:
            written.remove(d.result)
    longest: dict[str, int] = {}
    for iv in written:
        longest[iv.label] = max(longest.get(iv.label, 0), iv.frames)
    for seq, ivs in ann.sequences.items():
        assert 1 <= seq <= shrec.MAX_INDEX and list(ivs) == sorted(ivs)
        for iv in ivs:
            assert vocabulary.is_gesture(iv.label) and 1 <= iv.start <= shrec.MAX_INDEX and 1 <= iv.end
            assert iv.end >= iv.start or iv in kept  # an end before its start only ever as a warned defect
    for d in ann.defects:
        assert not submission and d.written.end < d.written.start and "ends before it starts" in str(d)
        if d.result is not None and d.result != d.written:  # a repair is plausible or not made
            event("repaired")
            assert d.result.frames <= longest[d.result.label]
            assert str(d.result.end).endswith(str(d.written.end)) and d.result.start == d.written.start
        elif d.result is not None:
            event("kept as written")
    if submission:
        assert list(ann.sequences) == sorted(ann.sequences)


@READER
@given(data=annotation_files())
def test_annotation_files(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("ann") / "annotations.txt"
    path.write_bytes(data)
    _check_intervals(path, data, submission=False)


@READER
@given(data=annotation_files())
def test_submission_files(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("sub") / "submission.txt"
    path.write_bytes(data)
    _check_intervals(path, data, submission=True)


@READER
@given(data=st.binary(max_size=300))
def test_annotation_files_of_random_bytes(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("ann") / "annotations.txt"
    path.write_bytes(data)
    _check_intervals(path, data, submission=False)


# ---- delays files --------------------------------------------------------------------------------------------------


@st.composite
def delays_files(draw) -> bytes:
    events = []
    for _ in range(draw(st.integers(0, 3))):
        ev = {"sequence": 1, "label": draw(labels), "start": 10, "end": 40, "reported_frame": 30}
        for key in draw(st.lists(st.sampled_from(sorted(ev)), max_size=2)) if draw(st.booleans()) else []:
            ev[key] = f"@{draw(st.sampled_from(HOSTILE_JSON_NUMBERS))}@"
        events.append(ev)
    rate = draw(st.one_of(st.sampled_from(["50", "50.0", "1000", "120"]), st.sampled_from(HOSTILE_JSON_NUMBERS)))
    doc = {"frame_rate_hz": f"@{rate}@",
           "events": events}
    if draw(st.integers(0, 5)) == 0:
        doc = draw(json_values())
    text = json.dumps(doc).replace('"@', "").replace('@"', "").replace('\\"', '"')  # hostile numbers unquoted
    return corrupt(text.encode(), draw)


@READER
@given(data=delays_files())
def test_delays_files(tmp_path_factory, data):
    got = parsed_or_refused(tmp_path_factory.mktemp("delays") / "d.json", data, scoring.read_delays)
    if got is None:
        return
    reported, rate = got
    assert isinstance(rate, float) and 0 < rate <= 1000
    for (seq, iv), frame in reported.items():
        assert all(type(v) is int for v in (seq, iv.start, iv.end, frame)) and vocabulary.is_gesture(iv.label)
        assert 0 <= frame <= shrec.MAX_INDEX and 1 <= seq <= shrec.MAX_INDEX


# ---- gesturelink recordings ----------------------------------------------------------------------------------------


@st.composite
def recording_files(draw) -> bytes:
    header = recording.make_header({"type": "test"}, 50.0)
    if draw(st.integers(0, 5)) == 0:
        key = draw(st.sampled_from(["frame_rate_hz", "version", "joints", "format"]))
        header[key] = f"@{draw(st.sampled_from(HOSTILE_JSON_NUMBERS))}@"
    lines = [json.dumps(header)]
    t = draw(st.integers(0, 10**6))
    for _ in range(draw(st.integers(0, 4))):
        t += draw(st.sampled_from([1, 8333, 20_000, 20_000, 20_000, 10**15, 0, -5]))
        values = [f"{v:.6g}" for v in np.tile([0.1, 2.4, 0.3, 0.0, 0.0, 0.0, 1.0], 20)]
        frame = {"t_us": str(t), "joints": "[" + ",".join(values) + "]"}
        if draw(st.integers(0, 4)) == 0:
            what = draw(st.sampled_from(["t_us", "value", "length", "null", "extra", "string"]))
            if what == "t_us":
                frame["t_us"] = draw(st.sampled_from(HOSTILE_JSON_NUMBERS + [str(2**53 + 1), "1e20"]))
            elif what == "value":
                values[draw(st.integers(0, 139))] = draw(st.sampled_from(HOSTILE_JSON_NUMBERS + ['"0.1"', "2.5"]))
                frame["joints"] = "[" + ",".join(values) + "]"
            elif what == "length":
                frame["joints"] = "[" + ",".join(values[: draw(st.integers(0, 141))]) + "]"
            elif what == "null":
                frame["joints"] = "null"
            elif what == "string":
                frame["joints"] = '"' + ",".join(values) + '"'
            else:
                frame["hand"] = "1"
        lines.append("{" + ",".join(f'"{k}": {v}' for k, v in frame.items()) + "}")
    text = "\n".join(lines).replace('"@', "").replace('@"', "").replace('\\"', '"')
    return corrupt((text + "\n").encode(), draw)


def _check_recording(path, data: bytes) -> None:
    try:
        rec = recording.read_recording(path)
    except InputError as e:
        event("refused")
        msg = one_line(e, path)
        n = line_named(msg, path)
        assert n is None or 1 <= n <= data.count(b"\n") + 1
        return
    event("parsed")
    t = rec.times_us
    assert t.dtype == np.int64 and len(t) >= 1 and (t >= 0).all() and (t <= recording.MAX_T_US).all()
    assert (np.diff(t) > 0).all() and rec.joints.dtype == np.float32 and rec.present.dtype == bool
    assert not skeleton.out_of_range(rec.joints[rec.present]).any()
    rate = rec.header.get("frame_rate_hz")
    assert rate is None or (isinstance(rate, (int, float)) and 0 < rate <= recording.MAX_RATE_HZ)


@READER
@given(data=recording_files())
def test_recording_files(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("rec") / "r.jsonl"
    path.write_bytes(data)
    _check_recording(path, data)


@READER
@given(data=st.binary(max_size=300).map(lambda b: b"{" + b))
def test_recording_files_of_random_bytes(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("rec") / "r.jsonl"
    path.write_bytes(data)
    _check_recording(path, data)


# ---- the controller's input logs and the keyboard's key scripts ----------------------------------------------------


@st.composite
def input_logs(draw) -> bytes:
    lines = []
    for _ in range(draw(st.integers(0, 4))):
        rec = {"kind": "alive", "station": "s1", "alive": True, "time_us": 5}
        if draw(st.booleans()):
            rec[draw(st.sampled_from(sorted(rec)))] = f"@{draw(st.sampled_from(HOSTILE_JSON_NUMBERS))}@"
        lines.append(json.dumps(rec).replace('"@', "").replace('@"', "").replace('\\"', '"'))
    if draw(st.integers(0, 4)) == 0:
        lines.append("[" * 5000 + "]" * 5000)  # nested past json's recursion limit
    return corrupt(("\n".join(lines) + "\n").encode(), draw)


@READER
@given(data=input_logs())
def test_controller_input_logs(tmp_path_factory, data):
    from edge.controller.replay import read_inputs

    timed = parsed_or_refused(tmp_path_factory.mktemp("inputs") / "in.jsonl", data, read_inputs)
    if timed is None:
        return
    for t in timed:
        station, alive = t.message
        assert type(t.arrival_us) is int and 0 <= t.arrival_us <= 2**53 and type(alive) is bool


@READER
@given(data=st.lists(st.tuples(value_text(), st.sampled_from(["1", "g", "e", "x", "gg", ""])), max_size=5).map(
    lambda rows: "\n".join(f"{t} {k}" for t, k in rows).encode()))
def test_keyboard_scripts(tmp_path_factory, data):
    from edge.controller.keyboard import MAX_SCRIPT_S, read_script

    keys = parsed_or_refused(tmp_path_factory.mktemp("keys") / "keys.txt", data, read_script)
    if keys is None:
        return
    times = [k.at_s for k in keys]
    assert all(0 <= t <= MAX_SCRIPT_S for t in times) and times == sorted(times)
