"""Each rule of the command grammar, on explicit time: no transport, no robot."""

import pytest
from pydantic import ValidationError

from edge.controller.config import GrammarConfig
from edge.controller.grammar import Grammar

from .messages import CELL, COBOT, T0_US, commands, events, gesture, key_command

MS = 1000


@pytest.fixture
def g():
    return Grammar(GrammarConfig(), CELL, COBOT, ["s1", "s2"])


def fetch_two(g, station="s1", seq=1, t=T0_US):
    g.gesture(gesture("TWO", seq, t, station), t)
    return g.gesture(gesture("GRAB", seq + 1, t + 500 * MS, station), t + 500 * MS)


def test_selection_then_grab_fetches_that_tool_to_that_station(g):
    out = g.gesture(gesture("TWO", 1, T0_US), T0_US)
    assert not commands(out) and events(out, "accepted")[0].reason.startswith("tool 2 selected")
    out = g.gesture(gesture("GRAB", 2, T0_US + 400 * MS, "s1"), T0_US + 400 * MS)
    [cmd] = commands(out, "fetch")
    assert (cmd.tool, cmd.station, cmd.origin, cmd.cause_seq) == (2, "s1", "gesture", 2)
    assert events(out, "accepted")[0].command_seq == cmd.seq and g.snapshot().running == cmd


def test_expand_returns_the_tool_at_that_station(g):
    g.sync({"1": "slot", "2": "s1", "3": "slot", "4": "slot"})
    [cmd] = commands(g.gesture(gesture("EXPAND", 1, T0_US), T0_US), "return")
    assert (cmd.tool, cmd.station) == (2, "s1")
    out = g.gesture(gesture("EXPAND", 1, T0_US, "s2"), T0_US)
    assert events(out, "rejected")[0].reason == "no tool at station s2 to return" and not commands(out)


def test_expand_puts_away_a_tool_left_in_the_gripper(g):
    g.sync({"1": "gripper", "2": "slot", "3": "slot", "4": "slot"})  # e.g. after a failed place
    [cmd] = commands(g.gesture(gesture("EXPAND", 1, T0_US, "s2"), T0_US), "return")
    assert (cmd.tool, cmd.station) == (1, "s2")


def test_deny_cancels_the_pending_selection(g):
    g.gesture(gesture("THREE", 1, T0_US), T0_US)
    out = g.gesture(gesture("DENY", 2, T0_US + 100 * MS), T0_US + 100 * MS)
    assert events(out, "accepted")[0].reason == "selection of tool 3 cancelled"
    out = g.gesture(gesture("GRAB", 3, T0_US + 200 * MS), T0_US + 200 * MS)
    assert events(out, "rejected")[0].reason == "GRAB without a selected tool" and not commands(out)


def test_cross_holds_and_ok_resumes_the_paused_task(g):
    fetch_two(g)
    t = T0_US + 2_000 * MS
    out = g.gesture(gesture("CROSS", 3, t), t)
    assert commands(out, "hold") and events(out, "held")[0].reason == "CROSS from s1"
    out = g.gesture(gesture("OK", 4, t + 1), t + 1)
    assert commands(out, "resume") and events(out, "resumed")
    assert not commands(out, "fetch")  # the paused fetch continues; it is not issued again


def test_rejections_say_why(g):
    cases = [("GRAB", "GRAB without a selected tool"), ("LEFT", "LEFT is not in the grammar"),
             ("OK", "OK: nothing is held"), ("DENY", "nothing pending at station s1 to cancel")]
    for seq, (label, reason) in enumerate(cases):
        [ev] = events(g.gesture(gesture(label, seq, T0_US), T0_US), "rejected")
        assert (ev.reason, ev.cause_seq, ev.station) == (reason, seq, "s1")
    assert g.snapshot().running is None and g.snapshot().counters["rejected"] == 4


