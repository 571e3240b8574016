"""The soak's independent count and its verdict, on messages made here (the soak itself runs for minutes: `make
soak`, not part of `make test`)."""

from edge import wire
from edge.rig.soak.config import OperatorConfig, SoakConfig
from edge.rig.soak.monitor import Monitor
from edge.rig.soak.operator import Operator, OperatorJob
from edge.rig.soak.summary import _processes

SHA = "ab" * 32
GESTURE_KEY = "gesturelink/c1/s1/gesture"
COMMAND_KEY = "gesturelink/c1/cobot/arm1/command"
EVENT_KEY = "gesturelink/c1/cobot/arm1/event"


def _gesture(seq):
    return wire.GestureEvent(seq=seq, cell="c1", station="s1", label="TWO", category="static", score=0.9,
                             threshold=0.5, onset_frame=1, onset_time_us=1, detection_frame=2, detection_time_us=2,
                             published_time_us=3, model_id="m", model_sha256=SHA).to_bytes()


def _command(seq, station="s2", origin="gesture"):
    return wire.CobotCommand(seq=seq, cell="c1", cobot="arm1", action="fetch", tool=1, station=station,
                             origin=origin, issued_time_us=1).to_bytes()


def _event(event, t, **kw):
    return wire.CobotEvent(cell="c1", cobot="arm1", event=event, time_us=t, **kw).to_bytes()


def test_gaps_duplicates_and_late_arrivals_per_key():
    m = Monitor("c1", "arm1")
    for seq in (0, 1, 3, 5, 4, 4):  # 2 never comes; 4 comes late, then twice
        m.message(GESTURE_KEY, _gesture(seq))
    m.message(GESTURE_KEY, b"{not json")
    c = m.finish()["keys"][GESTURE_KEY]
    assert (c["messages"], c["gaps"], c["out_of_order"], c["duplicates"], c["malformed"]) == (7, 1, 1, 1, 1)


def test_holds_on_the_hold_lane_number_on_with_their_inputs_other_key():
    m = Monitor("c1", "arm1")
    for seq in (0, 1, 3):
        m.message(GESTURE_KEY, _gesture(seq))
    cross = wire.GestureEvent.model_validate_json(_gesture(2)).model_copy(update={"label": "CROSS",
                                                                                 "category": "coarse"})
    m.message("gesturelink/c1/s1/hold", cross.to_bytes())
    hold = wire.CobotCommand(seq=1, cell="c1", cobot="arm1", action="hold", station="s1", origin="keyboard",
                             issued_time_us=1)
    m.message("gesturelink/c1/s1/hold", hold.to_bytes())
    keys = m.finish()["keys"]
    assert keys[GESTURE_KEY]["gaps"] == 0 and keys["gesturelink/c1/s1/keys"]["messages"] == 0
    assert m.keyboard == {("s1", 1)}


def test_a_command_number_never_published_is_a_gap_unless_an_event_explains_it():
    m = Monitor("c1", "arm1")
    m.message(EVENT_KEY, _event("accepted", 1, command_seq=2, cause_seq=1, station="s2", reason="fetch tool 1 -> s2 accepted"))
    m.message(EVENT_KEY, _event("accepted", 2, command_seq=2, cause_seq=2, station="s2", reason="cancelled fetch"))
    m.message(EVENT_KEY, _event("accepted", 3, command_seq=4, cause_seq=3, station="s2", reason="queued"))
    for seq in (1, 3, 6):  # 2 cancelled, 4 still queued, 5 lost
        m.message(COMMAND_KEY, _command(seq))
    assert m.finish()["keys"][COMMAND_KEY]["gaps"] == 1


def test_a_keyboard_command_on_the_bus_with_no_answer_is_lost():
    m = Monitor("c1", "arm1")
    m.message("gesturelink/c1/s2/keys", _command(1, origin="keyboard"))
    m.message("gesturelink/c1/s2/keys", _command(2, origin="keyboard"))
    m.message(EVENT_KEY, _event("rejected", 5, cause_seq=2, station="s2", reason="stale"))  # answers 2
    m.message(EVENT_KEY, _event("rejected", 5, cause_seq=2, station="s2", reason="stale"))  # the same, twice
    out = m.finish()
    assert out["keyboard_unanswered"] == ["s2/1"] and out["keys"][EVENT_KEY]["duplicates"] == 1


