"""The soak's synthetic operator, in its own process: at its keyboard station it fetches a tool, keeps it a few
seconds, gives it back, and again, for as long as it is told; when the edge runtime's station holds the cobot (a CROSS
the model recognised), the operator there confirms with a keyboard resume from that station. Every command it sends
must be answered (accepted or rejected) and every accepted task done; what is not is a lost command.

    python -m edge.rig.soak.operator runs/soak/operator.json     # written by `gesturelink soak`; report beside it

It reacts to what the cobot reports (CobotState, CobotEvent), so it never asks for what cannot be: a tool is fetched
only from its slot, returned only once delivered. A rejection (the runtime's own fetch took the tool first, a stale
command on a loaded box) is counted with its reason and the step tried again.
"""

from __future__ import annotations

import json
import logging
import signal
import sys
import time
from collections import Counter
from contextlib import ExitStack
from dataclasses import asdict, dataclass
from pathlib import Path

from pydantic import Field

from edge import bus, wire
from edge.config import Config
from edge.rig.soak.config import OperatorConfig

log = logging.getLogger(__name__)

RESUME_SEQ_BASE = 1_000_000  # the runtime's gesture seqs share the resume station's cause_seq space on the event key
RETRY_S = 1.0  # after a rejection, before the step is tried again
# how the controller answers a command: a task is accepted (or rejected); a hold or resume is done at once
ANSWERS = {"accepted": "accepted", "rejected": "rejected", "held": "accepted", "resumed": "accepted"}


class OperatorJob(Config):
    """What `gesturelink soak` hands the operator process (as JSON)."""

    cell: wire.Id
    cobot: wire.Id
    resume_station: wire.Id = Field(description="the runtime's station, whose holds the operator confirms")
    connect: str = Field(description="the router's endpoint")
    duration_s: float = Field(gt=0, description="s of commanding; then it waits for what is pending and reports")
    report: Path
    operator: OperatorConfig = OperatorConfig()


@dataclass
class Sent:
    seq: int
    station: str
    action: str
    tool: int | None
    sent_s: float
    answer: str | None = None  # accepted | rejected
    reason: str | None = None
    command_seq: int | None = None  # the cobot command an accepted fetch or return became
    done: str | None = None  # done | failed | dropped, for an accepted task
    answered_s: float | None = None
    done_s: float | None = None

    def lost(self, now_s: float, cfg: OperatorConfig) -> str | None:
        """Why this command counts as lost at `now_s`, or None."""
        if self.answer is None and now_s - self.sent_s > cfg.answer_timeout_s:
            return f"no answer within {cfg.answer_timeout_s:g} s"
        task = self.action in ("fetch", "return") and self.answer == "accepted"
        if task and self.done is None and now_s - (self.answered_s or self.sent_s) > cfg.task_timeout_s:
            return f"accepted but not done within {cfg.task_timeout_s:g} s"
        return None


class Operator:
    def __init__(self, job: OperatorJob):
        self.job, self.cfg = job, job.operator
        self.station = self.cfg.station
        self.sent: dict[tuple[str, int], Sent] = {}
        self.seq = {self.station: 0, job.resume_station: RESUME_SEQ_BASE}
        self.tool_at: dict[str, str] = {}
        self.holds: dict[str, float] = {}  # station -> when its hold was seen
        self.next_tool = 1
        self.not_before = 0.0  # no new step before this (after a rejection, the dwell)
        self.rejections: Counter[str] = Counter()
        self.cycles = 0

    # ---- what the cobot says -------------------------------------------------------------------------------------

    def on_state(self, st: wire.CobotState) -> None:
        self.tool_at = dict(st.tool_at)

    def on_event(self, ev: wire.CobotEvent, now_s: float) -> None:
        if ev.event == "held" and ev.station == self.job.resume_station and ev.reason and "lost" not in ev.reason:
            self.holds.setdefault(ev.station, now_s)
        if ev.event == "resumed":
            self.holds.clear()
        mine = self.sent.get((ev.station or "", ev.cause_seq if ev.cause_seq is not None else -1))
        if mine is None:
            return
        if ev.event in ANSWERS and mine.answer is None:
            mine.answer, mine.reason, mine.answered_s = ANSWERS[ev.event], ev.reason, now_s
            mine.command_seq = ev.command_seq
            if ev.event == "rejected":
                self.rejections[_reason_kind(ev.reason)] += 1
                self.not_before = now_s + RETRY_S
        elif mine.command_seq is not None and ev.command_seq == mine.command_seq and mine.done is None:
            if ev.event in ("done", "failed") or ev.event == "rejected":  # rejected here: dropped from the queue
                mine.done, mine.done_s = ("dropped" if ev.event == "rejected" else ev.event), now_s
                if ev.event == "done" and mine.action == "return":
                    self.cycles += 1
                if ev.event == "done" and mine.action == "fetch":
                    self.not_before = now_s + self.cfg.dwell_s

    # ---- what to do next -----------------------------------------------------------------------------------------

    def next_command(self, now_s: float, now_us: int) -> wire.CobotCommand | None:
        for station, since in list(self.holds.items()):
            if now_s - since >= self.cfg.resume_after_s and not self._pending(station):
                self.holds[station] = now_s + 3600  # one resume per hold; a "resumed" event clears it
                return self._command(station, "resume", None, now_s, now_us)
        if now_s < self.not_before or self._pending(self.station) or not self.tool_at:
            return None
        here = next((int(t) for t, at in self.tool_at.items() if at == self.station), None)
        if here is not None:
            return self._command(self.station, "return", here, now_s, now_us)
        in_slot = sorted(int(t) for t, at in self.tool_at.items() if at == "slot")
        if not in_slot:
            return None
        tool = next((t for t in in_slot if t >= self.next_tool), in_slot[0])
        self.next_tool = tool % 4 + 1
        return self._command(self.station, "fetch", tool, now_s, now_us)

    def _pending(self, station: str) -> bool:
        """A command of `station` still waiting for its answer, or an accepted task not yet done."""
        return any(s.station == station and (s.answer is None or (s.answer == "accepted" and s.done is None
                   and s.action in ("fetch", "return"))) for s in self.sent.values())

    def _command(self, station: str, action: str, tool: int | None, now_s: float, now_us: int) -> wire.CobotCommand:
        self.seq[station] += 1
        seq = self.seq[station]
        self.sent[(station, seq)] = Sent(seq, station, action, tool, now_s)
        return wire.CobotCommand(seq=seq, cell=self.job.cell, cobot=self.job.cobot, action=action, tool=tool,
                                 station=station, origin="keyboard", issued_time_us=now_us)

    def report(self, now_s: float, ended: str) -> dict:
        lost = {f"{s.station}/{s.seq}": why for s in self.sent.values() if (why := s.lost(now_s, self.cfg))}
        unfinished = [f"{s.station}/{s.seq}" for s in self.sent.values()
                      if f"{s.station}/{s.seq}" not in lost and (s.answer is None or (
                          s.answer == "accepted" and s.done is None and s.action in ("fetch", "return")))]
        by = Counter(f"{s.action} {s.answer or 'unanswered'}" for s in self.sent.values())
        return {"ended": ended, "sent": len(self.sent), "by_outcome": dict(by), "cycles": self.cycles,
                "rejections": dict(self.rejections), "lost": lost, "unfinished_at_end": unfinished,
                "commands": [asdict(s) for s in self.sent.values()]}


