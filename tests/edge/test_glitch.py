"""The glitch rule (edge.glitch) on streams at a Leap's rates and on real files: what it drops, what it keeps, and the
one-line refusal of a file that is mostly glitches."""

import numpy as np
import pytest

from edge import glitch, shrec
from edge.errors import InputError
from edge.runtime import recording
from edge.runtime.base import Sample
from tests.edge.hands import random_frames

HAND = random_frames(1, seed=4)[0]


def _swipe(n: int, rate_hz: float, speed_m_s: float = 4.0) -> tuple[list[int], np.ndarray]:
    """A hand moving along x at `speed_m_s` (a fast gesture), `n` frames at `rate_hz`: (times us, frames)."""
    times = [round(i * 1e6 / rate_hz) for i in range(n)]
    seq = np.repeat(HAND[None], n, axis=0)
    seq[:, :, 0] += (np.array(times) / 1e6 * speed_m_s - 0.2)[:, None].astype(np.float32)
    return times, seq


def _filter(times, seq, present=None):
    f, out = glitch.GlitchFilter(), []
    for i, (t, frame) in enumerate(zip(times, seq)):
        out += f.push(i + 1, t, frame if present is None or present[i] else None)
    f.finish()
    return f, out


@pytest.mark.parametrize("rate_hz", [15.0, 50.0, 120.0])
def test_a_fast_gesture_is_kept_and_a_1_m_spike_is_dropped_at_every_leap_rate(rate_hz):
    times, seq = _swipe(12, rate_hz)
    f, out = _filter(times, seq)
    assert f.count == 0 and out == list(range(1, 13))
    seq[5, :, 0] += 1.0  # frame 6, the whole hand 1 m off, then back
    f, out = _filter(times, seq)
    assert out == [i for i in range(1, 13) if i != 6]  # every other frame, in order, none late
    assert f.count == 1 and f.glitches[0].frame == 6 and "palm jumped" in f.glitches[0].why


def test_a_hand_far_from_the_sensor_is_dropped_even_with_nothing_to_compare_it_with():
    times, seq = _swipe(6, 50.0)
    seq[[0, 3], :, 2] = -14.82941  # the first frame, and one just after "no hand"
    f, out = _filter(times, seq, present=[True, True, False, True, True, True])
    assert out == [2, 3, 5, 6] and f.count == 2
    assert [str(g) for g in f.glitches] == ["frame 1: palm 15.2 m from the sensor (reach 3 m)",
                                            "frame 4: palm 15.2 m from the sensor (reach 3 m)"]


def test_a_hand_found_again_elsewhere_is_kept_whole_and_handed_on_late():
    """What SHREC'21's training files do five times: a stale pose held, then the hand 0.3-0.5 m away, where it stays."""
    times, seq = _swipe(10, 50.0, speed_m_s=0.0)
    seq[4:, :, 0] += 0.45
    f = glitch.GlitchFilter()
    handed = [f.push(i + 1, t, frame) for i, (t, frame) in enumerate(zip(times, seq))]
    assert f.count == 0 and sum(handed, []) == list(range(1, 11))
    assert handed[4:7] == [[], [], [5, 6, 7]]  # held until the third frame there


def test_a_jump_the_stream_never_confirms_is_a_glitch():
    times, seq = _swipe(6, 50.0, speed_m_s=0.0)
    seq[4:, :, 0] += 0.6
    f, out = _filter(times, seq, present=[True, True, True, True, True, False])  # a jump, then the hand is lost
    assert out == [1, 2, 3, 4, 6] and f.count == 1
    f, out = _filter(times[:5], seq[:5])  # or the stream ends
    assert out == [1, 2, 3, 4] and f.count == 1


def test_the_summary_lists_the_first_and_counts_the_rest():
    gs = [glitch.Glitch(i, 0.0, "x") for i in range(1, 6)]
    assert glitch.summary(0, []) == ""
    assert glitch.summary(1, gs[:1]) == "1 glitch frame dropped (frame 1: x)"
    assert glitch.summary(5, gs) == "5 glitch frames dropped (frame 1: x; frame 2: x; frame 3: x; and 2 more)"


@pytest.mark.parametrize("bad, ok", [(5, True), (6, False)])
def test_a_sequence_file_more_than_5_percent_glitches_is_refused_in_one_line(tmp_path, bad, ok):
    times, seq = _swipe(100, 50.0, speed_m_s=1.0)
    seq[10 : 10 + 2 * bad : 2, :, 1] += 20.0  # every other frame from frame 11: each a glitch of its own
    shrec.write_sequence(tmp_path / "1.txt", seq)
    if ok:
        assert len(shrec.read_sequence(tmp_path / "1.txt")) == 100
        return
    with pytest.raises(InputError) as e:
        shrec.read_sequence(tmp_path / "1.txt")
    assert str(e.value) == (f"{tmp_path / '1.txt'}:11: 6 of 100 frames with a hand are tracking glitches, more than "
                            "5%: not a recording of a hand (first: palm 20.2 m from the sensor (reach 3 m))")


def test_a_recording_more_than_5_percent_glitches_names_the_count_and_the_first_ones_line(tmp_path):
    times, seq = _swipe(200, 120.0, speed_m_s=1.0)
    spikes = list(range(7, 200, 20))  # ten frames with the palm alone 1 m off (a joint flung away), then back
    seq[spikes, 0, 0] += 1.0
    with recording.RecordingWriter(tmp_path / "r.jsonl", recording.make_header({"type": "test"}, 120.0)) as w:
        for i, (t, frame) in enumerate(zip(times, seq)):
            w.write(Sample(t, None if i == 3 else frame, 0.0))
    with pytest.raises(InputError, match=r"r\.jsonl:9: 10 of 199 frames with a hand are tracking glitches, more "
                                         r"than 5%: not a recording of a hand \(first: palm jumped 1\.0\d m in 8 ms"):
        recording.read_recording(tmp_path / "r.jsonl")
    lines = (tmp_path / "r.jsonl").read_text().splitlines()
    del lines[spikes[-1] + 1]  # one glitch line fewer: 9 of 198, read, the glitches kept for the runtime to drop
    (tmp_path / "r2.jsonl").write_text("\n".join(lines) + "\n")
    rec = recording.read_recording(tmp_path / "r2.jsonl")
    assert len(rec.times_us) == 199 and rec.joints[7, 0, 0] == seq[7, 0, 0]


def test_on_the_training_set_only_one_spike_is_a_glitch(training_set):
    """All 108 training sequences: 200,869 frames. The rule drops sequence 70's frame 1193 (the palm 0.29 m off for
    one frame, then back); the five places where the hand is found again 0.27-0.47 m away are kept."""
    flagged = []
    for sid, path in shrec.sequence_files(training_set).items():
        seq = shrec.read_sequence(path)
        found = glitch.check_file(path, shrec.frame_times_us(len(seq)), seq, np.ones(len(seq), dtype=bool))
        flagged += [(sid, g.frame) for g in found.glitches]
    assert flagged == [(70, 1193)]
