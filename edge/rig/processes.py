"""The rig's child processes: each a real `gesturelink` command in its own process, with its own log file, stopped
the way an operator stops it (SIGINT, then wait) and killed only when it does not stop.

    with Children(Path("runs/demo/logs")) as kids:
        router = kids.start("router", ["router", "--listen", "tcp/127.0.0.1:7447"])
        kids.check()       # DemoError naming the process and its last log line, if one died
    # on exit: every child still running gets SIGINT, newest first (the router last)
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from collections.abc import Callable
from typing import IO, Any

from edge.errors import GesturelinkError

log = logging.getLogger(__name__)


class DemoError(GesturelinkError):
    """The demo could not run to its verdict: a process died or never came up."""

    exit_code = 1


@dataclass
class Child:
    name: str
    proc: subprocess.Popen
    log_path: Path
    may_exit: bool = False  # it ends by itself when its work is done (the runtime, at the replay's end)
    stopped: str | None = field(default=None)  # how it ended, once stopped

    def last_line(self) -> str:
        try:
            lines = [ln.strip() for ln in self.log_path.read_text(errors="replace").splitlines() if ln.strip()]
        except OSError:
            return "(no log)"
        return lines[-1] if lines else "(empty log)"


class Children:
    def __init__(self, logs: Path, stop_timeout_s: float = 20.0):
        self.logs, self.stop_timeout_s = logs, stop_timeout_s
        self.children: list[Child] = []
        self._files: list[IO[Any]] = []

    def __enter__(self) -> "Children":
        self.logs.mkdir(parents=True, exist_ok=True)
        return self

    def __exit__(self, *exc: Any) -> None:
        for child in reversed(self.children):
            self.stop(child)
        for f in self._files:
            f.close()

    def start(self, name: str, args: list[str], may_exit: bool = False, module: str = "edge.cli") -> Child:
        """`python -m MODULE ARGS` (the gesturelink CLI unless told) with stdout and stderr in LOGS/NAME.log. Its own
        session: a Ctrl-C at the terminal reaches the demo alone, which then stops the children in order rather
        than all at once."""
        path = self.logs / f"{name}.log"
        f = path.open("w")
        self._files.append(f)
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        proc = subprocess.Popen([sys.executable, "-m", module, *args], stdout=f, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, env=env, start_new_session=True)
        log.info("Started %s (pid %d): %s %s", name, proc.pid, "gesturelink" if module == "edge.cli" else module,
                 " ".join(args))
        child = Child(name, proc, path, may_exit)
        self.children.append(child)
        return child

    def check(self) -> None:
        """A DemoError for the first child that exited when it should not have."""
        for child in self.children:
            rc = child.proc.poll()
            if rc is not None and child.stopped is None and not (child.may_exit and rc == 0):
                child.stopped = f"exited with status {rc}"
                raise DemoError(f"{child.name} exited with status {rc}: {child.last_line()} (log: {child.log_path})")

    def stop(self, child: Child) -> str:
        """SIGINT (the commands' clean shutdown), wait; SIGKILL only when it does not exit in time."""
        timeout_s = self.stop_timeout_s
        if child.stopped is not None:
            return child.stopped
        if child.proc.poll() is not None:
            child.stopped = f"had exited with status {child.proc.returncode}"
            return child.stopped
        child.proc.send_signal(signal.SIGCONT)  # a stopped process (a drill's freeze) cannot handle the SIGINT
        child.proc.send_signal(signal.SIGINT)
        try:
            rc = child.proc.wait(timeout_s)
            child.stopped = f"stopped by SIGINT (status {rc})"
        except (subprocess.TimeoutExpired, KeyboardInterrupt):
            child.proc.kill()
            child.proc.wait()
            child.stopped = f"KILLED: no exit within {timeout_s:g} s of SIGINT"
            log.warning("%s (pid %d) %s", child.name, child.proc.pid, child.stopped)
        log.info("%s (pid %d) %s", child.name, child.proc.pid, child.stopped)
        return child.stopped


def wait_ready(ready: Callable[[], bool], child: Child, kids: Children, pump: Callable[[float], Any],
               timeout_s: float) -> None:
    """Until `ready()`; `pump(s)` waits up to s seconds doing the caller's work (reading its subscriptions). A
    DemoError naming `child` if it does not come up in time, or for the first child that died meanwhile."""
    deadline = time.monotonic() + timeout_s
    while not ready():
        kids.check()
        if time.monotonic() > deadline:
            raise DemoError(f"{child.name} did not come up within {timeout_s:g} s: {child.last_line()} "
                            f"(log: {child.log_path})")
        pump(0.05)


def free_port() -> int:
    """A TCP port free on loopback now (the router binds it a moment later)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for_port(port: int, child: Child, kids: Children, timeout_s: float) -> None:
    """Until something accepts TCP connections on 127.0.0.1:`port`; a DemoError if `child` dies or time runs out."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        kids.check()
        with socket.socket() as s:
            s.settimeout(0.2)
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise DemoError(f"{child.name} did not listen on 127.0.0.1:{port} within {timeout_s:g} s "
                    f"(log: {child.log_path})")


def start_router(kids: Children, timeout_s: float, cap_s: str, tries: int = 3) -> tuple[Child, str]:
    """`gesturelink router` on a free loopback port, up and listening; another port if someone took this one first.
    `cap_s`: its --duration, so a router orphaned by a killed parent still ends."""
    for attempt in range(1, tries + 1):
        port = free_port()
        endpoint = f"tcp/127.0.0.1:{port}"
        router = kids.start("router", ["router", "--listen", endpoint, "--duration", cap_s])
        try:
            wait_for_port(port, router, kids, timeout_s)
            kids.check()  # something else may have answered on the port while the router failed to bind it
            return router, endpoint
        except DemoError:
            if attempt == tries or router.proc.poll() is None:
                raise
            kids.children.remove(router)
            log.warning("router could not listen on %s (%s); trying another port", endpoint, router.last_line())
    raise AssertionError("unreachable")
