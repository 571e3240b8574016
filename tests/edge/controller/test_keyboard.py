"""The keyboard baseline: keys to commands, scripts, and the real publisher reaching a real controller."""

import subprocess
import sys

import pytest

from edge import bus
from tests.edge import netutil
from edge.controller import keyboard as kb
from edge.errors import InputError

from .messages import CELL, COBOT

S = 1_000_000


def test_keys_compose_the_same_commands_as_gestures():
    k = kb.KeyComposer(kb.KeyboardConfig(cell=CELL, cobot=COBOT, station="s2"))
    assert k.press("g", 0) == (None, "no tool selected: press 1-4 first")
    assert k.press("3", 0)[0] is None
    cmd, line = k.press("g", S)
    assert (cmd.action, cmd.tool, cmd.station, cmd.origin, cmd.seq, cmd.issued_time_us) == \
        ("fetch", 3, "s2", "keyboard", 1, S)
    assert k.press("g", S)[0] is None  # the selection was used up
    k.press("1", S)
    assert k.press("d", S) == (None, "selection cancelled")
    assert k.press("d", S)[0].action == "cancel"  # nothing selected: cancel the newest queued task
    assert [k.press(c, S)[0].action for c in "exo"] == ["return", "hold", "resume"]
    assert "means nothing" in k.press("q", S)[1]


def test_a_key_selection_expires_like_a_gesture_selection():
    k = kb.KeyComposer(kb.KeyboardConfig(selection_timeout_s=2.0))
    k.press("4", 0)
    assert k.press("g", 3 * S)[0] is None


def test_scripts_are_read_and_bad_lines_named(tmp_path):
    path = tmp_path / "keys.txt"
    path.write_text("# fetch tool 2\n0.0 2\n0.5 g  # then grab\n\n12 e\n")
    assert kb.read_script(path) == [kb.TimedKey(0.0, "2"), kb.TimedKey(0.5, "g"), kb.TimedKey(12.0, "e")]
    for text, match in [("1 2\n0.5 g\n", "keys.txt:2: time 0.5 goes backwards"),
                        ("soon g\n", "keys.txt:1: 'soon' is not a time"), ("1 gx\n", "keys.txt:1: expected")]:
        path.write_text(text)
        with pytest.raises(InputError, match=match):
            kb.read_script(path)


def test_a_scripted_keyboard_drives_the_controller_over_zenoh(endpoint, service, station):
    cfg = kb.KeyboardConfig(cell=CELL, cobot=COBOT, station="s1", zenoh=bus.ZenohConfig(connect=[endpoint]))
    lines = []
    sent = kb.run(cfg, [kb.TimedKey(0.0, "2"), kb.TimedKey(0.3, "g")], echo=lines.append)
    assert sent == kb.Sent(1, 0) and lines == ["tool 2 selected: g to fetch it", "sent fetch tool 2 -> s1 (seq 1)"]
    cmd = station.wait_for(lambda m: m["kind"] == "command")
    assert (cmd["action"], cmd["tool"], cmd["station"], cmd["origin"]) == ("fetch", 2, "s1", "keyboard")


def test_a_script_whose_commands_reach_no_controller_exits_non_zero(tmp_path):
    """The real CLI, in peer mode, connecting to an endpoint nobody listens on: it used to say "2 commands sent"
    and exit 0."""
    script = tmp_path / "keys.txt"
    script.write_text("0.0 2\n0.1 g\n0.2 x\n")
    conf = tmp_path / "kb.toml"
    conf.write_text("[keyboard]\nwait_for_controller_s = 0.3\n")
    proc = subprocess.run([sys.executable, "-m", "edge.cli", "keyboard", "--cell", CELL, "--station", "s1",
                           "--connect", netutil.endpoint(), "--script", str(script), "--config", str(conf)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert "NO CONTROLLER subscribes to gesturelink/cell1/s1/keys" in proc.stdout
    last = proc.stderr.strip().splitlines()[-1]
    assert last == ("gesturelink: error: 2 of 2 commands reached no controller (nothing subscribed to "
                    "gesturelink/cell1/s1/keys)")
    assert "Traceback" not in proc.stderr
