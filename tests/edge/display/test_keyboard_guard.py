"""The display's keyboard fallback as a web page would attack it, on real parts: a router with the shipped access
control, the display's keyboard logged in as keyboard-s1, uvicorn serving, raw HTTP from this process. Only a
same-origin JSON POST with the display's token is taken; a hold goes on the hold lane; a key the display's
credentials cannot send is refused, never answered "sent"; past the cap, a page's stream is refused."""

from __future__ import annotations

import http.client
import json
import threading
import time

import pytest

pytest.importorskip("uvicorn", reason="the display extra is not installed (pip install -e '.[display]')")

from edge import bus, wire  # noqa: E402
from edge.display.config import DisplayConfig  # noqa: E402
from edge.display.server import serve  # noqa: E402
from tests.deploy.cell import write_client, write_router  # noqa: E402
from tests.edge.netutil import endpoint, free_port, wait_until  # noqa: E402

TOKEN = "test-token-0123456789"


@pytest.fixture(scope="module")
def display(tmp_path_factory):
    """(port, the cell's traffic as a monitor sees it) with a display whose keyboard is keyboard-s1."""
    tmp = tmp_path_factory.mktemp("guard")
    ep, port = endpoint(), free_port()
    cfg = DisplayConfig(port=port, max_streams=2, zenoh=bus.ZenohConfig(config_file=write_client(tmp, ep, "monitor")),
                        keyboard={"enabled": True, "token": TOKEN,
                                  "zenoh": {"config_file": str(write_client(tmp, ep, "keyboard-s1"))}})
    seen = bus.BoundedInbox(1024)
    stop = threading.Event()
    with bus.open_session(bus.ZenohConfig(mode="router", config_file=write_router(tmp, ep))), \
            bus.open_session(bus.ZenohConfig(config_file=write_client(tmp, ep, "controller"))) as controller, \
            controller.declare_subscriber("gesturelink/cell1/*/keys", seen), \
            controller.declare_subscriber("gesturelink/cell1/*/hold", seen):
        worker = threading.Thread(target=serve, args=(cfg,), kwargs={"echo": lambda line: None, "stop": stop})
        worker.start()
        try:
            assert wait_until(lambda: _request(port, "GET", "/api/config")[0] == 200, 20), "the display never answered"
            yield port, seen
        finally:
            stop.set()
            worker.join(10)
    assert not worker.is_alive()


def _request(port: int, method: str, path: str, body: bytes | None = None, headers: dict | None = None):
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    try:
        conn.request(method, path, body=body, headers=headers or {})
        r = conn.getresponse()
        data = r.read()
        return r.status, (json.loads(data) if data and r.getheader("content-type", "").startswith("application/json")
                          else data)
    except (ConnectionError, OSError):
        return None, None
    finally:
        conn.close()


def _press(port, station, key, *, token=TOKEN, origin=None, host=None, content_type="application/json"):
    headers = {"Content-Type": content_type, "Host": host or f"127.0.0.1:{port}"}
    if token is not None:
        headers["Authorization"] = f"Bearer {token}"
    if origin is not None:
        headers["Origin"] = origin
    return _request(port, "POST", "/api/keys", json.dumps({"station": station, "key": key}).encode(), headers)


def _nothing_sent(seen, within_s=0.5) -> bool:
    time.sleep(within_s)
    return seen.drain() == []


def test_a_cross_origin_post_is_refused(display):
    port, seen = display
    status, body = _press(port, "s1", "x", origin="http://evil.example")
    assert status == 403 and "origin" in body["error"].lower() and body["sent"] is False
    assert _nothing_sent(seen)


def test_a_forged_host_is_refused(display):
    port, seen = display
    status, body = _press(port, "s1", "x", host="evil.example", origin="http://evil.example")
    assert status == 403 and "host" in body["error"].lower()
    status, body = _press(port, "s1", "x", host="evil.example")  # DNS rebinding: no Origin, the attacker's name
    assert status == 403 and "host" in body["error"].lower()
    assert _nothing_sent(seen)


def test_text_plain_is_refused(display):
    port, seen = display  # what a cross-origin form or fetch sends without a preflight
    status, body = _press(port, "s1", "x", content_type="text/plain")
    assert status == 415 and "application/json" in body["error"]
    assert _nothing_sent(seen)


@pytest.mark.parametrize("token", [None, "guess"])
def test_no_or_a_wrong_token_is_refused(display, token):
    port, seen = display
    status, body = _press(port, "s1", "x", token=token)
    assert status == 401 and "token" in body["error"]
    assert _nothing_sent(seen)


def test_a_same_origin_hold_goes_on_the_hold_lane(display):
    port, seen = display
    seen.drain()
    status, body = _press(port, "s1", "x", origin=f"http://127.0.0.1:{port}")
    assert status == 200 and body["sent"] is True, body
    assert wait_until(lambda: seen.queue.qsize() >= 1, 10)
    key, payload, _ = seen.get()
    cmd = wire.decode_hold(payload, key)
    assert key == "gesturelink/cell1/s1/hold" and (cmd.origin, cmd.action) == ("keyboard", "hold")
    status, body = _press(port, "s1", "o", host=f"localhost:{port}")  # the other name of loopback is this display
    assert status == 200 and body["sent"] is True
    assert wait_until(lambda: seen.queue.qsize() >= 1, 10)
    assert seen.get()[0] == "gesturelink/cell1/s1/keys"


def test_a_key_for_a_station_the_credentials_are_not_bound_to_is_refused(display):
    port, seen = display
    status, body = _press(port, "s2", "x")
    assert status == 403 and body["sent"] is False and "keyboard-s1" in body["error"], body
    assert _nothing_sent(seen)


def test_streams_past_the_cap_are_refused(display):
    port, _ = display
    conns = []
    try:
        for _ in range(2):  # max_streams
            c = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
            c.request("GET", "/api/stream")
            r = c.getresponse()
            assert r.status == 200 and r.readline().startswith(b"data: ")
            conns.append((c, r))
        status, body = _request(port, "GET", "/api/stream")
        assert status == 503 and "max_streams" in body["error"]
        assert _request(port, "GET", "/api/state")[0] == 200  # the page's other calls still answer
    finally:
        for c, _ in conns:
            c.close()
    # a closed page frees its place
    assert wait_until(lambda: _stream_status(port) == 200, 10)


def _stream_status(port: int) -> int | None:
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    try:
        c.request("GET", "/api/stream")
        return c.getresponse().status
    finally:
        c.close()