def test_a_selection_expires(g):
    g.gesture(gesture("ONE", 1, T0_US), T0_US)
    [ev] = events(g.tick(T0_US + 6_500 * MS))
    assert ev.event == "rejected" and ev.reason == "selection of tool 1 expired after 6 s" and ev.cause_seq == 1
    out = g.gesture(gesture("GRAB", 2, T0_US + 6_600 * MS), T0_US + 6_600 * MS)
    assert not commands(out) and "without a selected tool" in events(out, "rejected")[0].reason


def test_a_stale_event_is_never_executed(g):
    g.gesture(gesture("TWO", 1, T0_US), T0_US)
    out = g.gesture(gesture("GRAB", 2, T0_US), T0_US + 600 * MS)  # arrives 600 ms after publication
    assert not commands(out)
    assert events(out, "rejected")[0].reason == "stale: GRAB published 600 ms ago (max 500 ms)"
    out = g.gesture(gesture("THREE", 3, T0_US + 3_000 * MS), T0_US)  # 3 s in the future: clocks disagree
    assert not commands(out) and events(out, "rejected")[0].reason.startswith("clock skew")


@pytest.mark.parametrize("published_ms, arrives_ms, why", [
    (0, 700, "stale: CROSS published 700 ms ago (max 500 ms)"),
    (700, 0, "clock skew: CROSS published 700 ms in the future"),
])
def test_a_hold_is_applied_whatever_its_age_or_clock(g, published_ms, arrives_ms, why):
    fetch_two(g)
    out = g.gesture(gesture("CROSS", 3, T0_US + published_ms * MS), T0_US + arrives_ms * MS)
    [hold] = commands(out, "hold")
    assert hold.station == "s1" and not events(out, "rejected")
    assert events(out, "held")[0].reason == f"CROSS from s1 (applied although {why})"
    assert g.snapshot().counters["hold_stale"] == 1


def test_a_hold_is_applied_even_as_a_duplicate_and_from_the_keyboard(g):
    fetch_two(g)
    g.gesture(gesture("CROSS", 3, T0_US + 600 * MS), T0_US + 600 * MS)
    out = g.gesture(gesture("CROSS", 3, T0_US + 700 * MS), T0_US + 700 * MS)  # the same seq again
    assert commands(out, "hold") and "applied although duplicate" in events(out, "held")[0].reason
    out = g.request(key_command("hold", 9, T0_US), T0_US + 2_000 * MS)  # a keyboard hold, 2 s stale
    assert commands(out, "hold") and g.snapshot().counters["hold_duplicate"] == 1 and g.snapshot().counters["hold_stale"] == 1


def test_the_deadman_holds_the_task_of_a_station_that_falls_silent(g):
    t = T0_US
    for i in range(5):  # heartbeats every 50 ms arm the deadman
        g.heartbeat("s1", True, t + i * 50 * MS)
    fetch_two(g, t=t + 200 * MS)
    assert not commands(g.tick(t + 440 * MS))  # 240 ms since the last heartbeat: within the limit
    out = g.tick(t + 460 * MS)
    [hold] = commands(out, "hold")
    assert hold.station == "s1"
    assert events(out, "held")[0].reason == "deadman: station s1 silent for 260 ms (limit 250 ms)"
    assert not commands(g.tick(t + 500 * MS))  # held once, not again every tick
    out = g.gesture(gesture("OK", 9, t + 600 * MS, "s2"), t + 600 * MS)
    assert events(out, "rejected")[0].reason == "still held: station s1 silent (deadman)"
    g.heartbeat("s1", True, t + 700 * MS)  # back: the hold stays until s1's operator resumes
    assert not commands(g.tick(t + 710 * MS))
    out = g.gesture(gesture("OK", 10, t + 800 * MS, "s2"), t + 800 * MS)
    assert not commands(out, "resume")  # another station's operator cannot release s1's hold
    out = g.gesture(gesture("OK", 10, t + 800 * MS, "s1"), t + 800 * MS)
    assert commands(out, "resume")