def test_rss_growth_is_judged_on_the_floor_after_warm_up():
    cfg = SoakConfig(warmup_s=20, rss_growth_limit_mb=5)
    flat_with_spike = [{"t_s": t, "rss_mb": {"p": 100.0 + (9.0 if t == 150 else 0.0)}, "cpu_percent": {"p": 5.0}}
                       for t in range(0, 160, 10)]
    failures = []
    assert _processes(cfg, flat_with_spike, failures)["p"]["rss_growth_after_warmup_mb"] == 0.0 and not failures
    leak = [{"t_s": t, "rss_mb": {"p": 100.0 + t / 10}, "cpu_percent": {"p": 5.0}} for t in range(0, 160, 10)]
    assert _processes(cfg, leak, failures)["p"]["rss_growth_after_warmup_mb"] == 7.0
    assert failures == ["p: RSS grew 7.0 MB after warm-up (limit 5)"]


def test_the_operator_fetches_keeps_returns_and_confirms_holds():
    job = OperatorJob(cell="c1", cobot="arm1", resume_station="s1", connect="tcp/127.0.0.1:1", duration_s=60,
                      report="r.json", operator=OperatorConfig(dwell_s=3.0, resume_after_s=1.0))
    op = Operator(job)
    op.on_state(wire.CobotState(cell="c1", cobot="arm1", mode="idle", tool_at={str(t): "slot" for t in range(1, 5)},
                                time_us=1))
    fetch = op.next_command(0.0, 1)
    assert (fetch.action, fetch.tool, fetch.station, fetch.seq) == ("fetch", 1, "s2", 1)
    assert op.next_command(0.1, 2) is None  # waiting for the answer
    op.on_event(wire.CobotEvent(cell="c1", cobot="arm1", event="accepted", command_seq=7, cause_seq=1, station="s2",
                                time_us=3), 0.2)
    op.on_event(wire.CobotEvent(cell="c1", cobot="arm1", event="held", command_seq=8, cause_seq=40, station="s1",
                                reason="CROSS from s1", time_us=4), 0.3)
    resume = op.next_command(1.4, 5)
    assert (resume.action, resume.station, resume.seq) == ("resume", "s1", 1_000_001)
    op.on_event(wire.CobotEvent(cell="c1", cobot="arm1", event="resumed", command_seq=9, cause_seq=1_000_001,
                                station="s1", time_us=6), 1.5)
    op.on_event(wire.CobotEvent(cell="c1", cobot="arm1", event="done", command_seq=7, cause_seq=1, station="s2",
                                time_us=7), 10.0)
    op.on_state(wire.CobotState(cell="c1", cobot="arm1", mode="idle", tool_at={"1": "s2", "2": "slot", "3": "slot",
                                                                               "4": "slot"}, time_us=8))
    assert op.next_command(12.0, 9) is None  # the tool stays 3 s
    ret = op.next_command(13.1, 10)
    assert (ret.action, ret.tool, ret.station) == ("return", 1, "s2")
    report = op.report(200.0, "duration")
    assert report["lost"] == {"s2/2": "no answer within 10 s"} and report["sent"] == 3


def test_holds_the_controller_made_itself_are_false_stops_in_a_soak():
    m = Monitor("c1", "arm1")
    m.message(EVENT_KEY, _event("held", 10, reason="CROSS from s1", station="s1", command_seq=3))
    m.message(EVENT_KEY, _event("held", 11, reason="hold from s2 (keyboard)", station="s2", command_seq=4))
    m.message(EVENT_KEY, _event("held", 20, reason="deadman: station s1 silent 312 ms (limit 250 ms)",
                                station="s1", command_seq=5))
    m.message(EVENT_KEY, _event("held", 30, reason="station s2 lost", station="s2", command_seq=6))
    assert m.finish()["safety_holds"] == ["20: deadman: station s1 silent 312 ms (limit 250 ms)",
                                          "30: station s2 lost"]
