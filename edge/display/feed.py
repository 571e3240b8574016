"""The display's side of the bus: a read-only Zenoh session (on a secured router it runs as the monitor role) whose
subscribers only copy samples into bounded inboxes, and one thread that folds them into the View.

    Subscribes  gesturelink/<cell>/**               hand, scores, gesture, heartbeat, cobot state/command/event
                liveliness gesturelink/<cell>/*/alive  (history: stations already up are seen at once)

It declares no publisher, queryable or token: nothing the display does can reach the cobot. The optional keyboard
fallback (edge.display.keys) is a separate session with the keyboard role's credentials.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from contextlib import ExitStack
from typing import Any

import zenoh

from edge import bus, wire
from edge.display.config import DisplayConfig
from edge.display.view import View

log = logging.getLogger(__name__)

PUMP_S = 0.01  # the fold thread's longest wait for a sample: hand frames come every 40 ms


class Feed:
    def __init__(self, cfg: DisplayConfig, view: View):
        self.cfg, self.view = cfg, view
        self.inbox, self.alive_inbox = bus.BoundedInbox(4096), bus.BoundedInbox(256)
        self.lock = threading.Lock()  # guards the view: folded here, read by the page's stream
        self._stop = threading.Event()
        self._stack: ExitStack | None = None

    def __enter__(self) -> Feed:
        with ExitStack() as stack:
            session = stack.enter_context(bus.open_session(self.cfg.zenoh))
            everything = f"{wire.ROOT}/{self.cfg.cell}/**"
            log.info("Declaring subscriber on '%s'", everything)
            stack.enter_context(session.declare_subscriber(everything, self.inbox))
            alive = wire.stations_key(self.cfg.cell, "alive")
            log.info("Declaring liveliness subscriber on '%s' (history)", alive)
            stack.enter_context(session.liveliness().declare_subscriber(alive, self.alive_inbox, history=True))
            thread = threading.Thread(target=self._pump, name="display-feed", daemon=True)
            thread.start()
            stack.callback(thread.join, 2.0)
            stack.callback(self._stop.set)
            self._stack = stack.pop_all()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._stack is not None:
            log.info("Undeclaring the display's subscribers and closing its Zenoh session")
            self._stack.close()
            self._stack = None

    def _pump(self) -> None:
        while not self._stop.is_set():
            first = self.inbox.get(PUMP_S)
            now = time.monotonic()
            with self.lock:
                for key, _, kind in self.alive_inbox.drain():
                    self.view.liveliness(key, kind == zenoh.SampleKind.PUT)
                for key, payload, _ in ([first] if first else []) + self.inbox.drain():
                    self.view.ingest(key, payload, now)

    def snapshot(self) -> dict[str, Any]:
        with self.lock:
            snap = self.view.snapshot(time.monotonic())
        snap["drops"] = self.inbox.drops + self.alive_inbox.drops
        return snap


def make_view(cfg: DisplayConfig) -> View:
    """The View for this cell: its grammar and stations from the controller's config, the twin's arm base."""
    from edge.display.twin import layout

    ctrl = cfg.controller()
    view = View(cfg.cell, ctrl.grammar, events=deque(maxlen=cfg.events_kept), no_sensor_s=cfg.no_sensor_s,
                heartbeat_silent_s=cfg.silent_after_s(), arm_base=tuple(layout(ctrl.robot)["arm_base"]))
    for sid in cfg.stations or list(ctrl.robot.stations):
        view.station(sid)
    return view