def test_a_manual_hold_outlives_its_stations_loss_and_only_that_station_releases_it(g):
    g.liveliness("s1", True, T0_US)
    fetch_two(g)
    g.request(key_command("hold", 1, T0_US + 600 * MS), T0_US + 600 * MS)
    out = g.liveliness("s1", False, T0_US + 700 * MS)  # the runtime restarts: its loss adds to the hold
    assert events(out, "held")[0].reason == "station s1 lost" and g.snapshot().holds == {"s1": ("hold", "lost")}
    g.liveliness("s1", True, T0_US + 900 * MS)
    out = g.request(key_command("resume", 1, T0_US + 1_000 * MS, "s2"), T0_US + 1_000 * MS)
    assert not commands(out) and events(out, "rejected")[0].reason == "still held: hold from s1, station s1 lost"
    out = g.request(key_command("resume", 2, T0_US + 1_100 * MS), T0_US + 1_100 * MS)
    assert commands(out, "resume") and not g.snapshot().holds


def test_a_deadman_hold_says_when_the_controller_itself_stalled_and_watches_each_source(g):
    t = T0_US
    g.heartbeat("s1", True, t)
    g.heartbeat("s1", True, t, source="keyboard")
    fetch_two(g, t=t)
    g.heartbeat("s1", True, t + 400 * MS)  # the runtime beats on; the keyboard fell silent
    out = g.tick(t + 510 * MS, stalled_us=300_000)
    assert events(out, "held")[0].reason == ("deadman: station s1's keyboard silent for 510 ms; this controller "
                                             "itself was stalled 300 ms before the check (limit 250 ms)")


def test_the_deadman_holds_on_no_sensor_and_ignores_stations_never_heard(g):
    fetch_two(g)  # s1 never sent a heartbeat: not watched (an offline replay, a keyboard-only station)
    assert not commands(g.tick(T0_US + 5_000 * MS))
    g.heartbeat("s1", True, T0_US + 5_000 * MS)
    g.heartbeat("s1", False, T0_US + 5_200 * MS)  # heard, but its sensor is gone
    out = g.tick(T0_US + 5_300 * MS)
    assert events(out, "held")[0].reason == "deadman: station s1 reports no sensor for 300 ms (limit 250 ms)"


def test_a_duplicate_is_never_executed(g):
    fetch_two(g)
    g.robot("done", T0_US + MS)
    g.sync({"1": "slot", "2": "s1", "3": "slot", "4": "slot"})
    out = g.gesture(gesture("GRAB", 2, T0_US + 500 * MS), T0_US + 600 * MS)  # the same seq 2 again
    assert not commands(out)
    assert events(out, "rejected")[0].reason == "duplicate: gesture seq 2 from s1 was already seen"
    assert g.snapshot().counters["duplicate"] == 1


def test_losing_a_station_holds_its_running_task(g):
    g.liveliness("s1", True, T0_US)
    g.liveliness("s2", True, T0_US)
    fetch_two(g)
    out = g.liveliness("s1", False, T0_US + 1_000 * MS)
    assert commands(out, "hold") and events(out, "held")[0].reason == "station s1 lost"
    out = g.gesture(gesture("OK", 1, T0_US + 1_100 * MS, "s2"), T0_US + 1_100 * MS)
    assert not commands(out) and events(out, "rejected")[0].reason == "still held: station s1 lost"
    g.liveliness("s1", True, T0_US + 2_000 * MS)  # back, with sequence numbers from 0 again
    out = g.gesture(gesture("OK", 1, T0_US + 2_100 * MS, "s1"), T0_US + 2_100 * MS)
    assert commands(out, "resume")


