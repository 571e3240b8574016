import numpy as np
import pytest

from edge import shrec
from edge.errors import InputError
from edge.shrec import DefectPolicy, Interval
from tests.edge.hands import random_frames


def _frames(n, seed=0):
    f = random_frames(n, seed)
    f[0, 0, 3] = np.float32(1.2e-05)  # the real files carry exponents too
    return f


def test_sequence_round_trip_is_identical(tmp_path):
    frames = _frames(30)
    shrec.write_sequence(tmp_path / "1.txt", frames)
    back = shrec.read_sequence(tmp_path / "1.txt")
    assert back.shape == (30, 20, 7) and back.dtype == np.float32
    np.testing.assert_array_equal(back, frames)


def test_real_sequence_round_trip_is_identical(training_set, tmp_path):
    original = training_set / "sequences" / "1.txt"
    frames = shrec.read_sequence(original)
    assert frames.shape == (1789, 20, 7)
    shrec.write_sequence(tmp_path / "1.txt", frames)
    np.testing.assert_array_equal(shrec.read_sequence(tmp_path / "1.txt"), frames)
    # and the values are the file's own decimal text, parsed
    first = original.read_text().splitlines()[0].rstrip(";").split(";")
    np.testing.assert_array_equal(frames[0].ravel(), np.array(first, dtype=np.float32))


@pytest.mark.parametrize(
    "bad_line, match",
    [
        ("1;2;3;", r"3\.txt:2: expected 140 values, found 3"),
        (";".join(["0.1"] * 139 + ["abc"]) + ";", r"3\.txt:2: joint 19 \(pinkyEnd\) qw: not a number: 'abc'"),
        (";".join(["nan"] + ["0.1"] * 139) + ";", r"3\.txt:2: joint 0 \(palm\) x: nan is not finite"),
    ],
)
def test_malformed_sequence_names_file_line_and_field(tmp_path, bad_line, match):
    good = ";".join(["0.5"] * 140) + ";"
    (tmp_path / "3.txt").write_text(f"{good}\n{bad_line}\n{good}\n")
    with pytest.raises(InputError, match=match):
        shrec.read_sequence(tmp_path / "3.txt")


ANN = "2;ONE;313;480;EXPAND;1139;1189; \r\n1;DENY;670;751;CIRCLE;1610;1655; \r\n"


def test_annotations_tolerate_crlf_trailing_space_and_unsorted_rows(tmp_path):
    (tmp_path / "a.txt").write_text(ANN)
    ann = shrec.read_annotations(tmp_path / "a.txt")
    assert list(ann.sequences) == [1, 2] and ann.num_gestures == 4
    assert ann.sequences[1] == (Interval(670, 751, "DENY"), Interval(1610, 1655, "CIRCLE"))


@pytest.mark.parametrize(
    "text, match",
    [
        ("1;DENY;670;\n", r"a\.txt:1: 2 fields after the id"),
        ("1;POINTING;1;9;\n", r"a\.txt:1: gesture 1 label: unknown class 'POINTING'"),
        ("1;ONE;1;x;\n", r"a\.txt:1: gesture 1 end: not an integer: 'x'"),
        ("1;ONE;0;9;\n", r"a\.txt:1: gesture 1 start: must be 1..10000000, got 0"),
        ("1;ONE;1;9;\n1;TWO;20;30;\n", r"a\.txt:2: sequence id: sequence 1 appears twice"),
    ],
)
def test_malformed_annotations_name_file_line_and_field(tmp_path, text, match):
    (tmp_path / "a.txt").write_text(text)
    with pytest.raises(InputError, match=match):
        shrec.read_annotations(tmp_path / "a.txt")


