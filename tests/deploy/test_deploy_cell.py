"""`gesturelink deploy cell`: a cell from its spec alone. The shipped deploy/ is exactly what it writes from
deploy/cell.toml; a two-station cell written into a temporary folder runs from that folder with nothing written by
hand (the router, the controller, both edge runtimes and the display, over mTLS with the generated access control),
and each station's gesture reaches the controller and the display. Only the runtimes' source flags are added: the
spec cannot say that a test replays a recording instead of reading a Leap sensor."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from edge import bus, cellspec, wire
from edge.rig.demo import performance
from edge.rig.demo.config import ScriptConfig
from edge.rig.processes import Children, wait_for_port
from tests.edge.netutil import free_port, wait_until

from .cell import DEPLOY, Events

NOT_WRITTEN = {"systemd", "zenoh/workstation.json5"}  # shipped beside the generated files, by hand


def deploy_cell(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "edge.cli", "deploy", "cell", *map(str, args)],
                          capture_output=True, text=True)


def files(root: Path) -> dict[str, Path]:
    return {str(p.relative_to(root)): p for p in sorted(root.rglob("*")) if p.is_file()}


def test_the_shipped_files_are_what_deploy_cell_writes_from_the_example_spec(tmp_path):
    r = deploy_cell(DEPLOY / "cell.toml", "--out", tmp_path, "--prefix", "/etc/gesturelink", "--no-secrets")
    assert r.returncode == 0, r.stderr
    written = files(tmp_path)
    shipped = {k: p for k, p in files(DEPLOY).items() if k.split("/")[0] not in NOT_WRITTEN and k not in NOT_WRITTEN}
    assert sorted(written) == sorted(shipped)
    for name, path in written.items():
        assert path.read_text() == shipped[name].read_text(), f"deploy/{name} is not what deploy cell writes"


def test_with_secrets_the_files_differ_only_in_the_passwords_which_are_the_routers(tmp_path):
    r = deploy_cell(DEPLOY / "cell.toml", "--out", tmp_path, "--prefix", "/etc/gesturelink")
    assert r.returncode == 0, r.stderr
    users = dict(line.split(":", 1) for line in (tmp_path / "zenoh-users.txt").read_text().splitlines())
    assert len(set(users.values())) == len(users) == 6
    for name, shipped in files(DEPLOY).items():
        if name.split("/")[0] in NOT_WRITTEN or name in NOT_WRITTEN:
            continue
        text = (tmp_path / name).read_text()
        if name.startswith("zenoh/") and name != "zenoh/router.json5":
            user = Path(name).stem
            conf = json.loads(text[text.index("{"):])
            assert conf["transport"]["auth"]["usrpwd"] == {"user": user, "password": users[user]}
            assert (tmp_path / name).stat().st_mode & 0o077 == 0  # a password inside: its owner only
            text = text.replace(users[user], "change-me-at-install")
            shipped_text = re.sub(r"// The password is a placeholder.*\n", "", shipped.read_text())
        else:
            shipped_text = shipped.read_text()
        assert text == shipped_text, name
    again = deploy_cell(DEPLOY / "cell.toml", "--out", tmp_path)
    assert again.returncode == 2 and "--force" in again.stderr  # installed certificates are never replaced silently


@pytest.mark.parametrize("edit, error", [
    ("deadman_ms = 250.0", "deadman_ms = 120.0"),
    ('hold = "CROSS"', 'hold = "CROS"'),
    ("[stations.s2]", "[stations.cobot]"),
])
def test_a_bad_spec_is_one_line_naming_it(tmp_path, edit, error):
    spec = tmp_path / "cell.toml"
    spec.write_text((DEPLOY / "cell.toml").read_text().replace(edit, error))
    r = deploy_cell(spec, "--out", tmp_path / "out")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    line = r.stderr.strip().splitlines()[-1]
    assert line.startswith(f"gesturelink: error: {spec}: "), line
    assert not (tmp_path / "out").exists()


def test_a_process_config_that_contradicts_the_spec_is_refused(tmp_path):
    r = deploy_cell(DEPLOY / "cell.toml", "--out", tmp_path, "--no-secrets")
    assert r.returncode == 0, r.stderr
    edge = tmp_path / "edge-s1.toml"
    edge.write_text(edge.read_text().replace("stall_s = 1.0", 'stall_s = 1.0\nurgent = ["DENY"]'))
    run = subprocess.run([sys.executable, "-m", "edge.cli", "run", "--config", edge, "--source", "synthetic"],
                         capture_output=True, text=True)
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.strip().splitlines()[-1] == (
        f"gesturelink: error: {tmp_path / 'cell.toml'}: publish.urgent is the cell spec's (['CROSS']); the config or "
        "a flag says ['DENY']: remove it there")
    ctrl = subprocess.run([sys.executable, "-m", "edge.cli", "controller", "--config", tmp_path / "controller.toml",
                           "--cell", "cell9"], capture_output=True, text=True)
    assert ctrl.returncode == 2 and "cell is the cell spec's ('cell1')" in ctrl.stderr


def one_machine_spec(folder: Path, router_port: int, display_port: int) -> Path:
    """The example spec with the router on this machine: the name clients use, its address, its port."""
    text = (DEPLOY / "cell.toml").read_text()
    for old, new in (('name = "cell1-router.plant.example"', 'name = "localhost"'),
                     ("alt_names = []", 'alt_names = ["127.0.0.1"]'), ("port = 7447", f"port = {router_port}"),
                     ('bind = "0.0.0.0"', 'bind = "127.0.0.1"'), ("port = 8050", f"port = {display_port}")):
        assert old in text
        text = text.replace(old, new)
    path = folder / "spec.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    return performance.write(ScriptConfig(), tmp_path_factory.mktemp("perf") / "performance.jsonl").path


def test_a_two_station_cell_runs_from_deploy_cells_output_alone(tmp_path, recording):
    router_port, display_port = free_port(), free_port()
    etc = tmp_path / "etc"
    r = deploy_cell(one_machine_spec(tmp_path, router_port, display_port), "--out", etc)
    assert r.returncode == 0, r.stderr
    spec = cellspec.read(etc / "cell.toml")
    with Children(tmp_path / "logs") as kids:
        router = kids.start("router", ["router", "-c", str(etc / "zenoh" / "router.json5")])
        wait_for_port(router_port, router, kids, 30)
        ctrl = kids.start("controller", ["controller", "--config", str(etc / "controller.toml")])
        display = kids.start("display", ["display", "--config", str(etc / "display.toml")])
        with bus.open_session(bus.ZenohConfig(config_file=etc / "zenoh" / "monitor.json5")) as monitor:
            events = Events(monitor)
            status = f"gesturelink/{spec.cell}/cobot/{spec.cobots[0]}/status"
            assert wait_until(lambda: bus.query_json(monitor, status, 1.0), 60), ctrl.last_line()
            # speed 1: the recording's TWO starts 2 s in, long after the runtime's publisher meets the controller
            for s in spec.stations:
                kids.start(f"edge-{s}", ["run", "--config", str(etc / f"edge-{s}.toml"), "--source", "replay",
                                         "--input", str(recording), "--speed", "1"], may_exit=True)
            for s in spec.stations:
                accepted = events.wait("accepted", s, timeout_s=30)
                assert accepted.reason.startswith("tool 2 selected"), accepted
            kids.check()
            page = f"http://127.0.0.1:{display_port}"
            assert wait_until(lambda: f"display: {page}" in display.log_path.read_text(), 30), display.last_line()
            config = json.loads(urllib.request.urlopen(f"{page}/api/config", timeout=5).read())
            assert config["cell"] == spec.cell and config["stations"] == list(spec.stations)
            assert config["heartbeat_silent_s"] == spec.grammar.deadman_ms / 1000

            def shown() -> dict:
                return json.loads(urllib.request.urlopen(f"{page}/api/state", timeout=5).read())["stations"]

            assert wait_until(lambda: all((shown().get(s) or {}).get("gesture") for s in spec.stations), 20), shown()
        kids.check()
    assert "DEADMAN TOO SHORT" not in (tmp_path / "logs" / "controller.log").read_text()


def test_the_controller_says_loudly_when_the_heartbeats_it_receives_make_its_deadman_too_short(tmp_path):
    """The deadman (100 ms here, in a controller config written without a spec) against the period each heartbeat
    promises (50 ms): 2 periods, so one late heartbeat would hold the arm. Said in the log and the status."""
    config = tmp_path / "controller.toml"
    config.write_text("[controller]\ncell = \"cell1\"\n[controller.grammar]\ndeadman_ms = 100.0\n")
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    with Children(tmp_path / "logs") as kids:
        router = kids.start("router", ["router", "--listen", ep])
        wait_for_port(port, router, kids, 30)
        ctrl = kids.start("controller", ["controller", "--config", str(config), "-m", "client", "-e", ep])
        with bus.open_session(bus.ZenohConfig(mode="client", connect=[ep])) as session:
            status = "gesturelink/cell1/cobot/arm1/status"
            assert wait_until(lambda: bus.query_json(session, status, 1.0), 60), ctrl.last_line()
            beat = wire.Heartbeat(seq=0, cell="cell1", station="s1", period_ms=50.0, sensor="ok",
                                  time_us=time.time_ns() // 1000, frame_rate_hz=120.0, subscribers=True)
            pub = session.declare_publisher(wire.station_key("cell1", "s1", "heartbeat"), encoding=bus.JSON)
            assert wait_until(lambda: pub.matching_status.matching, 20)
            pub.put(beat.to_bytes())

            def warned() -> list[str]:
                replies = bus.query_json(session, status, 1.0)
                return [w for w in (replies[0]["warnings"] if replies else []) if "deadman too short" in w]

            assert wait_until(warned, 20), bus.query_json(session, status, 1.0)
            assert "only 2.0 heartbeat periods of 50 ms" in warned()[0]
        kids.check()
    assert "DEADMAN TOO SHORT for station s1's runtime (heartbeat every 50 ms)" in ctrl.log_path.read_text()
