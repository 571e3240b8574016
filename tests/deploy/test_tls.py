"""Mutual TLS as shipped: a real router process with deploy/zenoh/router.json5's TLS settings (mTLS on, name checks
on) and certificates from `gesturelink deploy certs`, the real runtime and controller through it; and the refusals
that make it worth having (no client certificate, a foreign CA, a name the router's certificate does not carry)."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from edge import bus, certs
from edge.rig.demo import performance
from edge.rig.demo.config import ScriptConfig
from edge.rig.processes import Children, wait_for_port
from tests.edge.netutil import free_port, wait_until

from .cell import CELL, COBOT
from .tls import make_pki, opens, shipped, write_client, write_router


def test_the_shipped_settings_are_mutual_tls_with_name_checks():
    tls = shipped("router.json5", "transport")["link"]["tls"]
    assert tls["enable_mtls"] is True and tls["verify_name_on_connect"] is True
    assert all(e.startswith("tls/") for e in shipped("router.json5", "listen")["endpoints"])
    for role in ("edge-s1.json5", "keyboard-s2.json5", "controller.json5", "monitor.json5"):
        client = shipped(role, "transport")["link"]["tls"]
        assert client["enable_mtls"] is True and client["verify_name_on_connect"] is True


def test_deploy_certs_makes_what_the_configs_name(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "edge.cli", "deploy", "certs", "--cell", CELL, "--stations",
                           "s1,s2", "--router-name", "cell1-router.plant.example", "--out", str(tmp_path)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    names = {p.name for p in (tmp_path / "tls").iterdir()}
    assert {"ca.crt", "router.key", "router.crt", "edge-s1.crt", "controller.key", "monitor.crt"} <= names
    assert (tmp_path / "zenoh-users.txt").stat().st_mode & 0o077 == 0  # the password file: its owner only
    assert (tmp_path / "tls" / "router.key").stat().st_mode & 0o077 == 0
    text = subprocess.run(["openssl", "x509", "-in", str(tmp_path / "tls" / "router.crt"), "-noout", "-text"],
                          capture_output=True, text=True, check=True).stdout
    assert "DNS:cell1-router.plant.example" in text
    again = subprocess.run(proc.args, capture_output=True, text=True)
    assert again.returncode == 2 and "--force" in again.stderr  # an existing CA is never replaced silently


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    return performance.write(ScriptConfig(), tmp_path_factory.mktemp("perf") / "performance.jsonl").path


def test_runtime_and_controller_through_the_mtls_router(tmp_path, recording):
    etc = tmp_path / "etc"
    make_pki(etc)
    port = free_port()
    at = f"tls/localhost:{port}"  # the name in the router's certificate
    actions = tmp_path / "actions.jsonl"
    with Children(tmp_path / "logs") as kids:
        router = kids.start("router", ["router", "-c", str(write_router(etc, f"tls/127.0.0.1:{port}"))])
        wait_for_port(port, router, kids, 30)
        ctrl = kids.start("controller", ["controller", "--cell", CELL, "--cobot", COBOT, "-c",
                                         str(write_client(etc, at, "controller")), "--action-log", str(actions)])
        with bus.open_session(bus.ZenohConfig(config_file=write_client(etc, at, "monitor"))) as monitor:
            status = f"gesturelink/{CELL}/cobot/{COBOT}/status"
            assert wait_until(lambda: bus.query_json(monitor, status, 1.0), 60), ctrl.last_line()
            edge = kids.start("edge", ["run", "--source", "replay", "--input", str(recording), "--speed", "0",
                                       "--cell", CELL, "--station", "s1", "--wait-for-subscriber", "60",
                                       "-c", str(write_client(etc, at, "edge-s1")), "--json",
                                       str(tmp_path / "run.json")], may_exit=True)
            assert edge.proc.wait(120) == 0, edge.last_line()
            published = json.loads((tmp_path / "run.json").read_text())["counters"]["events"]
            assert published >= 2  # the operator's TWO and GRAB at least

            def gesture_inputs():
                lines = actions.read_text().splitlines() if actions.exists() else []
                return [r for r in map(json.loads, lines) if r["kind"] == "input" and r["origin"] == "gesture"]

            assert wait_until(lambda: len(gesture_inputs()) == published, 10)
        kids.check()
    assert re.search(r"tls/", router.log_path.read_text()), "the router did not say it listens on TLS"


@pytest.fixture(scope="module")
def tls_router(tmp_path_factory):
    """An in-process router with the shipped TLS settings whose certificate names localhost only."""
    etc = tmp_path_factory.mktemp("etc")
    make_pki(etc, router_names=("localhost",))
    foreign = tmp_path_factory.mktemp("foreign")
    certs.make_cell(certs.acl.RouterCell(cell=CELL, stations=["s1"]), foreign, ["localhost"])
    port = free_port()
    with bus.open_session(bus.ZenohConfig(mode="router", config_file=write_router(etc, f"tls/127.0.0.1:{port}"))):
        yield etc, foreign, port


def test_the_right_certificate_and_name_are_let_in(tls_router):
    etc, _, port = tls_router
    assert opens(write_client(etc, f"tls/localhost:{port}", "monitor"))


def test_a_client_without_a_certificate_is_refused(tls_router):
    etc, _, port = tls_router
    conf = write_client(etc, f"tls/localhost:{port}", "monitor", enable_mtls=False)
    path = etc / "no-cert.json5"
    data = json.loads(conf.read_text())
    for k in ("connect_private_key", "connect_certificate"):
        data["transport"]["link"]["tls"].pop(k)
    path.write_text(json.dumps(data))
    assert not opens(path)


def test_a_certificate_from_another_ca_is_refused(tls_router):
    etc, foreign, port = tls_router
    assert not opens(write_client(etc, f"tls/localhost:{port}", "monitor",
                                   connect_private_key=str(foreign / "tls" / "monitor.key"),
                                   connect_certificate=str(foreign / "tls" / "monitor.crt")))


def test_a_name_the_router_certificate_does_not_carry_is_refused(tls_router):
    etc, _, port = tls_router
    assert not opens(write_client(etc, f"tls/127.0.0.1:{port}", "monitor"))  # its certificate says localhost
