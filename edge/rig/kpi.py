"""Task-level KPIs, gesture input versus the keyboard baseline, on one scripted scenario in the simulated cell.

    gesturelink controller kpi --detection-delay 0.5 --json runs/kpi.json

For each operator intent the scripted operator produces the inputs a person would, at modelled times; the real
keyboard composer, grammar, control loop and pybullet cell do the rest, on simulated time. Measured from the moment
of intent: when the controller accepted the command, when the cobot started (or stopped, for a hold), and when the
goal was reached (tool delivered / returned, hold confirmed, moving again).

Input time models (the operator has already decided at the moment of intent, so no mental-preparation time is in
either mode; add it to both with --mental if wanted):
  gesture   each gesture lasts its SHREC'21 median duration (edge.vocabulary, frames at 50 Hz), or static_hold_s
            for static signs when set; gestures of one command are separated by gesture_gap_s; each is published
            detection_delay_s after it ends (or after it starts: delay_from="onset", which is how SHREC'22 and
            edge.scoring measure the delay).
  keyboard  the Keystroke-Level Model (Card, Moran & Newell, CACM 23(7), 1980): H = 0.40 s to move the hands from
            the work to the keyboard, then K = 0.28 s per keystroke (their average non-secretary typist); a command
            is published at the end of its last keystroke.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from pydantic import Field

from edge import vocabulary, wire
from edge.cell.factory import open_robot
from edge.config import Config
from edge.controller.config import ControllerConfig
from edge.controller.keyboard import ACTIONS, KeyboardConfig, KeyComposer
from edge.controller.loop import ControlLoop
from edge.controller.replay import drive
from edge.shrec import FRAME_RATE_HZ

log = logging.getLogger(__name__)

T0_US = 1_700_000_000_000_000  # the scenario's epoch: any fixed value, the KPIs are differences


class KpiConfig(Config):
    detection_delay_s: float = Field(0.5, ge=0, le=5, description="recognizer's detection delay, s (measured)")
    delay_from: Literal["end", "onset"] = Field("end", description="the delay counts from the gesture's end or onset")
    gesture_gap_s: float = Field(0.3, ge=0, le=5, description="pause between the gestures of one command, s")
    static_hold_s: float | None = Field(None, gt=0, le=10, description="hold static signs (ONE..FOUR, OK) this long "
                                                                       "instead of their SHREC'21 medians (~3 s), s")
    reach_s: float = Field(0.40, ge=0, le=10, description="KLM H: hands from the work to the keyboard, s")
    keystroke_s: float = Field(0.28, ge=0, le=5, description="KLM K: one keystroke, s (average typist)")
    mental_s: float = Field(0.0, ge=0, le=10, description="mental preparation added to both modes, s (KLM M 1.35)")
    transport_ms: float = Field(1.0, ge=0, le=1000, description="publication to controller, ms (Zenoh, LAN)")
    controller: ControllerConfig = ControllerConfig()


@dataclass(frozen=True)
class Intent:
    """One thing an operator wants. `words` are grammar meanings ("select 2", "fetch", ...); `after` names the step
    and event that prompt it (None: the scenario's start), `delay_s` later."""

    name: str
    station: str
    words: tuple[str, ...]
    goal: str  # the event that completes it
    after: tuple[int, str] | None
    delay_s: float


SCENARIO: tuple[Intent, ...] = (
    Intent("fetch tool 2 to s1", "s1", ("select 2", "fetch"), "delivered", None, 1.0),
    Intent("return tool 2 from s1", "s1", ("return",), "returned", (0, "delivered"), 3.0),
    Intent("fetch tool 4 to s2", "s2", ("select 4", "fetch"), "delivered", (1, "done"), 1.0),
    Intent("hold (hazard seen at s2)", "s2", ("hold",), "held", (2, "started"), 1.5),
    Intent("resume", "s2", ("resume",), "resumed", (3, "held"), 2.0),
    Intent("return tool 4 from s2", "s2", ("return",), "returned", (2, "delivered"), 3.0),
)
START_EVENTS = {"delivered": "started", "returned": "started", "held": "held", "resumed": "resumed"}


@dataclass
class Progress:
    intent_us: int | None = None
    inputs: list[tuple[int, Any]] = field(default_factory=list)  # (arrival us, message), pending
    cause: int | None = None  # seq of the last input: the key its events carry
    times: dict[str, int] = field(default_factory=dict)  # event -> first time


class ScriptedOperator:
    """Turns the scenario into timed inputs as the cell's events prompt them."""

    def __init__(self, cfg: KpiConfig, mode: str, scenario: tuple[Intent, ...] = SCENARIO):
        self.cfg, self.mode, self.scenario = cfg, mode, scenario
        self.steps = [Progress() for _ in scenario]
        self.grammar = cfg.controller.grammar
        self.seq: dict[str, int] = {}
        self.keyboards: dict[str, KeyComposer] = {}
        self._seen = 0

    @property
    def finished(self) -> bool:
        return all(s.intent_us is not None and not s.inputs and
                   (intent.goal in s.times or "rejected" in s.times or "failed" in s.times)
                   for s, intent in zip(self.steps, self.scenario))

    def poll(self, loop: ControlLoop, now_us: int) -> list[Any]:
        self._watch(loop.log.records)
        for i, (intent, step) in enumerate(zip(self.scenario, self.steps)):
            if step.intent_us is None:
                prompt = T0_US if intent.after is None else self.steps[intent.after[0]].times.get(intent.after[1])
                if prompt is not None:
                    self._plan(intent, step, prompt + round(intent.delay_s * 1e6))
        due = []
        for step in self.steps:
            while step.inputs and step.inputs[0][0] <= now_us:
                due.append(step.inputs.pop(0)[1])
        return due

    def _watch(self, records: list[dict]) -> None:
        for rec in records[self._seen:]:
            if rec["kind"] == "event":
                for step, intent in zip(self.steps, self.scenario):
                    if step.cause is not None and (rec["station"], rec["cause_seq"]) == (intent.station, step.cause):
                        step.times.setdefault(rec["event"], rec["t_us"])
        self._seen = len(records)

    def _plan(self, intent: Intent, step: Progress, intent_us: int) -> None:
        step.intent_us = intent_us
        t = intent_us + round(self.cfg.mental_s * 1e6)
        plan = self._gestures if self.mode == "gesture" else self._keys
        for arrival, message in plan(intent, t):
            step.inputs.append((arrival + round(self.cfg.transport_ms * 1000), message))
            step.cause = message.seq
        step.inputs.sort(key=lambda x: x[0])

    def _gestures(self, intent: Intent, t: int):
        for word in intent.words:
            label = self._label(word)
            g = vocabulary.gesture(label)
            static = g.category == vocabulary.Category.STATIC and self.cfg.static_hold_s is not None
            dur = round((self.cfg.static_hold_s if static else g.median_frames / FRAME_RATE_HZ) * 1e6)
            publish = (t + dur if self.cfg.delay_from == "end" else t) + round(self.cfg.detection_delay_s * 1e6)
            seq = self.seq[intent.station] = self.seq.get(intent.station, 0) + 1
            yield publish, wire.GestureEvent(
                seq=seq, cell=self.cfg.controller.cell, station=intent.station, label=label, category=g.category.value,
                score=1.0, threshold=0.5, onset_frame=0, onset_time_us=t, detection_frame=0,
                detection_time_us=publish, published_time_us=publish, model_id="kpi-operator-model",
                model_sha256="0" * 64)
            t += dur + round(self.cfg.gesture_gap_s * 1e6)

    def _keys(self, intent: Intent, t: int):
        kb = self.keyboards.setdefault(intent.station, KeyComposer(KeyboardConfig(
            cell=self.cfg.controller.cell, cobot=self.cfg.controller.cobot, station=intent.station,
            selection_timeout_s=self.grammar.selection_timeout_s)))
        t += round(self.cfg.reach_s * 1e6)
        for word in intent.words:
            t += round(self.cfg.keystroke_s * 1e6)
            cmd, _ = kb.press(_key(word), t)
            if cmd is not None:
                yield t, cmd

    def _label(self, word: str) -> str:
        if word.startswith("select "):
            tool = int(word.split()[1])
            return next(g for g, n in self.grammar.tools.items() if n == tool)
        return {"fetch": self.grammar.fetch, "return": self.grammar.give_back, "cancel": self.grammar.cancel,
                "hold": self.grammar.hold, "resume": self.grammar.resume}[word]


def _key(word: str) -> str:
    if word.startswith("select "):
        return word.split()[1]
    return next(k for k, action in ACTIONS.items() if action == word)


def run_mode(cfg: KpiConfig, mode: str, scenario: tuple[Intent, ...] = SCENARIO) -> list[dict[str, Any]]:
    """The scenario in one input mode: a row per intent, times in seconds from the intent."""
    cell = open_robot(cfg.controller.robot)
    try:
        loop = ControlLoop(cfg.controller, cell)
        operator = ScriptedOperator(cfg, mode, scenario)
        drive(loop, cell, [], T0_US, max_sim_s=600.0, operator=operator)
    finally:
        cell.close()
    rows = []
    for intent, step in zip(scenario, operator.steps):
        def since(event: str) -> float | None:
            return None if event not in step.times else round((step.times[event] - step.intent_us) / 1e6, 3)
        accepted = since("accepted") if "accepted" in step.times else since(intent.goal)  # a hold is never queued
        rows.append({"task": intent.name, "mode": mode, "accepted_s": accepted,
                     "start_s": since(START_EVENTS[intent.goal]), "goal_s": since(intent.goal), "goal": intent.goal,
                     "rejected": step.times.get("rejected") is not None})
    log.info("%s mode: scenario took %.1f s simulated", mode, cell.time_s)
    return rows


def run(cfg: KpiConfig, json_out: str | Path | None = None) -> dict[str, Any]:
    rows = run_mode(cfg, "gesture") + run_mode(cfg, "keyboard")
    report = {"config": json.loads(cfg.model_dump_json()), "rows": rows}
    if json_out is not None:
        Path(json_out).parent.mkdir(parents=True, exist_ok=True)
        Path(json_out).write_text(json.dumps(report, indent=1) + "\n")
    return report


def format_table(report: dict[str, Any]) -> str:
    rows = report["rows"]
    head = f"{'task':<26}{'mode':<10}{'accepted s':>11}{'cobot acts s':>13}{'goal s':>9}  goal"
    lines = [head, "-" * len(head)]
    for r in rows:
        cells = [f"{r[k]:>{w}.2f}" if r[k] is not None else f"{'-':>{w}}"
                 for k, w in (("accepted_s", 11), ("start_s", 13), ("goal_s", 9))]
        lines.append(f"{r['task']:<26}{r['mode']:<10}{''.join(cells)}  {r['goal']}"
                     + ("  (rejected)" if r["rejected"] else ""))
    return "\n".join(lines)
