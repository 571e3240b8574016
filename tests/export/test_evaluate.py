"""The offline evaluation pieces the shipping step relies on: the static-tail window labels, reaction times per
category, and the decoder search at any stride (real decoder, real scorer, probabilities made here)."""

import numpy as np
import pytest

from edge import vocabulary
from edge.decoder import DecoderConfig, decode_windows
from edge.shrec import Interval
from export import dataset, evaluate

W = 40
NO = vocabulary.NO_GESTURE_INDEX


def test_a_static_window_is_its_gesture_once_its_last_12_frames_are_in_it():
    ivs = (Interval(101, 300, "ONE"),)  # static, 200 frames
    ends = np.array([105, 106, 111, 112, 119, 320, 330, 345])
    labels = dataset.window_labels(ivs, 400, ends, W, dataset.LabelRule())
    one = vocabulary.class_index("ONE")
    # 5 tail frames: no gesture; 6..11: left out; 12: ONE (the old rule waited for 20); after the end, `fill` rules
    assert labels.tolist()[:5] == [NO, dataset.IGNORE, dataset.IGNORE, one, one]
    assert labels.tolist()[5:] == [one, dataset.IGNORE, NO]  # 20 of 40 still in at 320; 10 at 330; 0 at 345
    old = dataset.window_labels(ivs, 400, ends, W, dataset.LabelRule(static_tail=0))
    assert old[3] != one  # without the tail rule the same window waited


def test_a_dynamic_gesture_is_not_labelled_by_the_tail_rule():
    ivs = (Interval(101, 130, "LEFT"),)  # coarse, 30 frames
    labels = dataset.window_labels(ivs, 400, np.array([115, 122, 140]), W, dataset.LabelRule())
    assert labels[0] != vocabulary.class_index("LEFT")  # 15 of 30 frames in: not yet
    assert labels[1] == vocabulary.class_index("LEFT")  # 22 of 30 >= cover 0.7


def _probs_for(truth: list[Interval], n: int, stride: int, lag: int = 6):
    """Window probabilities that see each gesture `lag` frames after it starts, until `lag` after it ends."""
    ends = np.arange(W, n + 1, stride)
    p = np.full((len(ends), len(vocabulary.CLASSES)), 0.01, dtype=np.float32)
    p[:, NO] = 0.9
    for iv in truth:
        on = (ends >= iv.start + lag) & (ends <= iv.end + lag)
        p[on] = 0.01
        p[on, vocabulary.class_index(iv.label)] = 0.9
    return p / p.sum(1, keepdims=True), ends


def test_reaction_times_are_per_category_from_start_or_end():
    truth = {1: (Interval(100, 250, "ONE"), Interval(400, 430, "LEFT"))}
    probs = {1: _probs_for(list(truth[1]), 600, 1)}
    alpha = np.full(len(vocabulary.CLASSES), 0.5, dtype=np.float32)
    cfg = DecoderConfig(open_windows={"static": 3, "coarse": 3, "fine": 3}, close_windows=5,
                        onset_shift={"static": 33, "coarse": 33, "fine": 33})
    decoded = {1: decode_windows(*probs[1], alpha, W, cfg)}
    rep = evaluate.score_decoded(decoded, truth)
    r = evaluate.reaction_ms(rep, decoded)
    assert rep.correct == 2
    assert r["static"]["p50"] == (106 + 2 - 100) * 20  # seen at frame 106, 3 windows at stride 1: 108
    assert r["coarse"]["p50"] == (406 + 2 - 430) * 20 and r["dynamic"]["n"] == 1  # reported before it ended
    assert r["fine"] == {"n": 0}


def test_the_search_finds_settings_that_score_at_every_stride():
    truth = {1: (Interval(100, 250, "ONE"), Interval(400, 430, "LEFT"), Interval(600, 615, "TAP"))}
    alpha = np.full(len(vocabulary.CLASSES), 0.5, dtype=np.float32)
    for stride in (1, 5):
        probs = {1: _probs_for(list(truth[1]), 800, stride)}
        best, trials = evaluate.tune([(probs, truth, alpha)], W, stride)
        decoded = evaluate.decode_all(probs, alpha, W, best)
        rep = evaluate.score_decoded(decoded, truth)
        assert rep.correct == 3 and rep.false_positives == 0
        assert trials[0]["objective"] >= max(t["objective"] for t in trials)
        # coordinate ascent: at most every value of every setting once a round, not the product of the space
        assert len(trials) <= evaluate.ROUNDS * sum(len(v) for v in evaluate.SPACE.values())
        # window counts follow the stride: the same frames of smoothing are 5x fewer windows at stride 5
        assert best.smoothing == max(1, round(trials[0]["frames"]["smoothing"] / stride))


