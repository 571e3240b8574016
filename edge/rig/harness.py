"""One local cell for the rig: the product's processes started from spec objects, and the bus recorded once.

    with LocalCell(out, cell="cell1", cap_s=120) as lc:                 # a router on a free loopback port
        lc.recorder.listen(monitor.message)                             # every sample on gesturelink/cell1/**
        ctl = lc.start(ControllerSpec(cell="cell1", cobot="arm1", action_log=out / "actions.jsonl"))
        lc.wait(lambda: lc.recorder.last(wire.cobot_key("cell1", "arm1", "state")), ctl)
        rt = lc.start(RuntimeSpec(cell="cell1", station="s1", source="replay", input=rec, may_exit=True))
        lc.wait(lambda: "s1" in lc.recorder.alive, rt)
    # on exit: this process's session closed, then every child stopped, newest first (the router last)

Each spec says what a process is (`argv`, its TOML where it takes one); no caller writes a command line. The demo,
the soak, the drills and the end-to-end benchmark each start their cell this way, and read the bus through the one
`Recorder`: a Zenoh client subscribed to the cell's keys and the stations' liveliness that stamps every sample with
the wall clock it arrived at and hands it to whoever listens.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path
from typing import Any, Literal

import zenoh
from pydantic import Field

from edge import bus, wire
from edge.config import Config
from edge.rig.processes import Child, Children, DemoError, free_port, start_router, wait_for_port, wait_ready

log = logging.getLogger(__name__)

Listener = Callable[[str, bytes, int], None]  # key, payload, arrival (Unix us)


class ControllerSpec(Config):
    """`gesturelink controller` with the simulated cell inside, a client of the local router."""

    name: str = Field("controller", description="the process's name: its log is LOGS/NAME.log")
    cell: wire.Id = "cell1"
    cobot: wire.Id = "arm1"
    action_log: Path | None = Field(None, description="--action-log: every input, command and event (JSON lines)")
    record: Path | None = Field(None, description="--record: the cell's GIF")
    gif_every_n_steps: int | None = Field(None, ge=1, description="physics steps per GIF frame (with record)")
    state_period_s: float | None = Field(None, gt=0, description="s between the cobot's state messages")

    def argv(self, endpoint: str, out: Path, cap_s: float) -> list[str]:
        args = ["controller", "--cell", self.cell, "--cobot", self.cobot, "--mode", "client", "--connect", endpoint]
        toml = [f"state_period_s = {self.state_period_s}"] if self.state_period_s is not None else []
        if self.gif_every_n_steps is not None:
            toml += ["[controller.robot.record]", f"every_n_steps = {self.gif_every_n_steps}"]
        if toml:
            path = out / f"{self.name}.toml"
            path.write_text("# written by the rig (edge.rig.harness)\n[controller]\n" + "\n".join(toml) + "\n")
            args += ["--config", str(path)]
        args += ["--action-log", str(self.action_log)] if self.action_log else []
        args += ["--record", str(self.record)] if self.record else []
        return args + ["--duration", f"{cap_s:g}"]


class RuntimeSpec(Config):
    """`gesturelink run`: one station's edge runtime on a replayed recording or the synthetic hand."""

    name: str = Field("runtime", description="the process's name: its log is LOGS/NAME.log")
    cell: wire.Id = "cell1"
    station: wire.Id = "s1"
    source: Literal["replay", "synthetic"] = "replay"
    input: Path | None = Field(None, description="replay: the recording")
    seed: int | None = Field(None, ge=0, description="synthetic: the stream's seed")
    speed: float = Field(1.0, ge=0, description="1: the recorded rate (real time)")
    model: Path | None = Field(None, description="the ONNX model (None: the runtime's default)")
    wait_for_subscriber_s: float | None = Field(None, ge=0, description="s to wait for a ready controller")
    scores: bool = Field(False, description="publish per-window scores")
    hand_stream: bool = Field(False, description="publish the hand for the display")
    json_out: Path | None = Field(None, description="--json: the run's summary")
    may_exit: bool = Field(False, description="it ends by itself at the replay's end (status 0 is no failure)")

    def argv(self, endpoint: str, out: Path, cap_s: float) -> list[str]:
        args = ["run", "--source", self.source] + (["--input", str(self.input)] if self.input else [])
        args += ["--seed", str(self.seed)] if self.seed is not None else []
        args += ["--speed", f"{self.speed:g}", "--cell", self.cell, "--station", self.station, "--mode", "client",
                 "--connect", endpoint]
        args += ["--model", str(self.model)] if self.model else []
        if self.wait_for_subscriber_s is not None:
            args += ["--wait-for-subscriber", f"{self.wait_for_subscriber_s:g}"]
        args += ["--scores"] if self.scores else []
        args += ["--hand-stream"] if self.hand_stream else []
        return args + (["--json", str(self.json_out)] if self.json_out else [])