def _reason_kind(reason: str | None) -> str:
    """The reason without its numbers, so rejections group: 'stale: GRAB published 612 ms ago' -> 'stale'."""
    text = (reason or "?").split(":")[0]
    return " ".join(w for w in text.split() if not any(c.isdigit() for c in w))[:60]


def run(job: OperatorJob) -> dict:
    op = Operator(job)
    cfg = bus.ZenohConfig(mode="client", connect=[job.connect])
    state_box, event_box = bus.BoundedInbox(1024), bus.BoundedInbox(4096)
    t0, ended = time.monotonic(), "duration"
    with ExitStack() as stack:
        session = stack.enter_context(bus.open_session(cfg))
        for topic, box in (("state", state_box), ("event", event_box)):
            key = wire.cobot_key(job.cell, job.cobot, topic)
            log.info("Declaring subscriber on '%s'", key)
            stack.enter_context(session.declare_subscriber(key, box))
        pubs = {}
        for station in (op.station, job.resume_station):
            key = wire.station_key(job.cell, station, "keys")
            log.info("Declaring publisher on '%s'", key)
            pubs[station] = stack.enter_context(session.declare_publisher(key, express=True))
        alive = wire.station_key(job.cell, op.station, "alive")
        log.info("Declaring liveliness token on '%s'", alive)
        stack.enter_context(session.liveliness().declare_token(alive))
        try:
            ended = _loop(op, job, pubs, state_box, event_box, t0)
        except KeyboardInterrupt:
            ended = "interrupted"
        report = op.report(time.monotonic() - t0, ended)
        report["drops"] = {"state": state_box.drops, "event": event_box.drops}
    return report


def _loop(op: Operator, job: OperatorJob, pubs, state_box, event_box, t0: float) -> str:
    """Command until the duration is over, then only listen until nothing is pending (or the timeouts pass)."""
    end = t0 + job.duration_s
    grace_end = end + max(job.operator.answer_timeout_s, 60.0)
    while True:
        now = time.monotonic()
        for _, payload, _ in state_box.drain():
            op.on_state(wire.decode(wire.CobotState, payload, "state"))
        for _, payload, _ in event_box.drain():
            op.on_event(wire.decode(wire.CobotEvent, payload, "event"), now - t0)
        if now < end:
            cmd = op.next_command(now - t0, time.time_ns() // 1000)
            if cmd is not None:
                log.info("Sending %s%s from %s (seq %d)", cmd.action, f" {cmd.tool}" if cmd.tool else "", cmd.station,
                         cmd.seq)
                pubs[cmd.station].put(cmd.to_bytes())
        elif not (op._pending(op.station) or op._pending(job.resume_station)) or now > grace_end:
            return "duration"
        time.sleep(0.02)


def main(argv: list[str]) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname).1s %(name)s: %(message)s",
                        datefmt="%H:%M:%S", stream=sys.stderr)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.default_int_handler)
    job = OperatorJob.model_validate_json(Path(argv[0]).read_text())
    report = run(job)
    job.report.write_text(json.dumps(report, indent=1) + "\n")
    log.info("Operator done: %d sent, %d cycles, %d lost -> %s", report["sent"], report["cycles"],
             len(report["lost"]), job.report)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
