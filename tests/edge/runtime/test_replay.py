"""The replay twin and our recording format: timestamps, pacing (recorded rate, --speed, as fast as possible),
round trips, and one-line errors for malformed files."""

import json

import numpy as np
import pytest

from edge import shrec
from edge.errors import InputError
from edge.runtime import recording
from edge.runtime.base import Sample
from edge.runtime.replay import ReplayConfig, ReplaySource
from tests.edge.hands import random_frames


class FakeClock:
    """time.monotonic and time.sleep that only move when told: the schedule is checked without waiting on it."""

    def __init__(self):
        self.now = 100.0
        self.slept = []

    def __call__(self):
        return self.now

    def sleep(self, s):
        self.slept.append(s)
        self.now += s




def _play(path, speed, work_s=0.0):
    clock = FakeClock()
    out = []
    with ReplaySource(ReplayConfig(input=path, speed=speed), clock=clock, sleep=clock.sleep) as src:
        for s in src.samples():
            out.append((s, clock.now))
            clock.now += work_s  # the consumer's work between frames
    return out, clock


def test_shrec_file_is_stamped_at_50hz_and_played_at_the_recorded_rate(tmp_path):
    frames = random_frames(5)
    shrec.write_sequence(tmp_path / "1.txt", frames)
    out, _ = _play(tmp_path / "1.txt", speed=1.0)
    assert [s.time_us for s, _ in out] == [0, 20_000, 40_000, 60_000, 80_000]
    assert [round(now - 100.0, 6) for _, now in out] == [0.0, 0.02, 0.04, 0.06, 0.08]  # handed out when due
    assert [s.arrival_s for s, _ in out] == pytest.approx([100.0, 100.02, 100.04, 100.06, 100.08])
    assert all(np.array_equal(s.joints, f) for (s, _), f in zip(out, frames))


def test_speed_scales_the_schedule_but_not_the_sensor_timestamps(tmp_path):
    shrec.write_sequence(tmp_path / "1.txt", random_frames(5))
    out, _ = _play(tmp_path / "1.txt", speed=2.0)
    assert [s.time_us for s, _ in out] == [0, 20_000, 40_000, 60_000, 80_000]
    assert [round(now - 100.0, 6) for _, now in out] == [0.0, 0.01, 0.02, 0.03, 0.04]


def test_a_slow_consumer_is_not_slept_on_and_speed_0_never_sleeps(tmp_path):
    shrec.write_sequence(tmp_path / "1.txt", random_frames(5))
    out, clock = _play(tmp_path / "1.txt", speed=1.0, work_s=0.05)  # slower than 50 Hz: frames are late
    assert clock.slept == [] and [s.arrival_s for s, _ in out] == pytest.approx([100.0, 100.02, 100.04, 100.06,
                                                                                  100.08])  # lag stays visible
    out, clock = _play(tmp_path / "1.txt", speed=0.0)
    assert clock.slept == [] and len(out) == 5


def test_recording_round_trip_keeps_timestamps_hand_flags_and_float32_bits(tmp_path):
    frames = random_frames(4)
    path = tmp_path / "r.jsonl"
    header = recording.make_header({"type": "test"}, 120.0)
    times = [1_000_000, 1_008_333, 1_016_667, 1_025_000]
    with recording.RecordingWriter(path, header) as w:
        for i, t in enumerate(times):
            assert w.write(Sample(t, None if i == 2 else frames[i], 0.0, mirrored=i == 3))
        assert not w.write(Sample(times[-1], frames[0], 0.0))  # a repeated timestamp is refused
    first = json.loads(path.read_text().splitlines()[0])
    assert first["format"] == "gesturelink-recording" and first["version"] == 2 and first["frame_rate_hz"] == 120.0
    rec = recording.read_recording(path)
    assert rec.times_us.tolist() == times and rec.present.tolist() == [True, True, False, True]
    assert rec.mirrored.tolist() == [False, False, False, True]  # a left hand's frame stays marked as mirrored
    assert np.array_equal(rec.joints[[0, 1, 3]], frames[[0, 1, 3]])
    out, _ = _play(path, speed=1.0)
    assert [s.time_us for s, _ in out] == times and out[2][0].joints is None
    assert [s.mirrored for s, _ in out] == [False, False, False, True]
    assert [round(now - 100.0, 6) for _, now in out] == [0.0, 0.008333, 0.016667, 0.025]


