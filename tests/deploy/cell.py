"""A cell on loopback for the deployment tests: the shipped router config's access control and authentication
loaded into a real router process, and client configs with each role's credentials.

TLS needs the plant's certificates, so only the link changes (tls -> tcp on 127.0.0.1); the `access_control`
section is read from the shipped file by Zenoh's own parser, exactly as zenohd would read it.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import zenoh

from edge import acl, bus, wire
from edge.demo.processes import Children, wait_for_port
from tests.edge.netutil import free_port

ROUTER_FILE = Path(__file__).resolve().parents[2] / "deploy" / "zenoh" / "router.json5"
SHIPPED = acl.CellSpec(cell="cell1", stations=["s1", "s2"], cobots=["arm1"])  # what the shipped file describes
CELL, COBOT = SHIPPED.cell, SHIPPED.cobots[0]
PASSWORDS = {u: f"pw-{u}" for u in acl.users(SHIPPED)}


def shipped_access_control() -> dict:
    return json.loads(zenoh.Config.from_file(str(ROUTER_FILE)).get_json("access_control"))


def write_router(folder: Path, endpoint: str) -> Path:
    users = folder / "users.txt"
    users.write_text("".join(f"{u}:{p}\n" for u, p in PASSWORDS.items()))
    conf = {"mode": "router", "listen": {"endpoints": [endpoint]},
            "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
            "transport": {"auth": {"usrpwd": {"dictionary_file": str(users)}}},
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
