"""The CLI as a user runs it: a real process, real files, exit codes and one-line errors."""

import json
import subprocess
import sys

from edge import shrec
from edge.shrec import Interval


def run(*args):
    return subprocess.run([sys.executable, "-m", "edge.cli", *map(str, args)], capture_output=True, text=True)


def test_score_prints_and_writes_json(tmp_path):
    (tmp_path / "gt.txt").write_text("1;TAP;100;200;\r\n2;V;10;50; \r\n")
    shrec.write_submission(tmp_path / "sub.txt", {1: [Interval(110, 200, "TAP")], 2: [Interval(300, 340, "V")]})
    r = run("score", tmp_path / "sub.txt", tmp_path / "gt.txt", "--json", tmp_path / "out" / "r.json")
    assert r.returncode == 0, r.stderr
    assert "detection rate 0.500   false-positive rate 0.500" in r.stdout
    doc = json.loads((tmp_path / "out" / "r.json").read_text())
    assert doc["correct"] == 1 and doc["false_positives"] == 1 and len(doc["confusion"]) == 18


def test_user_errors_are_one_line_without_traceback(tmp_path):
    (tmp_path / "gt.txt").write_text("1;TAP;100;200;\n")
    (tmp_path / "sub.txt").write_text("1;SWIPE;1;9;\n")
    r = run("score", tmp_path / "sub.txt", tmp_path / "gt.txt")
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "Traceback" not in r.stderr
    assert "sub.txt:1: gesture 1 label: unknown class 'SWIPE'" in r.stderr
    r = run("score", tmp_path / "sub.txt", tmp_path / "gt.txt", "--defects", "ignore")
    assert r.returncode == 2 and "--defects 'ignore': choose one of repair, drop, error" in r.stderr


def test_layout_lists_joints_and_classes():
    r = run("layout")
    assert r.returncode == 0 and "thumbEnd" in r.stdout and "NO_GESTURE" in r.stdout


def test_help_keeps_square_brackets():
    """Extras and TOML tables are written in square brackets; help text must show them, not read them as markup."""
    def words(*args):  # the help as one line of words, whatever the terminal's width and rich's box drew
        r = run(*args, "--help")
        assert r.returncode == 0, r.stderr
        return " ".join(w for w in r.stdout.split() if w.strip("│╭╮╰╯─"))

    assert "pip install 'gesturelink[display]'" in words()
    assert "its [display] table" in words("display")
    assert "its [controller] table" in words("controller")