@pytest.mark.parametrize(
    "lines, match",
    [
        (["{not json"], r"r\.jsonl:1: not a gesturelink-recording file"),
        (['{"format": "gesturelink-recording", "version": 7}'], r"r\.jsonl:1: version: version 7"),
        ([None, '{"t_us": 5, "joints": [1, 2]}'], r"r\.jsonl:2: joints: expected a list of 140 numbers or null"),
        ([None, '{"t_us": -5, "joints": null}'], r"r\.jsonl:2: t_us: must be an integer 0..2\^53, got -5"),
        # what an attacker tried: no OverflowError, no number-as-text, no NaN rate accepted
        ([None, '{"t_us": 100000000000000000000, "joints": null}'], r"r\.jsonl:2: t_us: must be an integer 0\.\.2"),
        ([None, '{"t_us": 5, "joints": [' + ", ".join(['"0.1"'] * 140) + "]}"],
         r"r\.jsonl:2: joints\[0\]: not a finite number: '0\.1'"),
        ([None, '{"t_us": 5, "joints": [' + ", ".join(["0.1"] * 139 + ["NaN"]) + "]}"],
         r"r\.jsonl:2: joints\[139\]: not a finite number: nan"),
        ([None, '{"t_us": 5, "joints": [' + ", ".join(["0.1"] * 139 + ["2.5"]) + "]}"],
         r"r\.jsonl:2: joints\[139\]: 2\.5 is not finite or out of range \(joint 19 \(pinkyEnd\) qw\)"),
        (['{"format": "gesturelink-recording", "version": 1, "frame_rate_hz": NaN}', '{"t_us": 5, "joints": null}'],
         r"r\.jsonl:1: frame_rate_hz: must be a number in \(0, 1000\] or null, got nan"),
        ([None, '{"t_us": 5, "joints": null}', '{"t_us": 5, "joints": null}'], r"r\.jsonl:3: t_us: t_us 5 does not"),
        ([None, '{"t_us": 5, "hand": null}'], r"r\.jsonl:2: expected an object with t_us, joints and optionally mirrored"),
        ([None, '{"t_us": 5, "joints": null, "mirrored": 1}'], r"r\.jsonl:2: mirrored: must be true or false"),
        ([None], r"r\.jsonl: recording has no frames"),
    ],
)
def test_malformed_recordings_name_the_line_and_field(tmp_path, lines, match):
    header = json.dumps(recording.make_header({"type": "test"}, None))
    (tmp_path / "r.jsonl").write_text("\n".join(header if x is None else x for x in lines) + "\n")
    with pytest.raises(InputError, match=match):
        recording.read_recording(tmp_path / "r.jsonl")


def test_a_file_that_is_neither_format_fails_on_its_first_bad_line(tmp_path):
    (tmp_path / "x.txt").write_text("1;2;3\n")
    with pytest.raises(InputError, match=r"x\.txt:1: expected 140 values, found 3"):
        with ReplaySource(ReplayConfig(input=tmp_path / "x.txt")):
            pass


def test_a_forward_jump_in_a_recording_is_never_slept_through(tmp_path):
    """The hostile recording: 10^15 us between two frames, at --speed 1. Before the time rule it slept 31 years."""
    path = tmp_path / "jump.jsonl"
    times = [0, 20_000, 40_000, 10**15, 10**15 + 20_000]
    with recording.RecordingWriter(path, recording.make_header({"type": "test"}, 50.0)) as w:
        for t in times:
            w.write(Sample(t, random_frames(1)[0], 0.0))
    out, clock = _play(path, speed=1.0)
    assert [s.time_us for s, _ in out] == times
    assert [round(now - 100.0, 6) for _, now in out] == [0.0, 0.02, 0.04, 0.04, 0.06]  # due at once after the jump
    assert sum(clock.slept) == pytest.approx(0.06)


def test_version_1_recordings_still_read(tmp_path):
    header = dict(recording.make_header({"type": "test"}, 50.0), version=1)
    (tmp_path / "v1.jsonl").write_text(json.dumps(header) + '\n{"t_us": 5, "joints": null}\n')
    rec = recording.read_recording(tmp_path / "v1.jsonl")
    assert rec.times_us.tolist() == [5] and rec.mirrored.tolist() == [False]
