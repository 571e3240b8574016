import json
import time

import pytest
import zenoh

from edge import bus, wire
from edge.errors import GesturelinkError
from tests.edge.netutil import endpoint, wait_until


def _pair():
    ep = endpoint()
    a = bus.open_session(bus.ZenohConfig(listen=[ep]))
    b = bus.open_session(bus.ZenohConfig(connect=[ep]))
    return a, b



def test_two_peers_on_loopback_exchange_through_a_bounded_inbox():
    a, b = _pair()
    with a, b:
        inbox = bus.BoundedInbox(maxsize=4)
        sub = b.declare_subscriber("gesturelink/c1/*/gesture", inbox)
        pub = a.declare_publisher("gesturelink/c1/s1/gesture")
        time.sleep(0.3)  # let the declarations propagate
        for i in range(10):
            pub.put(json.dumps({"i": i}))
        assert wait_until(lambda: inbox.queue.full())
        time.sleep(0.2)
        got = inbox.drain()
        assert len(got) == 4 and inbox.drops == 6  # full queue: drops counted, the transport never blocks
        assert got[0][0] == "gesturelink/c1/s1/gesture" and json.loads(got[0][1]) == {"i": 0}
        sub.undeclare()
        pub.undeclare()


def test_queryable_answers_json():
    a, b = _pair()
    with a, b:
        key = wire.station_key("c1", "s1", "status")

        def answer(query):
            reply = wire.StatusReply(component="edge", cell="c1", id="s1", uptime_s=1.0)
            query.reply(key, reply.to_bytes())

        q = a.declare_queryable(key, answer)
        time.sleep(0.3)
        replies = bus.query_json(b, key)
        assert replies and replies[0]["component"] == "edge"
        q.undeclare()


def test_bad_config_file_is_one_line(tmp_path):
    (tmp_path / "z.json5").write_text("{ not: json5 ")
    with pytest.raises(GesturelinkError, match="z.json5: not a usable Zenoh config"):
        bus.zenoh_config(bus.ZenohConfig(config_file=tmp_path / "z.json5"))


def test_config_flags_reach_zenoh():
    conf = bus.zenoh_config(bus.ZenohConfig(mode="client", connect=["tcp/127.0.0.1:1"]))
    assert json.loads(conf.get_json("mode")) == "client"
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    assert isinstance(conf, zenoh.Config)


def test_a_config_files_mode_stands_unless_given_explicitly(tmp_path):
    (tmp_path / "z.json5").write_text('{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:1"] } }')
    conf = bus.zenoh_config(bus.ZenohConfig(config_file=tmp_path / "z.json5"))
    assert json.loads(conf.get_json("mode")) == "client"
    conf = bus.zenoh_config(bus.ZenohConfig(config_file=tmp_path / "z.json5", mode="peer"))
    assert json.loads(conf.get_json("mode")) == "peer"


def test_two_clients_talk_through_a_router_in_this_process():
    import threading

    ep = endpoint()
    stop = threading.Event()
    t = threading.Thread(target=bus.serve_router, args=(bus.ZenohConfig(listen=[ep]), stop), daemon=True)
    t.start()
    time.sleep(0.5)
    try:
        with bus.open_session(bus.ZenohConfig(mode="client", connect=[ep])) as a, \
             bus.open_session(bus.ZenohConfig(mode="client", connect=[ep])) as b:
            inbox = bus.BoundedInbox()
            b.declare_subscriber("gesturelink/**", inbox)
            time.sleep(0.3)
            a.put("gesturelink/c1/s1/gesture", b"x")
            item = inbox.get(timeout=3)
            assert item is not None and item[1] == b"x"
    finally:
        stop.set()
        t.join(5)
    assert not t.is_alive()