def test_a_heartbeat_read_after_its_station_was_lost_arms_no_deadman(g):
    g.liveliness("s1", True, T0_US)
    g.heartbeat("s1", True, T0_US)
    fetch_two(g)
    out = g.liveliness("s1", False, T0_US + 1_000 * MS)  # the runtime exits ...
    assert events(out, "held")[0].reason == "station s1 lost"
    g.heartbeat("s1", True, T0_US + 1_010 * MS)  # ... and its last heartbeat is read after the token's removal
    assert not events(g.tick(T0_US + 1_500 * MS), "held")  # no second, deadman, hold for a station already gone
    g.liveliness("s1", True, T0_US + 2_000 * MS)  # back: watched again
    g.heartbeat("s1", True, T0_US + 2_000 * MS)
    assert events(g.tick(T0_US + 2_300 * MS), "held")[0].reason.startswith("deadman: station s1 silent for 300 ms")


def test_losing_another_station_does_not_hold(g):
    fetch_two(g, "s1")
    assert not commands(g.liveliness("s2", False, T0_US + 1_000 * MS))


def test_tasks_run_one_at_a_time_and_queued_tasks_of_a_lost_station_are_dropped(g):
    fetch_two(g, "s1")
    g.gesture(gesture("THREE", 1, T0_US + 1_000 * MS, "s2"), T0_US + 1_000 * MS)
    out = g.gesture(gesture("GRAB", 2, T0_US + 1_100 * MS, "s2"), T0_US + 1_100 * MS)
    assert not commands(out) and events(out, "accepted")[-1].reason == "fetch tool 3 -> s2 queued (1 ahead)"
    g.gesture(gesture("FOUR", 3, T0_US + 1_600 * MS, "s2"), T0_US + 1_600 * MS)
    out = g.gesture(gesture("GRAB", 4, T0_US + 1_700 * MS, "s2"), T0_US + 1_700 * MS)
    assert "station s2 already has tool 3" in events(out, "rejected")[0].reason  # planned: tool 3 goes there first
    out = g.liveliness("s2", False, T0_US + 2_000 * MS)
    assert events(out, "rejected")[0].reason == "station s2 lost before fetch tool 3 -> s2 started" and not g.snapshot().queue
    out = g.robot("done", T0_US + 5_000 * MS)
    assert events(out, "done") and not commands(out) and g.snapshot().running is None


def test_the_next_task_is_issued_when_the_cobot_reports_done(g):
    fetch_two(g, "s1")
    g.gesture(gesture("THREE", 1, T0_US + 100 * MS, "s2"), T0_US + 100 * MS)
    g.gesture(gesture("GRAB", 2, T0_US + 200 * MS, "s2"), T0_US + 200 * MS)
    assert [e.event for e in events(g.robot("started", T0_US + 300 * MS))] == ["started"]
    out = g.robot("done", T0_US + 9_000 * MS)
    [cmd] = commands(out, "fetch")
    assert (cmd.tool, cmd.station, cmd.issued_time_us) == (3, "s2", T0_US + 9_000 * MS)


def test_a_tool_already_requested_cannot_be_fetched_again(g):
    fetch_two(g, "s1")
    out = fetch_two(g, "s2", seq=5, t=T0_US + 1_000 * MS)
    assert events(out, "rejected")[0].reason == "tool 2 is not in its slot (at s1)"


def test_a_hold_while_idle_is_honoured_and_blocks_new_tasks_until_resumed(g):
    out = g.gesture(gesture("CROSS", 1, T0_US), T0_US)
    assert commands(out, "hold")
    out = fetch_two(g, seq=2, t=T0_US + 100 * MS)
    assert not commands(out, "fetch") and len(g.snapshot().queue) == 1
    assert events(out, "accepted")[-1].reason == "fetch tool 2 -> s1 queued (cobot held)"
    out = g.gesture(gesture("OK", 4, T0_US + 700 * MS), T0_US + 700 * MS)
    assert [c.action for c in commands(out)] == ["resume", "fetch"]


