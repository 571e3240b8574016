"""`gesturelink display` on real parts: a Zenoh session on loopback publishing what a station and the controller
would, the display's own read-only session, uvicorn serving the page; HTTP from this process."""

import json
import threading
import urllib.error
import urllib.request

import pytest

pytest.importorskip("uvicorn", reason="the display extra is not installed (pip install -e '.[display]')")

from edge import bus, vocabulary, wire  # noqa: E402
from edge.display.config import DisplayConfig  # noqa: E402
from edge.display.server import serve  # noqa: E402
from tests.edge.controller.messages import gesture, now_us  # noqa: E402
from tests.edge.netutil import endpoint, free_port, wait_until  # noqa: E402


@pytest.fixture
def display(request):
    """(base URL, the publishing session) with a display listening on a free port; stopped after the test."""
    ep = endpoint()
    port = free_port()
    keyboard = getattr(request, "param", False)
    cfg = DisplayConfig(port=port, zenoh=bus.ZenohConfig(connect=[ep]), keyboard={"enabled": keyboard,
                                                                                  "token": TOKEN})
    stop = threading.Event()
    with bus.open_session(bus.ZenohConfig(listen=[ep])) as session:
        worker = threading.Thread(target=serve, args=(cfg,), kwargs={"echo": lambda line: None, "stop": stop})
        worker.start()
        base = f"http://127.0.0.1:{port}"
        try:
            assert wait_until(lambda: _get(base + "/api/state") is not None, 20), "the display never answered"
            yield base, session
        finally:
            stop.set()
            worker.join(10)
    assert not worker.is_alive()


def _get(url):
    try:
        with urllib.request.urlopen(url, timeout=2) as r:
            return r.read()
    except (urllib.error.URLError, ConnectionError):
        return None


TOKEN = "display-test-token-0123"


def _post(url, body):
    req = urllib.request.Request(url, json.dumps(body).encode(), {"Content-Type": "application/json",
                                                                  "Authorization": f"Bearer {TOKEN}"})
    try:
        with urllib.request.urlopen(req, timeout=5) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def _state(base):
    return json.loads(_get(base + "/api/state"))


def test_the_page_config_and_live_state(display):
    base, session = display
    page = _get(base + "/").decode()
    assert "/static/display.js" in page and "http" not in page.replace("http-equiv", "")  # nothing from outside
    assert b"EventSource" in _get(base + "/static/display.js")
    cfg = json.loads(_get(base + "/api/config"))
    assert cfg["classes"] == list(vocabulary.CLASSES) and len(cfg["thresholds"] or [0] * 18) == 18
    assert [item["label"] for item in cfg["legend"]] == ["ONE", "TWO", "THREE", "FOUR", "GRAB", "EXPAND", "DENY",
                                                         "CROSS", "OK"]
    assert cfg["stations"] == ["s1", "s2"] and not cfg["keyboard"]
    session.put("gesturelink/cell1/s1/gesture", gesture("TWO", 0, now_us()).to_bytes())
    session.put("gesturelink/cell1/s1/hand", wire.HandFrame(cell="cell1", station="s1", seq=0, time_us=0,
                                                            positions_mm=[1.0] * 60).to_bytes())
    assert wait_until(lambda: (_state(base)["stations"]["s1"]["gesture"] or {}).get("label") == "TWO", 10)
    assert _state(base)["stations"]["s1"]["sensor"] == "hand"


def test_the_stream_sends_snapshots_as_server_sent_events(display):
    base, _ = display
    with urllib.request.urlopen(base + "/api/stream", timeout=5) as r:
        assert r.headers["Content-Type"].startswith("text/event-stream")
        line = r.readline().decode()
    assert line.startswith("data: ") and json.loads(line[6:])["cell"] == "cell1"


def test_keys_are_refused_while_the_keyboard_fallback_is_off(display):
    base, _ = display
    status, body = _post(base + "/api/keys", {"station": "s1", "key": "2"})
    assert status == 403 and "off" in body["error"]


@pytest.mark.parametrize("display", [True], indirect=True)
def test_the_keyboard_fallback_publishes_on_the_keys_topic_only(display):
    base, session = display
    keys, command = bus.BoundedInbox(), bus.BoundedInbox()
    with session.declare_subscriber("gesturelink/cell1/*/keys", keys), \
            session.declare_subscriber("gesturelink/cell1/cobot/**", command):
        assert _post(base + "/api/keys", {"station": "s1", "key": "2"})[1]["sent"] is False  # a digit only selects
        status, body = _post(base + "/api/keys", {"station": "s1", "key": "g"})
        assert status == 200 and body["sent"] and body["line"].startswith("sent fetch tool 2 -> s1")
        assert wait_until(lambda: keys.queue.qsize() == 1, 10)
        key, payload, _ = keys.get()
        cmd = wire.decode(wire.CobotCommand, payload, key)
        assert key == "gesturelink/cell1/s1/keys" and (cmd.origin, cmd.action, cmd.tool) == ("keyboard", "fetch", 2)
        assert _post(base + "/api/keys", {"station": "s9", "key": "g"})[0] == 400  # not a station of this cell
        assert command.queue.qsize() == 0  # the page never speaks on the cobot's keys
