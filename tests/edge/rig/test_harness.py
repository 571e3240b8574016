"""The rig's one local cell: every spec is a command line the real CLI takes, and the recorder hands on what the
bus carries (a real router process, real Zenoh sessions on loopback)."""

from __future__ import annotations

import time

from edge import bus
from edge.cli import command
from edge.config import load
from edge.controller.config import ControllerConfig
from edge.rig.harness import ControllerSpec, DisplaySpec, LocalCell, OperatorSpec, RuntimeSpec

EP = "tcp/127.0.0.1:7447"


def _parses(argv: list[str]) -> None:
    """Click's own parsing of `gesturelink ARGV` (raises on an unknown flag or a bad value); nothing runs."""
    top = command()
    ctx = top.make_context("gesturelink", [argv[0]])
    sub = top.get_command(ctx, argv[0])
    assert sub is not None, argv[0]
    sub.make_context(argv[0], argv[1:], parent=ctx)


def test_every_spec_is_a_command_line_the_cli_takes(tmp_path):
    model = tmp_path / "m.onnx"
    specs = [
        ControllerSpec(action_log=tmp_path / "a.jsonl", record=tmp_path / "c.gif", gif_every_n_steps=4,
                       state_period_s=0.02),
        ControllerSpec(),
        RuntimeSpec(input=tmp_path / "r.jsonl", model=model, wait_for_subscriber_s=10, hand_stream=True,
                    scores=True, json_out=tmp_path / "run.json", may_exit=True),
        RuntimeSpec(source="synthetic", seed=3, speed=1.0),
        DisplaySpec(bind="127.0.0.1:8080", model=model),
    ]
    for spec in specs:
        argv = spec.argv(EP, tmp_path, 60.0)
        _parses(argv)
        assert argv[argv.index("--connect") + 1] == EP and "--mode" in argv, argv
    # the controller's TOML, where it writes one, is a controller config
    argv = specs[0].argv(EP, tmp_path, 60.0)
    cfg = load(ControllerConfig, argv[argv.index("--config") + 1], section="controller")
    assert cfg.state_period_s == 0.02
    assert OperatorSpec(job=tmp_path / "job.json").argv(EP, tmp_path, 60.0) == [str(tmp_path / "job.json")]


def test_the_recorder_hands_on_each_sample_stamped_and_the_stations_alive(tmp_path):
    got: list[tuple[str, bytes, int]] = []
    alive: list[tuple[str, bool]] = []
    with LocalCell(tmp_path, cell="c1", cap_s=60) as cell:
        cell.recorder.listen(lambda *s: got.append(s), lambda station, up, _: alive.append((station, up)))
        with bus.open_session(cell.zenoh()) as other:
            token = other.liveliness().declare_token("gesturelink/c1/s7/alive")
            pub = other.declare_publisher("gesturelink/c1/s7/gesture")
            cell.wait(lambda: "s7" in cell.recorder.alive, cell.router, 10)
            sent_us = time.time_ns() // 1000
            for i in range(3):
                pub.put(b'{"n": %d}' % i)
            other.declare_publisher("elsewhere/c1/x").put(b"not the cell's")
            cell.wait(lambda: len(got) >= 3, cell.router, 10)
            token.undeclare()
            cell.wait(lambda: "s7" not in cell.recorder.alive, cell.router, 10)
        assert [(k, p) for k, p, _ in got] == [("gesturelink/c1/s7/gesture", b'{"n": %d}' % i) for i in range(3)]
        assert all(sent_us <= t <= time.time_ns() // 1000 for _, _, t in got)
        assert cell.recorder.last("gesturelink/c1/s7/gesture") == b'{"n": 2}' and cell.recorder.drops == 0
        assert alive == [("s7", True), ("s7", False)]
    assert cell.stopped()["router"].startswith("stopped by SIGINT")
