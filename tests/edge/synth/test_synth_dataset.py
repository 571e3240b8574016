"""The written folder: byte-identical for a seed, read back by the SHREC'21 readers, user errors one line."""

import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from edge import shrec, vocabulary
from edge.errors import GesturelinkError, InputError
from edge.synth import dataset, preview, stats


def _files(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_same_seed_writes_identical_bytes_and_reads_back(tmp_path):
    a = dataset.write_dataset(tmp_path / "a", sequences=2, seed=11)
    dataset.write_dataset(tmp_path / "b", sequences=2, seed=11)
    assert _files(tmp_path / "a") == _files(tmp_path / "b")
    assert a.sequences == 2 and a.gestures >= 4
    files = shrec.sequence_files(tmp_path / "a")
    truth = shrec.read_annotations(shrec.find_annotations(tmp_path / "a"))
    assert shrec.read_submission(tmp_path / "a" / "annotations.txt").sequences == truth.sequences
    assert sorted(files) == sorted(truth.sequences) == [1, 2]
    for seq, path in files.items():
        frames = shrec.read_sequence(path)
        assert frames.shape[1:] == (20, 7) and truth.sequences[seq][-1].end <= len(frames)
    manifest = json.loads((tmp_path / "a" / dataset.MANIFEST).read_text())
    assert manifest["seed"] == 11 and manifest["dropped_frames"] == "repeat the previous frame"


def test_refuses_a_file_a_full_folder_and_no_sequences(tmp_path):
    dataset.write_dataset(tmp_path / "d", sequences=2, seed=0)
    with pytest.raises(InputError, match="already holds 2 sequences"):
        dataset.write_dataset(tmp_path / "d", sequences=1, seed=0)
    dataset.write_dataset(tmp_path / "d", sequences=1, seed=0, force=True)
    assert sorted(shrec.sequence_files(tmp_path / "d")) == [1]  # the old 2.txt is gone, not mixed in
    (tmp_path / "f").write_text("x")
    with pytest.raises(InputError, match="not a folder"):
        dataset.write_dataset(tmp_path / "f", sequences=1, seed=0)
    with pytest.raises(GesturelinkError, match="at least 1"):
        dataset.write_dataset(tmp_path / "e", sequences=0, seed=0)


def test_cli_writes_a_folder_and_refuses_bad_flags_in_one_line(tmp_path):
    def run(*args, **env):
        return subprocess.run([sys.executable, "-m", "edge.cli", "synth", *map(str, args)], capture_output=True,
                              text=True, cwd=tmp_path, env={"PATH": "", **env})  # fmt: skip

    r = run("--out", tmp_path / "s", "--sequences", 1, "--seed", 2)
    assert r.returncode == 0, r.stderr
    assert "wrote 1 sequences" in r.stdout and (tmp_path / "s" / "sequences" / "1.txt").is_file()
    r = run("--preview", tmp_path / "p.png", GESTURELINK_DATA=str(tmp_path / "nowhere"))
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0 and "Traceback" not in r.stderr
    assert "no SHREC'21 training set here" in r.stderr


def test_preview_draws_every_class_pair():
    synth = preview.synthetic_examples(seed=0)
    assert sorted(synth) == sorted(vocabulary.GESTURE_NAMES)
    img = preview.render(synth, synth)
    assert isinstance(img, Image.Image) and img.width > 900 and img.height > 900
    assert np.asarray(img).std() > 10  # something is drawn


def test_stats_are_compact_summaries():
    s = stats.load()
    assert sorted(s.gestures) == sorted(vocabulary.GESTURE_NAMES)
    assert stats.STATS_PATH.stat().st_size < 40_000
    lengths = []

    def walk(x):
        if isinstance(x, list):
            lengths.append(len(x))
            for v in x:
                walk(v)
        elif isinstance(x, dict):
            for v in x.values():
                walk(v)

    walk(json.loads(stats.STATS_PATH.read_text()))
    assert max(lengths) <= 32  # knots, quantiles and channels: nothing frame-long