class DisplaySpec(Config):
    """`gesturelink display`: the operator's page on HOST:PORT (port 0: a free one, chosen at start)."""

    name: str = Field("display", description="the process's name: its log is LOGS/NAME.log")
    cell: wire.Id = "cell1"
    station: wire.Id = "s1"
    bind: str = Field("127.0.0.1:0", description="HOST:PORT of the page")
    model: Path | None = Field(None, description="the model whose thresholds the bars show")

    def argv(self, endpoint: str, out: Path, cap_s: float) -> list[str]:
        args = ["display", "--cell", self.cell, "--bind", self.bind, "--mode", "client", "--connect", endpoint]
        return args + (["--model", str(self.model)] if self.model else []) + ["--station", self.station]

    @property
    def port(self) -> int:
        return int(self.bind.rpartition(":")[2])


class OperatorSpec(Config):
    """The soak's keyboard operator (edge.rig.soak.operator), from its job file."""

    name: str = Field("operator", description="the process's name: its log is LOGS/NAME.log")
    job: Path = Field(description="the operator's job (JSON, an edge.rig.soak.operator.OperatorJob)")
    may_exit: bool = Field(True, description="it ends when its duration is over")

    def argv(self, endpoint: str, out: Path, cap_s: float) -> list[str]:
        return [str(self.job)]


Spec = ControllerSpec | RuntimeSpec | DisplaySpec | OperatorSpec
MODULES = {OperatorSpec: "edge.rig.soak.operator"}  # the rest are gesturelink commands (edge.cli)


