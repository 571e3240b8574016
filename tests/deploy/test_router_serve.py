"""`gesturelink router -c FILE` serves the file as written: a real router process with the shipped router.json5
(certificates from `gesturelink deploy certs`, endpoints on a free loopback port) listens where the file says and
nowhere else, a plain TCP client gets no Zenoh session on the TLS endpoint, --listen adds to the file's endpoints,
a TLS config is never put on plain TCP, and a plain endpoint on the network is said out loud."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

from edge.rig.processes import Children, wait_for_port
from tests.edge.netutil import free_port

from .cell import write_router as write_tcp_router
from .tls import make_pki, opens, write_client, write_router


def listening_ports(pid: int) -> set[int]:
    """TCP ports the process `pid` listens on (its socket inodes matched in /proc/net/tcp and tcp6)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    ports = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            f = line.split()
            if f[3] == "0A" and f[9] in inodes:  # 0A: LISTEN
                ports.add(int(f[1].rsplit(":", 1)[1], 16))
    return ports


def test_router_c_listens_only_where_the_shipped_tls_file_says(tmp_path):
    etc = tmp_path / "etc"
    make_pki(etc, router_names=("localhost",))
    port = free_port()
    conf = write_router(etc, f"tls/127.0.0.1:{port}")  # the shipped file, its /etc paths and endpoint moved here
    with Children(tmp_path / "logs") as kids:
        router = kids.start("router", ["router", "-c", str(conf)])
        wait_for_port(port, router, kids, 30)
        assert listening_ports(router.proc.pid) == {port}  # not the old default tcp/127.0.0.1:7447
        assert opens(write_client(etc, f"tls/localhost:{port}", "monitor"))
        plain = tmp_path / "plain.json5"
        plain.write_text(json.dumps({"mode": "client", "connect": {"endpoints": [f"tcp/127.0.0.1:{port}"],
                                                                    "timeout_ms": 2000},
                                     "scouting": {"multicast": {"enabled": False}}}))
        assert not opens(plain)  # a plain TCP connection to the TLS endpoint completes no Zenoh session
        kids.check()
    assert "tls/127.0.0.1" in router.log_path.read_text()


def test_listen_flags_add_to_the_file_s_endpoints(tmp_path):
    first, second = free_port(), free_port()
    conf = write_tcp_router(tmp_path, f"tcp/127.0.0.1:{first}")
    with Children(tmp_path / "logs") as kids:
        router = kids.start("router", ["router", "-c", str(conf), "--listen", f"tcp/127.0.0.1:{second}"])
        wait_for_port(first, router, kids, 30)
        wait_for_port(second, router, kids, 30)
        assert listening_ports(router.proc.pid) == {first, second}


def _router(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "edge.cli", "router", "--duration", "0.5", *args],
                          capture_output=True, text=True, timeout=60)


def test_a_tls_config_is_never_served_on_plain_tcp(tmp_path):
    etc = tmp_path / "etc"
    make_pki(etc, router_names=("localhost",))
    conf = write_router(etc, f"tls/127.0.0.1:{free_port()}")
    proc = _router("-c", str(conf), "--listen", f"tcp/127.0.0.1:{free_port()}")
    assert proc.returncode == 2, proc.stderr
    [line] = [ln for ln in proc.stderr.splitlines() if "error" in ln]
    assert "plain TCP" in line and str(conf) in line and "Traceback" not in proc.stderr


def test_a_router_with_no_secure_endpoint_on_the_network_says_so(tmp_path):
    proc = _router("--listen", f"tcp/0.0.0.0:{free_port()}")
    assert proc.returncode == 0, proc.stderr
    assert re.search(r" W \S+: router: NO TLS endpoint, and tcp/0.0.0.0", proc.stderr), proc.stderr
    quiet = _router("--listen", f"tcp/127.0.0.1:{free_port()}")  # loopback: a demo or a test, nothing to say
    assert quiet.returncode == 0 and "NO TLS" not in quiet.stderr
