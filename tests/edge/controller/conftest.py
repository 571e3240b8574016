"""Fixtures for the controller tests: a controller serving over real Zenoh on loopback, and a peer facing it."""

import json
import socket
import threading
import time

import pytest

from edge import bus, wire
from edge.controller.config import ControllerConfig
from edge.controller.service import ControllerService

from .messages import CELL, COBOT, MOCK_ROBOT


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def endpoint():
    return f"tcp/127.0.0.1:{free_port()}"


@pytest.fixture
def service(endpoint, tmp_path):
    """The controller serving in its own thread, on the mock robot (what is tested here is the controller, not the
    arm: tests/deploy and tests/edge/cell drive the sim), stopped and joined after."""
    cfg = ControllerConfig(cell=CELL, cobot=COBOT, robot=MOCK_ROBOT,
                           zenoh=bus.ZenohConfig(listen=[endpoint]))
    stop, ready, result = threading.Event(), threading.Event(), {}

    def main():
        with ControllerService(cfg, action_log=tmp_path / "actions.jsonl") as svc:
            ready.set()
            result.update(svc.run(stop=stop))

    thread = threading.Thread(target=main, name="controller")
    thread.start()
    assert ready.wait(20), "controller did not come up"
    yield result
    stop.set()
    thread.join(20)
    assert not thread.is_alive()


class Station:
    """The far side: a peer that publishes inputs and collects what the controller publishes."""

    def __init__(self, session):
        self.session, self.received, self.lock = session, [], threading.Lock()
        self.states = 0
        # one subscription for the cobot's command, event and state: once a state (10 Hz) arrives, the controller
        # knows this subscription, so no command or event it publishes from then on can miss us
        self.subscriber = session.declare_subscriber(f"gesturelink/{CELL}/cobot/{COBOT}/*", self._collect)
        deadline = time.monotonic() + 20
        while not self.states:
            assert time.monotonic() < deadline, "the controller's state never reached the test"
            time.sleep(0.01)

    def _collect(self, sample):
        msg = json.loads(sample.payload.to_bytes())
        with self.lock:
            if msg.get("kind") == "state":
                self.states += 1
            else:
                self.received.append(msg)

    def publisher(self, key):
        pub = self.session.declare_publisher(key)
        deadline = time.monotonic() + 10
        while not pub.matching_status.matching:  # wait until the controller's subscription has reached us
            assert time.monotonic() < deadline, f"no subscriber on {key}"
            time.sleep(0.01)
        return pub

    def wait_for(self, pred, timeout=10.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                hits = [m for m in self.received if pred(m)]
            if hits:
                return hits[0]
            time.sleep(0.01)
        raise AssertionError(f"nothing matching after {timeout} s; got {self.received}")


@pytest.fixture
def station(endpoint, service):
    with bus.open_session(bus.ZenohConfig(connect=[endpoint])) as session:
        yield Station(session)
