import numpy as np
import pytest
from pydantic import ValidationError

from edge import vocabulary as v
from edge.decoder import Decoder, DecoderConfig, decide, decode_windows, pair_events

NO = v.NO_GESTURE_INDEX
TAP, ONE = v.class_index("TAP"), v.class_index("ONE")
THR = np.full(18, 0.6, dtype=np.float32)


def onehot(c, p=0.9):
    x = np.full(18, (1 - p) / 17, dtype=np.float32)
    x[c] = p
    return x


def test_published_rule_keeps_argmax_above_its_threshold_and_says_why_otherwise():
    d = decide(onehot(TAP, 0.9), THR)
    assert (d.label, d.is_gesture, d.reason) == ("TAP", True, None) and abs(d.threshold - 0.6) < 1e-6
    low = decide(onehot(TAP, 0.5), THR)
    assert low.label == v.NO_GESTURE and "TAP 0.500 below its threshold 0.600" in low.reason
    none = decide(onehot(NO, 0.9), THR)
    assert not none.is_gesture and "no-gesture class" in none.reason


def test_opens_after_the_category_count_reports_onset_and_closes_after_misses():
    cfg = DecoderConfig(open_windows={"static": 3, "coarse": 1, "fine": 1}, close_windows=2)
    dec = Decoder(THR, window=40, cfg=cfg)
    stream = [NO, ONE, ONE, ONE, ONE, NO, NO, NO]
    events = []
    for k, c in enumerate(stream):
        events += [(k, e) for e in dec.step(onehot(c), end_frame=40 + 5 * k)]
    (k_on, on), (k_off, off) = events
    assert on.kind == "onset" and k_on == 3 and on.reported_frame == 55  # the third ONE window
    assert on.onset_frame == 45 - 40 + 1  # first deciding window's start
    assert off.kind == "offset" and k_off == 6 and off.end_frame == 60  # last ONE window's end
    assert pair_events([on, off])[0].reported_frame == 55


def test_decoder_is_causal_a_short_blip_never_opens_a_static_gesture():
    dec = Decoder(THR, 40, DecoderConfig(open_windows={"static": 2, "coarse": 1, "fine": 1}))
    assert dec.step(onehot(ONE), 40) == [] and dec.step(onehot(NO), 45) == []
    assert dec.step(onehot(ONE), 50) == []  # the count restarted after the interruption
    assert dec.step(onehot(ONE), 55)[0].kind == "onset"


def test_threshold_scale_and_smoothing():
    probs = [onehot(TAP, 0.55)] * 3
    strict = decode_windows(np.array(probs), np.array([40, 45, 50]), THR, 40, DecoderConfig())
    assert strict == []
    loose = decode_windows(np.array(probs), np.array([40, 45, 50]), THR, 40, DecoderConfig(threshold_scale=0.9))
    assert [g.label for g in loose] == ["TAP"] and loose[0].end == 50  # closed at the end of the stream
    # smoothing over 2 windows averages a lone spike below threshold away
    spike = np.array([onehot(NO), onehot(TAP, 0.9), onehot(NO)])
    assert decode_windows(spike, np.array([40, 45, 50]), THR, 40, DecoderConfig(smoothing=2)) == []


def test_reset_closes_an_open_gesture():
    dec = Decoder(THR, 40, DecoderConfig())
    assert dec.step(onehot(TAP), 40)[0].kind == "onset"
    closed = dec.reset()
    assert closed[0].kind == "offset" and closed[0].end_frame == 40
    assert dec.finish() == []


def test_a_gesture_s_own_open_count_overrides_its_category_s():
    GRAB = v.class_index("GRAB")
    cfg = DecoderConfig(open_windows={"static": 2, "coarse": 1, "fine": 1, "GRAB": 3})
    assert (cfg.open_for("GRAB"), cfg.open_for("TAP"), cfg.open_for("ONE")) == (3, 1, 2)
    dec = Decoder(THR, 40, cfg)
    assert dec.step(onehot(GRAB), 40) == [] and dec.step(onehot(GRAB), 45) == []  # fine would have opened at once
    (on,) = dec.step(onehot(GRAB), 50)
    assert (on.kind, on.label, on.reported_frame, on.onset_frame) == ("onset", "GRAB", 50, 1)
    other = Decoder(THR, 40, cfg)
    assert other.step(onehot(TAP), 40)[0].label == "TAP"  # another fine gesture keeps its category's count


def test_open_counts_name_categories_or_gestures_and_nothing_else():
    with pytest.raises(ValidationError, match="unknown category or gesture 'GRABB'"):
        DecoderConfig(open_windows={"fine": 1, "GRABB": 3})
    with pytest.raises(ValidationError, match="GRAB: 0 windows; 1 to 100"):
        DecoderConfig(open_windows={"GRAB": 0})
    with pytest.raises(ValidationError, match="unknown category 'GRAB'"):  # shifts are per category only
        DecoderConfig(onset_shift={"GRAB": 3})