def test_defect_policies_are_explicit(tmp_path, caplog):
    (tmp_path / "a.txt").write_text("64;RIGHT;314;350;TAP;1135;162;V;1585;1605;\r\n65;TAP;20;60;\r\n")
    repaired = shrec.read_annotations(tmp_path / "a.txt", DefectPolicy.REPAIR)
    assert Interval(1135, 1162, "TAP") in repaired.sequences[64]
    assert len(repaired.defects) == 1 and "repaired to 1135;1162" in str(repaired.defects[0])
    assert "ends before it starts" in caplog.text  # reported, never silent
    dropped = shrec.read_annotations(tmp_path / "a.txt", DefectPolicy.DROP)
    assert [iv.label for iv in dropped.sequences[64]] == ["RIGHT", "V"]
    with pytest.raises(InputError, match=r"a\.txt:1: interval: TAP;1135;162: end before start"):
        shrec.read_annotations(tmp_path / "a.txt", DefectPolicy.ERROR)


def test_the_real_training_annotations(training_set):
    ann = shrec.read_annotations(shrec.find_annotations(training_set))
    assert len(ann.sequences) == 108 and ann.num_gestures == 408
    assert [(d.sequence, d.result) for d in ann.defects] == [(64, Interval(1135, 1162, "TAP"))]


def test_submission_round_trip_and_strictness(tmp_path):
    preds = {3: [Interval(50, 90, "TAP"), Interval(5, 20, "ONE")], 1: [], 2: [Interval(7, 8, "V")]}
    shrec.write_submission(tmp_path / "s.txt", preds)
    assert (tmp_path / "s.txt").read_text().splitlines() == ["1;", "2;V;7;8;", "3;ONE;5;20;TAP;50;90;"]
    back = shrec.read_submission(tmp_path / "s.txt")
    assert back.sequences == {k: tuple(sorted(v)) for k, v in preds.items()}
    (tmp_path / "bad.txt").write_text("2;V;7;8;\n1;\n")
    with pytest.raises(InputError, match=r"bad\.txt:2: sequence id: sequence 1 after 2: ids must ascend"):
        shrec.read_submission(tmp_path / "bad.txt")
    (tmp_path / "rev.txt").write_text("1;V;9;8;\n")
    with pytest.raises(InputError, match=r"rev\.txt:1: interval: V;9;8: end before start"):
        shrec.read_submission(tmp_path / "rev.txt")


def test_a_repair_restores_digits_never_splices_them_and_must_be_plausible(tmp_path, caplog):
    """TAP;1135;16 was repaired to 11316 (a 10,000-frame interval swallowing the gestures after it)."""
    (tmp_path / "a.txt").write_text("64;TAP;1135;16;V;1585;1605;\n65;TAP;20;60;\n")
    ann = shrec.read_annotations(tmp_path / "a.txt", lengths={64: 2000, 65: 900})
    (d,) = ann.defects
    assert d.result == Interval(1135, 16, "TAP") and Interval(1135, 16, "TAP") in ann.sequences[64]  # as written
    assert "a repair to 1135;1216 is 82 frames, longer than the file's longest TAP (41)" in caplog.text
    (tmp_path / "b.txt").write_text("64;TAP;1135;16;\n65;TAP;20;120;\n")  # a TAP of 101 frames makes 82 plausible
    assert shrec.read_annotations(tmp_path / "b.txt").defects[0].result == Interval(1135, 1216, "TAP")
    (tmp_path / "c.txt").write_text("64;TAP;1990;25;\n65;TAP;20;120;\n")  # 2025: past the sequence's 2000 frames
    (d,) = shrec.read_annotations(tmp_path / "c.txt", lengths={64: 2000, 65: 900}).defects
    assert d.result == d.written and "ends past the sequence's 2000 frames" in d.why


def test_sequence_lengths_count_frames_without_parsing(training_set):
    lengths = shrec.SequenceLengths(training_set)
    assert lengths.get(1) == 1789 and lengths.get(64) == len(shrec.read_sequence(training_set / "sequences" / "64.txt"))
    assert lengths.get(999) is None
