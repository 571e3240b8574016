"""Loopback endpoints for tests: real Zenoh sessions on 127.0.0.1, ports picked free, multicast scouting off."""

from __future__ import annotations

import socket


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def endpoint() -> str:
    return f"tcp/127.0.0.1:{free_port()}"


def wait_until(pred, timeout: float = 5.0) -> bool:
    """Poll `pred` until it holds or `timeout` seconds pass (network tests wait on real delivery, never sleep blind)."""
    import time

    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.02)
    return False


def listening(ep: str) -> bool:
    """Whether something accepts TCP connections on `ep` ("tcp/host:port"): connect to a runtime only once it listens,
    rather than rely on Zenoh's connect retries (backing off to seconds apart on a loaded CI box)."""
    host, port = ep.removeprefix("tcp/").rsplit(":", 1)
    try:
        with socket.create_connection((host, int(port)), timeout=0.5):
            return True
    except OSError:
        return False