def test_keyboard_commands_pass_the_same_gate_and_rules(g):
    out = g.request(key_command("fetch", 1, T0_US, tool=4), T0_US)
    [cmd] = commands(out, "fetch")
    assert (cmd.tool, cmd.station, cmd.origin) == (4, "s1", "keyboard")
    out = g.request(key_command("fetch", 1, T0_US, tool=4), T0_US)
    assert "duplicate: keyboard seq 1" in events(out, "rejected")[0].reason
    out = g.request(key_command("return", 2, T0_US - 900 * MS), T0_US)
    assert "stale" in events(out, "rejected")[0].reason and not commands(out)
    out = g.request(key_command("fetch", 3, T0_US, station="s9", tool=1), T0_US)
    assert events(out, "rejected")[0].reason == "station 's9' has no hand-over zone in this cell"


def test_a_failed_task_drops_the_queue(g):
    fetch_two(g, "s1")
    fetch_two(g, "s2", seq=1, t=T0_US + 100 * MS)  # rejected: tool 2 is taken
    g.gesture(gesture("ONE", 3, T0_US + 700 * MS, "s2"), T0_US + 700 * MS)
    g.gesture(gesture("GRAB", 4, T0_US + 800 * MS, "s2"), T0_US + 800 * MS)
    out = g.robot("failed", T0_US + 2_000 * MS, reason="grasp of tool 2 missed")
    assert events(out, "failed")[0].reason == "grasp of tool 2 missed"
    assert events(out, "rejected")[0].reason == "dropped: fetch tool 2 -> s1 failed" and not g.snapshot().queue


def test_grammar_config_refuses_unknown_and_ambiguous_gestures():
    with pytest.raises(ValidationError, match="unknown gesture 'WAVE'"):
        GrammarConfig(fetch="WAVE")
    with pytest.raises(ValidationError, match="GRAB mean two things"):
        GrammarConfig(give_back="GRAB")
    custom = Grammar(GrammarConfig(tools={"V": 1}, fetch="PINCH"), CELL, COBOT, ["s1"])
    custom.gesture(gesture("V", 1, T0_US), T0_US)
    assert commands(custom.gesture(gesture("PINCH", 2, T0_US), T0_US), "fetch")[0].tool == 1


def test_the_snapshot_holds_the_whole_grammar_state_and_is_a_copy(g):
    """One snapshot feeds the status, the CobotState and the display: selections with their expiry, holds with
    their reasons, the queue, the running task, the counters and the silent stations."""
    fetch_two(g)  # s1's fetch runs
    g.gesture(gesture("THREE", 1, T0_US + 600 * MS, "s2"), T0_US + 600 * MS)
    g.heartbeat("s2", True, T0_US)
    t = T0_US + 700 * MS
    g.request(key_command("fetch", 9, t, station="s2", tool=4), t)  # queued behind s1's
    g.gesture(gesture("CROSS", 3, t + 1, "s1"), t + 1)
    g.tick(T0_US + 1_000 * MS)  # s2 silent for 1000 ms: longer than the deadman allows
    snap = g.snapshot()
    assert snap.running.action == "fetch" and snap.running.station == "s1" and snap.busy
    assert [(c.action, c.tool, c.station) for c in snap.queue] == [("fetch", 4, "s2")]
    assert snap.selections["s2"].tool == 3
    assert snap.selections["s2"].expires_time_us == T0_US + 600 * MS + round(GrammarConfig().selection_timeout_s * 1e6)
    assert snap.holds == {"s1": ("CROSS",)} and snap.hold_reasons == ("CROSS from s1",)
    assert snap.holds_wire() == {"s1": "CROSS"} and list(snap.silent) == ["s2"]
    assert snap.counters["accepted"] == 4 and snap.counters["deadman"] == 1
    g.gesture(gesture("OK", 4, t + 2, "s1"), t + 2)  # the grammar moves on; the snapshot taken before does not
    assert snap.holds == {"s1": ("CROSS",)} and not g.snapshot().holds
