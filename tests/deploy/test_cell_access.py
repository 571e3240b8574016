"""The shipped access control on a real router process, with the real `gesturelink run` and `gesturelink
controller` processes: gestures, heartbeats and liveliness reach the controller in both start orders, and no role
can write a key that is not its own (the full forgery matrix), each refusal in the router's log."""

from __future__ import annotations

import json
import re
import threading
from pathlib import Path

import pytest

from edge import acl, bus, wire
from edge.rig.demo import performance
from edge.rig.demo.config import ScriptConfig
from edge.rig.processes import Children
from tests.edge.netutil import wait_until

from .cell import CELL, COBOT, PASSWORDS, SHIPPED, Cell, client, refusals


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    return performance.write(ScriptConfig(), tmp_path_factory.mktemp("perf") / "performance.jsonl").path


def _published(log: Path) -> int:
    m = re.search(r"model frames, \d+ windows, (\d+) gestures", log.read_text())
    assert m, f"no summary in {log}"
    return int(m.group(1))


@pytest.mark.parametrize("order", ["controller first", "edge first"])
def test_gestures_heartbeats_and_liveliness_reach_the_controller_in_either_start_order(tmp_path, recording, order):
    with Children(tmp_path / "logs") as kids:
        cell = Cell(tmp_path, kids)
        with client(tmp_path, cell.ep, "monitor") as monitor:
            if order == "controller first":
                ctrl = cell.controller()
                assert wait_until(lambda: cell.controller_status(monitor) is not None, 60), ctrl.last_line()
                edge = cell.edge(recording)
            else:
                edge = cell.edge(recording)
                assert wait_until(lambda: "Waiting up to" in edge.log_path.read_text(), 60), edge.last_line()
                ctrl = cell.controller()
            assert edge.proc.wait(120) == 0, edge.last_line()
            published = _published(edge.log_path)
            assert published >= 2  # the operator's TWO and GRAB at least
            print(f"{order}: {published} gestures published")
            assert wait_until(lambda: len([r for r in cell.logged("input") if r["origin"] == "gesture"])
                              == published, 10)
            # every gesture taken as it came: none refused as stale (the controller's loop ran when it arrived)
            refused = [r["reason"] for r in cell.logged("event") if r["event"] == "rejected"]
            assert not [why for why in refused if why.startswith("stale")], refused
            assert [r["alive"] for r in cell.logged("liveliness") if r["station"] == "s1"][:1] == [True]
            assert wait_until(lambda: (cell.controller_status(monitor) or {}).get("counters", {})
                              .get("heartbeats", 0) > 0, 10)
            kids.check()


def _answering(session, key: str, what: str, user: str):
    """A status queryable that replies on its own (concrete) key, as the runtime's and the controller's do."""
    return session.declare_queryable(key, lambda q: q.reply(key, json.dumps({what: user})))


def _tokens(session) -> list[str]:
    return sorted(str(r.ok.key_expr) for r in session.liveliness().get(f"gesturelink/{CELL}/**", timeout=1.0)
                  if r.ok is not None)


# every key of the cell's key space, and who owns it (may write it)
def _keys() -> dict[str, set[str]]:
    owned: dict[str, set[str]] = {}
    for s in SHIPPED.stations:
        for t in acl.EDGE_PUTS:
            owned.setdefault(wire.station_key(CELL, s, t), set()).add(f"edge-{s}")
        for t in acl.KEYBOARD_PUTS:
            owned.setdefault(wire.station_key(CELL, s, t), set()).add(f"keyboard-{s}")
    for t in ("command", "state", "event"):
        owned[wire.cobot_key(CELL, COBOT, t)] = {"controller"}
    return owned


