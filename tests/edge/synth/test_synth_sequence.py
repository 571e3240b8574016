"""Generated sequences: fixed by their seed, rigid hands, annotations inside, durations as in the real data."""

import itertools

import numpy as np
import pytest

from edge import vocabulary
from edge.skeleton import bone_lengths
from edge.synth import sequence as synth
from edge.synth import stats
from edge.synth.sequence import FRAME_US


def test_same_seed_same_sequence_other_seed_other():
    a, b, c = synth.sequence(seed=5), synth.sequence(seed=5), synth.sequence(seed=6)
    assert a.frames.tobytes() == b.frames.tobytes() and a.intervals == b.intervals
    assert a.frames.shape != c.frames.shape or not np.array_equal(a.frames, c.frames)


def test_bone_lengths_stay_constant_within_a_sequence():
    for seed in range(3):
        s = synth.sequence(seed=seed)
        bones = bone_lengths(s.frames[..., :3].astype(np.float64))
        assert bones.std(axis=0).max() < 2e-6  # m: float32 rounding at 2.4 m, noise or not
        assert np.isfinite(s.frames).all()


def test_annotations_lie_inside_and_durations_fall_in_the_real_ranges():
    real = stats.load().gestures
    counts = set()
    for seed in range(20):
        s = synth.sequence(seed=seed)
        ivs = s.intervals
        counts.add(len(ivs))
        assert ivs[0].start >= 1 and ivs[-1].end <= len(s.frames)
        assert all(a.end < b.start for a, b in zip(ivs, ivs[1:]))
        assert len({iv.label for iv in ivs}) == len(ivs)  # distinct classes, as in SHREC'21
        for iv in ivs:
            lo, hi = real[iv.label].frames[0], real[iv.label].frames[-1]
            assert lo <= iv.frames <= hi, (iv, lo, hi)
    assert counts <= {2, 3, 4, 5} and len(counts) >= 3


def test_dropped_frames_repeat_the_frame_before():
    cfg = synth.SynthConfig(sensor={"drop_rate": 0.05})
    s = synth.sequence(cfg, seed=2)
    dropped = np.flatnonzero(s.dropped)
    assert len(dropped) > 10 and 0 not in dropped
    assert all(np.array_equal(s.frames[t], s.frames[t - 1]) for t in dropped)
    kept = np.flatnonzero(~s.dropped[1:]) + 1
    assert not any(np.array_equal(s.frames[t], s.frames[t - 1]) for t in kept)


def test_scripted_performs_the_gestures_in_order_with_the_given_gaps():
    s = synth.scripted(["TWO", "GRAB", "EXPAND"], gaps_s=[2.0, 1.5, 4.0, 2.0], seed=1)
    assert [iv.label for iv in s.intervals] == ["TWO", "GRAB", "EXPAND"]
    ivs = s.intervals
    assert ivs[0].start == 101 and ivs[1].start - ivs[0].end - 1 == 75 and ivs[2].start - ivs[1].end - 1 == 200
    assert len(s.frames) - ivs[2].end == 100
    fixed = synth.scripted(["TAP"], gaps_s=1.0, durations_s=[0.5], seed=1)
    assert fixed.intervals[0].frames == 25
    with pytest.raises(KeyError, match="SWIPE"):
        synth.scripted(["SWIPE"])
    with pytest.raises(ValueError, match="gaps_s"):
        synth.scripted(["TAP", "V"], gaps_s=[1.0, 2.0])


def test_stream_is_seeded_50_hz_and_continuous_across_sequences():
    cfg = synth.SynthConfig(sensor={"drop_rate": 0.0})
    got = list(itertools.islice(synth.stream_labelled(cfg, seed=4, start_us=1000), 6000))  # 2 min: 2+ sequences
    again = list(itertools.islice(synth.stream(cfg, seed=4, start_us=1000), 50))
    frames = np.array([f for f, _, _ in got])
    assert frames.shape == (6000, 20, 7) and frames.dtype == np.float32
    assert [t for _, t, _ in got[:50]] == [1000 + i * FRAME_US for i in range(50)] == [t for _, t in again]
    assert all(np.array_equal(a, f) for (a, _), (f, _, _) in zip(again, got))
    step = np.linalg.norm(np.diff(frames[:, 0, :3], axis=0), axis=-1)
    assert step.max() < 0.06  # m per frame (3 m/s): the palm never jumps, sequence boundaries included
    labels = {lab for _, _, lab in got}
    assert vocabulary.NO_GESTURE in labels and len(labels) >= 5


def test_config_rejects_unknown_keys_and_classes():
    with pytest.raises(ValueError):
        synth.SynthConfig(sensor={"dropout": 0.1})
    with pytest.raises(ValueError, match="SWIPE"):
        synth.SynthConfig(sequence={"classes": ["SWIPE"]})
    one = synth.sequence(synth.SynthConfig(sequence={"classes": ["KNOB"], "gestures_min": 2, "gestures_max": 2}))
    assert [iv.label for iv in one.intervals] == ["KNOB", "KNOB"]
