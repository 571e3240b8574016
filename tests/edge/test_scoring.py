import json

import pytest

from edge import scoring, shrec, vocabulary
from edge.errors import InputError
from edge.shrec import Annotations, DefectPolicy, Interval

NO = vocabulary.NO_GESTURE_INDEX


def _ann(seqs):
    return Annotations("mem", {k: tuple(sorted(v)) for k, v in seqs.items()})


TRUTH = _ann({1: [Interval(100, 200, "TAP")]})
TAP, V = vocabulary.class_index("TAP"), vocabulary.class_index("V")


def test_exactly_half_overlap_is_not_a_detection():
    half = scoring.score(_ann({1: [Interval(150, 250, "TAP")]}), TRUTH)  # overlap 50 / length 100
    assert (half.correct, half.missed, half.false_positives) == (0, 1, 1)
    more = scoring.score(_ann({1: [Interval(149, 250, "TAP")]}), TRUTH)  # 51 / 100
    assert (more.correct, more.missed, more.false_positives, more.detection_rate) == (1, 0, 0, 1.0)


def test_overlap_is_normalised_by_the_ground_truth_only():
    # a prediction three times longer than the gesture still covers all of it: a detection
    r = scoring.score(_ann({1: [Interval(1, 400, "TAP")]}), TRUTH)
    assert r.correct == 1 and r.false_positives == 0


def test_a_duplicate_correct_detection_counts_once():
    r = scoring.score(_ann({1: [Interval(100, 190, "TAP"), Interval(110, 200, "TAP")]}), TRUTH)
    assert (r.correct, r.false_positives, r.misclassified) == (1, 0, 0)
    assert r.confusion[TAP][TAP] == 1


def test_a_wrong_label_over_a_gesture_is_a_misclassification():
    r = scoring.score(_ann({1: [Interval(100, 200, "V")]}), TRUTH)
    assert (r.correct, r.misclassified, r.missed, r.false_positives) == (0, 1, 1, 0)
    assert r.misclassification_rate == 1.0 and r.confusion[TAP][V] == 1
    row = r.per_class[TAP]
    assert (row.misclassified, row.missed, row.jaccard) == (1, 1, 0.0)


def test_a_prediction_over_no_gesture_is_a_false_positive_of_the_predicted_class():
    r = scoring.score(_ann({1: [Interval(100, 200, "TAP"), Interval(500, 560, "V")]}), TRUTH)
    assert (r.correct, r.false_positives, r.false_positive_rate) == (1, 1, 1.0)
    assert r.per_class[V].false_positives == 1 and r.per_class[TAP].false_positives == 0
    assert r.confusion[NO][V] == 1
    assert r.per_class[TAP].jaccard == 1.0 and r.per_class[V].jaccard == 0.0
    assert r.jaccard == 0.5  # classes with nothing to count are left out of the mean


def test_a_missed_gesture_with_no_prediction_goes_to_the_no_gesture_column():
    r = scoring.score(_ann({1: []}), TRUTH)
    assert (r.correct, r.missed, r.detection_rate) == (0, 1, 0.0) and r.confusion[TAP][NO] == 1
    absent = scoring.score(_ann({}), TRUTH)  # a sequence left out of the submission predicts nothing
    assert absent.missed == 1


def test_sequences_outside_the_ground_truth_are_refused_and_subsets_can_be_scored():
    with pytest.raises(InputError, match="not in the ground truth"):
        scoring.score(_ann({2: []}), TRUTH)
    truth = _ann({1: [Interval(100, 200, "TAP")], 2: [Interval(10, 50, "V")]})
    r = scoring.score(_ann({2: [Interval(10, 50, "V")]}), truth, only_submitted=True)
    assert (r.gestures, r.detection_rate) == (1, 1.0)


def test_detection_delay_uses_the_reporting_frame_of_correct_detections():
    truth = _ann({1: [Interval(100, 200, "TAP")], 2: [Interval(10, 50, "V")]})
    sub = _ann({1: [Interval(100, 200, "TAP")], 2: [Interval(10, 50, "V")]})
    reported = {(1, Interval(100, 200, "TAP")): 130, (2, Interval(10, 50, "V")): 20}
    r = scoring.score(sub, truth, reported, frame_rate_hz=50.0)
    assert r.delay.count == 2 and r.delay.frames_median == 20.0 and r.delay.ms_median == 400.0
    assert r.delay.frames_p90 == pytest.approx(28.0)  # delays 30 and 10


def test_ground_truth_as_submission_on_the_training_annotations(training_set, tmp_path):
    path = shrec.find_annotations(training_set)
    truth = shrec.read_annotations(path)  # sequence 64's TAP;1135;162 repaired to 1135;1162
    shrec.write_submission(tmp_path / "gt.txt", truth.sequences)
    sub = shrec.read_submission(tmp_path / "gt.txt")
    r = scoring.score(sub, truth)
    assert (r.gestures, r.correct, r.false_positives, r.misclassified) == (408, 408, 0, 0)
    assert r.detection_rate == 1.0 and r.jaccard == 1.0
    # With the defective interval dropped from the truth instead, the repaired TAP has nothing under it:
    # exactly one false positive (a TAP in sequence 64), and 407 of 407 gestures detected.
    dropped = shrec.read_annotations(path, DefectPolicy.DROP)
    r = scoring.score(sub, dropped)
    assert (r.gestures, r.correct, r.false_positives) == (407, 407, 1)
    assert r.per_class[TAP].false_positives == 1


def test_a_written_and_read_back_submission_scores_the_same(tmp_path):
    truth = _ann({1: [Interval(100, 200, "TAP"), Interval(300, 360, "V")], 2: [Interval(5, 80, "ONE")]})
    preds = {1: [Interval(120, 210, "TAP"), Interval(400, 420, "V")], 2: [Interval(5, 60, "TWO")]}
    before = scoring.score(_ann(preds), truth)
    shrec.write_submission(tmp_path / "s.txt", preds)
    after = scoring.score(shrec.read_submission(tmp_path / "s.txt"), truth)
    assert after.to_json() == before.to_json()


def test_delays_file_round_trip_and_errors(tmp_path):
    events = [{"sequence": 1, "label": "TAP", "start": 100, "end": 200, "reported_frame": 130}]
    scoring.write_delays(tmp_path / "d.json", events)
    reported, rate = scoring.read_delays(tmp_path / "d.json")
    assert reported == {(1, Interval(100, 200, "TAP")): 130} and rate == 50.0
    (tmp_path / "bad.json").write_text(json.dumps({"frame_rate_hz": 50, "events": [{"sequence": 1}]}))
    with pytest.raises(InputError, match=r"bad\.json: events\[0\]: bad event"):
        scoring.read_delays(tmp_path / "bad.json")


def test_report_prints_rates_table_and_confusion():
    text = scoring.format_report(scoring.score(_ann({1: [Interval(100, 200, "V")]}), TRUTH))
    assert "detection rate 0.000" in text and "misclassification rate 1.000" in text
    assert "confusion (rows: truth, columns: prediction)" in text and "TAP" in text