def test_no_role_can_write_a_key_that_is_not_its_own(tmp_path):
    """Every role puts a marked payload on every key it does not own, declares a liveliness token and a status
    queryable for every station it is not, and the monitor (who reads everything) and the real controller see none
    of it; each role's own put on its own key does arrive, so the monitor was listening."""
    owned = _keys()
    with Children(tmp_path / "logs") as kids:
        cell = Cell(tmp_path, kids)
        ctrl = cell.controller()
        with client(tmp_path, cell.ep, "monitor") as monitor:
            assert wait_until(lambda: cell.controller_status(monitor) is not None, 60), ctrl.last_line()
            seen, lock = [], threading.Lock()

            def collect(sample):
                body = sample.payload.to_bytes()
                if b"forged" in body or b"genuine" in body:
                    with lock:
                        seen.append((str(sample.key_expr), json.loads(body)))

            monitor.declare_subscriber(f"gesturelink/{CELL}/**", collect)
            forged, genuine = 0, 0
            sessions, declared = [], []  # kept: dropping a token undeclares it
            for user in PASSWORDS:
                session = client(tmp_path, cell.ep, user)
                sessions.append(session)
                for key, owners in owned.items():
                    if user not in owners:
                        session.put(key, json.dumps({"forged": user}))
                        forged += 1
                for station in SHIPPED.stations:
                    if user not in (f"edge-{station}", f"keyboard-{station}"):
                        declared.append(session.liveliness().declare_token(wire.station_key(CELL, station, "alive")))
                    if user != f"edge-{station}":
                        declared.append(_answering(session, wire.station_key(CELL, station, "status"), "forged", user))
                if user != "controller":
                    declared.append(_answering(session, wire.cobot_key(CELL, COBOT, "status"), "forged", user))
                    # the controller's readiness: a station that forged it would make runtimes send into the void
                    declared.append(session.liveliness().declare_token(wire.cobot_key(CELL, COBOT, wire.READY)))
                if user == "edge-s1":  # the controls for tokens and queryables: a station's own do arrive
                    declared.append(session.liveliness().declare_token(wire.station_key(CELL, "s1", "alive")))
                    declared.append(_answering(session, wire.station_key(CELL, "s1", "status"), "genuine", user))
                for key, owners in owned.items():  # the control: its own keys, after the forged ones
                    if user in owners:
                        session.put(key, json.dumps({"genuine": user}))
                        genuine += 1
            assert wait_until(lambda: len([1 for _, b in seen if "genuine" in b]) == genuine, 10)
            assert [s for s in seen if "forged" in s[1]] == []
            replies = bus.query_json(monitor, f"gesturelink/{CELL}/**/status", timeout_s=2.0)
            assert [r for r in replies if "forged" in r] == []
            assert {"genuine": "edge-s1"} in replies and any(r.get("component") == "controller" for r in replies)
            alive = wire.station_key(CELL, "s1", "alive")
            ready = wire.cobot_key(CELL, COBOT, wire.READY)  # the real controller's, once: no forged twin
            assert wait_until(lambda: _tokens(monitor) == [ready, alive], 5), _tokens(monitor)
            for session in sessions:
                session.close()
        # the controller saw only the genuine (and, as messages, malformed) control puts on the keys it reads
        read_by_controller = sorted(k for k, owners in owned.items() for _ in owners
                                    if k.endswith(("/gesture", "/hold", "/keys")))
        assert cell.logged("input") == [] and sorted(r["key"] for r in cell.logged("malformed")) == read_by_controller
        kids.check()
    denied = refusals(cell.router.log_path)
    missing = [(u, k) for k, owners in owned.items() for u in PASSWORDS
               if u not in owners and (u, "Put", k) not in denied]
    assert missing == [], f"refusals the router did not log: {missing[:5]}"
    ready = wire.cobot_key(CELL, COBOT, wire.READY)
    assert {(u, "Declare/Undeclare Liveliness Token", ready) for u in PASSWORDS if u != "controller"} <= denied
    print(f"forgery matrix: {forged} forged puts by {len(PASSWORDS)} roles, 0 delivered; {genuine} genuine delivered")