class Recorder:
    """The cell's bus, as one client sees it: every sample on `keys` (default gesturelink/<cell>/**) stamped with
    its arrival and handed to each listener when the owner pumps (`live`: at once, on Zenoh's thread, for an owner
    that waits without pumping); the stations alive (liveliness, with history, on each pump)."""

    def __init__(self, cell: str, keys: tuple[str, ...] | None = None, depth: int = 65536, live: bool = False):
        self.cell, self.keys, self.live = cell, keys or (f"{wire.ROOT}/{cell}/**",), live
        self.lock = threading.Lock()  # live: held while listeners run; readers of what they keep take it too
        self.inbox, self._alive_inbox = _StampedInbox(depth), bus.BoundedInbox(256)
        self.alive: set[str] = set()
        self._listeners: list[Listener] = []
        self._alive_listeners: list[Callable[[str, bool, int], None]] = []
        self._pumped: list[Callable[[], None]] = []
        self._last: dict[str, bytes] = {}

    def declare(self, session: zenoh.Session, stack: ExitStack) -> None:
        for key in self.keys:
            log.info("Recording '%s'", key)
            stack.enter_context(session.declare_subscriber(key, self._now if self.live else self.inbox))
        stack.enter_context(session.liveliness().declare_subscriber(f"{wire.ROOT}/{self.cell}/*/alive",
                                                                    self._alive_inbox, history=True))

    def listen(self, on_sample: Listener | None = None, on_alive: Callable[[str, bool, int], None] | None = None,
               on_pump: Callable[[], None] | None = None) -> None:
        """`on_sample(key, payload, arrival_us)` for every sample; `on_alive(station, alive, arrival_us)`;
        `on_pump()` after each pump."""
        for fs, f in ((self._listeners, on_sample), (self._alive_listeners, on_alive), (self._pumped, on_pump)):
            if f is not None:
                fs.append(f)

    def pump(self, timeout_s: float) -> None:
        """Hand on what arrived, waiting up to `timeout_s` for the first sample."""
        now_us = time.time_ns() // 1000
        for key, _, kind in self._alive_inbox.drain():
            station, alive = key.split("/")[2], kind == zenoh.SampleKind.PUT
            (self.alive.add if alive else self.alive.discard)(station)
            for f in self._alive_listeners:
                f(station, alive, now_us)
        first = self.inbox.get(timeout_s)
        for key, payload, arrival_us in ([first] if first else []) + self.inbox.drain():
            self._last[key] = payload
            for g in self._listeners:
                g(key, payload, arrival_us)
        for h in self._pumped:
            h()

    def _now(self, sample: zenoh.Sample) -> None:
        key, payload = str(sample.key_expr), sample.payload.to_bytes()
        with self.lock:
            self._last[key] = payload
            for g in self._listeners:
                g(key, payload, time.time_ns() // 1000)

    def last(self, key: str) -> bytes | None:
        """The latest payload seen on `key` (None: none yet)."""
        return self._last.get(key)

    @property
    def drops(self) -> int:
        return self.inbox.drops


class LocalCell:
    """A router on a free loopback port, this process's client session on it with the `Recorder`, and the
    processes `start`ed from specs; everything stopped on exit (a stopped process is continued first)."""

    def __init__(self, out: Path, cell: str = "cell1", cap_s: float = 600.0, startup_timeout_s: float = 30.0,
                 stop_timeout_s: float = 20.0, record: tuple[str, ...] | None = None, live: bool = False,
                 echo: Callable[[str], None] | None = None):
        self.out, self.cap_s, self.startup_timeout_s = out, cap_s, startup_timeout_s
        self.kids = Children(out / "logs", stop_timeout_s)
        self.recorder = Recorder(cell, record, live=live)
        self.echo = echo or (lambda line: None)
        self.started = time.monotonic()
        self._stack = ExitStack()

    def __enter__(self) -> "LocalCell":
        try:
            self.out.mkdir(parents=True, exist_ok=True)
            self._stack.enter_context(self.kids)
            self.router, self.endpoint = start_router(self.kids, self.startup_timeout_s, f"{self.cap_s:g}")
            self.echo(f"[{self.elapsed_s():5.1f} s] router up on {self.endpoint} (pid {self.router.proc.pid})")
            # multicast scouting stays off (ZenohConfig's default): every part names the router
            self.session = self._stack.enter_context(bus.open_session(self.zenoh()))
            self.recorder.declare(self.session, self._stack)
            return self
        except BaseException:  # a router that would not start, Ctrl-C: stop whatever was started, then say why
            self._stack.close()
            raise

    def __exit__(self, *exc: Any) -> None:
        self._stack.close()

    def zenoh(self) -> bus.ZenohConfig:
        """A client of the cell's router (for a session of the caller's own)."""
        return bus.ZenohConfig(mode="client", connect=[self.endpoint])

    def elapsed_s(self) -> float:
        return time.monotonic() - self.started

    def start(self, spec: Spec) -> Child:
        """The process `spec` describes, started (not waited for: `wait` or `wait_for_port`)."""
        argv = spec.argv(self.endpoint, self.out, self.cap_s)
        return self.kids.start(spec.name, argv, may_exit=getattr(spec, "may_exit", False),
                               module=MODULES.get(type(spec), "edge.cli"))

    def start_display(self, spec: DisplaySpec) -> tuple[Child, int]:
        """The display on its address (a free port for port 0), and that port, listening."""
        host, _, port = spec.bind.rpartition(":")
        spec = spec.model_copy(update={"bind": f"{host}:{int(port) or free_port()}"})
        child = self.start(spec)
        return child, spec.port

    def wait(self, ready: Callable[[], Any], child: Child, timeout_s: float | None = None) -> None:
        """Pump the recorder until `ready()`; a DemoError naming `child` if it does not come up in time, or for
        the first process that died meanwhile."""
        wait_ready(ready, child, self.kids, self.pump, timeout_s or self.startup_timeout_s)

    def wait_for_port(self, port: int, child: Child, timeout_s: float | None = None) -> None:
        wait_for_port(port, child, self.kids, timeout_s or self.startup_timeout_s)

    def pump(self, timeout_s: float) -> None:
        self.recorder.pump(timeout_s)

    def check(self) -> None:
        """A DemoError for the first process that exited when it should not have."""
        self.kids.check()

    def stopped(self) -> dict[str, str | None]:
        """How each process ended (None: still running)."""
        return {c.name: c.stopped for c in self.kids.children}


class _StampedInbox(bus.BoundedInbox):
    """BoundedInbox whose items carry the wall clock (Unix us) at which Zenoh handed the sample to this process."""

    def __call__(self, sample: zenoh.Sample) -> None:
        item = (str(sample.key_expr), sample.payload.to_bytes(), time.time_ns() // 1000)
        try:
            self.queue.put_nowait(item)
        except queue.Full:
            with self._lock:
                self.drops += 1


__all__ = ["ControllerSpec", "DemoError", "DisplaySpec", "LocalCell", "OperatorSpec", "Recorder", "RuntimeSpec"]
