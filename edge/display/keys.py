"""The keyboard fallback from the page: the published keyboard baseline (edge.controller.keyboard's KeyComposer,
keys 1-4 g e d x o) for each station, sent as CobotCommand origin "keyboard" on gesturelink/<cell>/<station>/keys,
and a hold on the hold lane (.../hold) as the keyboard itself sends it: the keyboard role's keys. The controller
admits, checks and queues them like any keyboard's; nothing here can reach the cobot's command key. Off unless the
display's config turns it on.

A key is sent only for a station the keyboard's credentials are bound to (the router's access control would drop
any other put without telling the sender: answering "sent" for it would be a lie), and a put Zenoh refuses is
reported as refused.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from contextlib import ExitStack
from typing import Any

import zenoh

from edge import bus, wire
from edge.controller.keyboard import KeyboardConfig, KeyComposer
from edge.display.config import DisplayConfig
from edge.errors import GesturelinkError

log = logging.getLogger(__name__)


class KeyRefused(GesturelinkError):
    """A key the display does not send, or Zenoh did not: `status` is the HTTP status the page is answered with."""

    def __init__(self, message: str, status: int = 403):
        super().__init__(message)
        self.status = status


def login(zcfg: bus.ZenohConfig) -> str | None:
    """The Zenoh user name a session with `zcfg` logs in as (transport/auth/usrpwd/user), or None: no login."""
    user = json.loads(bus.zenoh_config(zcfg).get_json("transport/auth/usrpwd/user") or "null")
    return user or None


class PageKeyboard:
    def __init__(self, cfg: DisplayConfig, cobot: str):
        self.cfg, self.cobot = cfg, cobot
        self.zenoh = cfg.keyboard.zenoh or cfg.zenoh
        ctrl = cfg.controller()
        self.timeout_s = ctrl.grammar.selection_timeout_s  # a key selection expires as a gesture's does
        self.user = login(self.zenoh)
        cell_stations = cfg.stations or list(ctrl.robot.stations)
        # the router binds a keyboard-<station> login to that station's keys and refuses every other login's puts
        self.stations = cell_stations if self.user is None else \
            [s for s in cell_stations if self.user == f"keyboard-{s}"]
        self._composers: dict[str, KeyComposer] = {}
        self._pubs: dict[str, Any] = {}
        self._lock = threading.Lock()
        self._stack: ExitStack | None = None

    def __enter__(self) -> PageKeyboard:
        with ExitStack() as stack:
            self.session = stack.enter_context(bus.open_session(self.zenoh))
            self._stack = stack.pop_all()
        log.info("page keyboard: logs in as %s, sends for %s", self.user or "nobody (no login)",
                 ", ".join(self.stations) or "no station")
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._stack is not None:
            log.info("Undeclaring the page keyboard's publishers and closing its session")
            for pub in self._pubs.values():
                pub.undeclare()
            self._stack.close()
            self._stack = None

    def press(self, station: str, key: str) -> dict[str, Any]:
        """One key at one station: what was sent (if anything) and the line the keyboard would print; KeyRefused
        for a station these credentials cannot send for, or a put that failed."""
        wire.check_station(station)
        if station not in self.stations:
            raise KeyRefused(f"station {station}: this display's keyboard logs in as {self.user}, which the router "
                             f"lets send for {', '.join(self.stations) or 'no station'} only")
        with self._lock:
            composer = self._composers.get(station)
            if composer is None:
                composer = KeyComposer(KeyboardConfig(cell=self.cfg.cell, station=station, cobot=self.cobot,
                                                      selection_timeout_s=self.timeout_s))
                # numbered from the Unix time in ms: never the small numbers a station's own keyboard uses, and
                # higher after a restart, so the controller's duplicate check never refuses a fresh key
                composer.seq = time.time_ns() // 1_000_000
                self._composers[station] = composer
            cmd, line = composer.press(key, time.time_ns() // 1000)
            heard = None
            if cmd is not None:
                lane = "hold" if cmd.action == "hold" else "keys"
                pub = self._publisher(station, lane)
                heard = bool(pub.matching_status.matching)
                try:
                    pub.put(cmd.to_bytes())
                except zenoh.ZError as e:
                    raise KeyRefused(f"{cmd.action} at {station}: Zenoh refused the put: {bus._said(e)}", 502) from None
                if not heard:
                    line += f": NO CONTROLLER subscribes to {wire.station_key(self.cfg.cell, station, lane)}"
                log.info("page keyboard at %s: %s", station, line)
        return {"station": station, "key": key, "sent": cmd is not None, "heard": heard, "line": line,
                "seq": cmd.seq if cmd is not None else None}

    def _publisher(self, station: str, lane: str):
        if (station, lane) not in self._pubs:
            key = wire.station_key(self.cfg.cell, station, lane)
            log.info("Declaring publisher on '%s' (page keyboard)", key)
            # as the keyboard sends them (edge.controller.keyboard): the hold at REAL_TIME, blocking, never dropped
            hold = lane == "hold"
            self._pubs[station, lane] = self.session.declare_publisher(
                key, encoding=bus.JSON, express=True,
                priority=zenoh.Priority.REAL_TIME if hold else zenoh.Priority.INTERACTIVE_HIGH,
                congestion_control=zenoh.CongestionControl.BLOCK if hold else zenoh.CongestionControl.DROP)
        return self._pubs[station, lane]
