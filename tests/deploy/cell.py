"""A cell on loopback for the deployment tests: the shipped router config's access control and authentication
loaded into a real router process, and client configs with each role's credentials.

TLS needs the plant's certificates, so only the link changes (tls -> tcp on 127.0.0.1); the `access_control`
section and the message size bound are read from the shipped file by Zenoh's own parser, exactly as zenohd would
read them.
"""

from __future__ import annotations

import json
import re
import threading
import time
from pathlib import Path

import zenoh

from edge import acl, bus, cellspec, wire
from edge.rig.processes import Children, wait_for_port
from tests.edge.netutil import free_port, wait_until

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"
ROUTER_FILE = DEPLOY / "zenoh" / "router.json5"
SHIPPED = acl.RouterCell.of(cellspec.read(DEPLOY / "cell.toml"))  # what the shipped files describe
CELL, COBOT = SHIPPED.cell, SHIPPED.cobots[0]
PASSWORDS = {u: f"pw-{u}" for u in acl.users(SHIPPED)}


def shipped(key: str) -> dict:
    """A section of the shipped router config, as Zenoh's own parser reads it."""
    return json.loads(zenoh.Config.from_file(str(ROUTER_FILE)).get_json(key))


def shipped_access_control() -> dict:
    return shipped("access_control")


def write_router(folder: Path, endpoint: str) -> Path:
    users = folder / "users.txt"
    users.write_text("".join(f"{u}:{p}\n" for u, p in PASSWORDS.items()))
    conf = {"mode": "router", "listen": {"endpoints": [endpoint]},
            "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
            "transport": {"auth": {"usrpwd": {"dictionary_file": str(users)}},
                          "link": {"rx": shipped("transport/link/rx")}},
            "access_control": shipped_access_control()}
    path = folder / "router.json5"
    path.write_text(json.dumps(conf, indent=1))
    return path


def write_client(folder: Path, endpoint: str, user: str, password: str | None = None) -> Path:
    conf = {"mode": "client", "connect": {"endpoints": [endpoint]}, "scouting": {"multicast": {"enabled": False}},
            "transport": {"auth": {"usrpwd": {"user": user, "password": password or PASSWORDS[user]}}}}
    path = folder / f"{user}.json5"
    path.write_text(json.dumps(conf, indent=1))
    return path


def client(folder: Path, endpoint: str, user: str) -> zenoh.Session:
    return bus.open_session(bus.ZenohConfig(config_file=write_client(folder, endpoint, user)))


def refusals(router_log: Path) -> set[tuple[str, str, str]]:
    """(user, message kind, key) of every refusal the router logged (`gesturelink router --log-access`)."""
    text = re.sub(r"\x1b\[[0-9;]*m", "", router_log.read_text(errors="replace"))
    found = re.findall(r"Username\(([^)]+)\).*? is unauthorized to (.+?) \((?:ingress|egress)\) on (\S+)", text)
    return {(user, what, key) for user, what, key in found}


class Cell:
    """Router, controller and (optionally) an edge runtime as real processes; a monitor session that watches."""

    def __init__(self, tmp: Path, kids: Children):
        self.tmp, self.kids = tmp, kids
        self.port = free_port()
        self.ep = f"tcp/127.0.0.1:{self.port}"
        self.router = kids.start("router", ["router", "--listen", self.ep, "--zenoh-config",
                                            str(write_router(tmp, self.ep)), "--log-access"])
        wait_for_port(self.port, self.router, kids, 30)
        self.actions = tmp / "actions.jsonl"

    def controller(self):
        return self.kids.start("controller", ["controller", "--cell", CELL, "--cobot", COBOT, "--zenoh-config",
                                              str(write_client(self.tmp, self.ep, "controller")),
                                              "--action-log", str(self.actions)])

    def edge(self, recording: Path):
        return self.kids.start("edge", ["run", "--source", "replay", "--input", str(recording), "--speed", "0",
                                        "--cell", CELL, "--station", "s1", "--wait-for-subscriber", "60",
                                        "--zenoh-config", str(write_client(self.tmp, self.ep, "edge-s1"))],
                               may_exit=True)

    def controller_status(self, monitor) -> dict | None:
        replies = bus.query_json(monitor, wire.cobot_key(CELL, COBOT, "status"), timeout_s=1.0)
        return replies[0] if replies else None

    def logged(self, kind: str) -> list[dict]:
        if not self.actions.exists():
            return []
        return [r for r in map(json.loads, self.actions.read_text().splitlines()) if r["kind"] == kind]

    def runtime(self, sensor: Path, name: str = "runtime", station: str = "s1"):
        """`gesturelink run` for `station` as its edge-<station> role, replaying `sensor` in real time."""
        return self.kids.start(name, ["run", "--source", "replay", "--input", str(sensor), "--speed", "1",
                                      "--cell", CELL, "--station", station, "--zenoh-config",
                                      str(write_client(self.tmp, self.ep, f"edge-{station}"))])

    def keyboard(self, script: Path, station: str):
        """`gesturelink keyboard` for `station` as its keyboard-<station> role, playing `script`, then staying up."""
        return self.kids.start(f"keyboard-{station}", [
            "keyboard", "--cell", CELL, "--cobot", COBOT, "--station", station, "--script", str(script),
            "--linger", "120", "--zenoh-config", str(write_client(self.tmp, self.ep, f"keyboard-{station}"))])

    def controller_log(self) -> str:
        return (self.kids.logs / "controller.log").read_text(errors="replace")


class Events:
    """The cobot's events as the monitor sees them."""

    def __init__(self, monitor: zenoh.Session):
        self.seen: list[wire.CobotEvent] = []
        self._lock = threading.Lock()
        self._sub = monitor.declare_subscriber(wire.cobot_key(CELL, COBOT, "event"), self._event)

    def _event(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self.seen.append(wire.decode(wire.CobotEvent, sample.payload.to_bytes()))

    def find(self, event: str, station: str | None = None, after: int = 0) -> list[wire.CobotEvent]:
        with self._lock:
            return [e for e in self.seen[after:] if e.event == event and station in (None, e.station)]

    def wait(self, event: str, station: str | None = None, after: int = 0, timeout_s: float = 20.0
             ) -> wire.CobotEvent:
        assert wait_until(lambda: self.find(event, station, after), timeout_s), \
            f"no {event!r} event for {station or 'any station'}; saw {[(e.event, e.reason) for e in self.seen]}"
        return self.find(event, station, after)[0]

    def mark(self) -> int:
        with self._lock:
            return len(self.seen)


class Keys:
    """A station's keys as its keyboard-<station> role: commands on .../keys, a hold on the hold lane."""

    def __init__(self, folder: Path, endpoint: str, station: str):
        self.station, self.seq = station, 0
        self.session = client(folder, endpoint, f"keyboard-{station}")
        self.pubs = {t: self.session.declare_publisher(wire.station_key(CELL, station, t), encoding=bus.JSON,
                                                       express=True) for t in ("keys", "hold")}
        assert wait_until(lambda: all(p.matching_status.matching for p in self.pubs.values()), 20)

    def send(self, action: str, tool: int | None = None) -> int:
        self.seq += 1
        cmd = wire.CobotCommand(seq=self.seq, cell=CELL, cobot=COBOT, action=action, tool=tool, station=self.station,
                                origin="keyboard", issued_time_us=time.time_ns() // 1000)
        self.pubs["hold" if action == "hold" else "keys"].put(cmd.to_bytes())
        return self.seq

    def close(self) -> None:
        self.session.close()