def test_a_per_category_onset_shift_moves_only_its_category():
    cfg = DecoderConfig(onset_shift={"static": 25})
    assert cfg.shift_for("static") == 25 and cfg.shift_for("fine") == 0
    assert DecoderConfig(onset_shift=-4).shift_for("coarse") == -4


def test_reactions_count_only_on_the_sets_the_goals_are_charged_on():
    # A TAP that every decoding reports after the goals (seen from 30 frames past its start: 300 ms after its end
    # at the earliest): a timed set pays for it, an untimed one (the synthetic operators) is scored on Jaccard alone.
    truth = {1: (Interval(600, 615, "TAP"),)}
    probs = {1: _probs_for(list(truth[1]), 800, 1, lag=30)}
    alpha = np.full(len(vocabulary.CLASSES), 0.5, dtype=np.float32)
    cfg = DecoderConfig(open_windows={"static": 3, "coarse": 3, "fine": 3}, close_windows=5)
    decoded = evaluate.decode_all(probs, alpha, W, cfg)
    rep = evaluate.score_decoded(decoded, truth)
    assert rep.correct == 1 and evaluate.reaction_ms(rep, decoded)["fine"]["p50"] >= 300
    assert evaluate.objective(rep, decoded, timed=False) == rep.jaccard
    assert evaluate.objective(rep, decoded) < rep.jaccard - 0.05  # 150 ms past the median goal, 0.5 per second
    _, timed = evaluate.tune([(probs, truth, alpha)], W, 1)
    _, untimed = evaluate.tune([(probs, truth, alpha)], W, 1, timed=[False])
    assert timed[0]["objective"] < untimed[0]["objective"] == 1.0
    with pytest.raises(ValueError, match="1 flags for 2 sets"):
        evaluate.tune([(probs, truth, alpha)] * 2, W, 1, timed=[False])


def test_the_search_gives_one_gesture_its_own_open_count_where_its_category_s_cannot_serve_both():
    # A TAP seen for 8 windows needs fine gestures to open within 8; the 12 windows of GRAB before the EXPAND (the
    # hand closing first) would then open a false GRAB and hold the EXPAND off. Only GRAB's own count serves both.
    truth = {1: (Interval(300, 310, "TAP"), Interval(600, 620, "EXPAND"))}
    p, ends = _probs_for(list(truth[1]), 900, 1)
    tap = (ends >= 306) & (ends < 314)
    p[(ends >= 306) & ~tap & (ends <= 316)] = p[0]  # the TAP is seen for 8 windows only
    blip = (ends >= 594) & (ends < 606)
    p[blip] = 0.01
    p[blip, vocabulary.class_index("GRAB")] = 0.9
    p = p / p.sum(1, keepdims=True)
    probs = {1: (p, ends)}
    alpha = np.full(len(vocabulary.CLASSES), 0.5, dtype=np.float32)
    best, _ = evaluate.tune([(probs, truth, alpha)], W, 1, timed=[False])
    rep = evaluate.score_decoded(evaluate.decode_all(probs, alpha, W, best), truth)
    assert rep.correct == 2 and rep.false_positives == rep.misclassified == 0
    assert "GRAB" in best.open_windows and best.open_for("GRAB") > best.open_for("TAP")
    fine_only = DecoderConfig(**best.model_dump() | {"open_windows": {
        k: n for k, n in best.open_windows.items() if k != "GRAB"}})
    worse = evaluate.score_decoded(evaluate.decode_all(probs, alpha, W, fine_only), truth)
    assert worse.misclassified + worse.false_positives == 1 and worse.jaccard < rep.jaccard  # the GRAB it reports


def test_decoding_from_cached_decisions_is_decoding_from_probabilities():
    rng = np.random.default_rng(3)
    probs = {k: (rng.dirichlet(np.full(len(vocabulary.CLASSES), 0.3), size=300).astype(np.float32),
                 np.arange(W, W + 300)) for k in range(4)}
    alpha = np.full(len(vocabulary.CLASSES), 0.3, dtype=np.float32)
    for cfg in (DecoderConfig(), DecoderConfig(smoothing=3, open_windows={"static": 2, "coarse": 1, "fine": 2,
                                                                          "TAP": 4}, close_windows=3)):
        direct = evaluate.decode_all(probs, alpha, W, cfg)
        assert any(direct.values())
        assert evaluate.decode_all(probs, alpha, W, cfg, evaluate.decide_all(probs, alpha, cfg)) == direct
