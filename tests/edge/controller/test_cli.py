"""The robot-side commands as a user runs them: real processes, exit codes, one-line errors, working examples."""

import json
import os
import signal
import subprocess
import sys

import pytest

from edge import bus, wire

from .conftest import Station, free_port
from .messages import CELL, T0_US, gesture, now_us


def run(*args):
    return subprocess.run([sys.executable, "-m", "edge.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=120)


def test_cell_demo_fetches_and_returns(tmp_path):
    r = run("cell", "demo", "--tool", "1", "--station", "s2", "--joint-speed", "2.0", "--tool-speed", "1.0")
    assert r.returncode == 0, r.stderr
    assert "fetch tool 1 -> s2" in r.stdout and "delivered at" in r.stdout and "returned at" in r.stdout
    assert "'1': 'slot'" in r.stdout


def test_cell_replay_prints_the_commands_and_writes_the_action_log(tmp_path):
    log = tmp_path / "g.jsonl"
    log.write_text(gesture("FOUR", 1, T0_US).model_dump_json() + "\n"
                   + gesture("GRAB", 2, T0_US + 400_000).model_dump_json() + "\n")
    (tmp_path / "c.toml").write_text("[controller.robot]\njoint_speed_limit_rad_s = 2.0\ntool_speed_limit_m_s = 1.0\n")
    r = run("cell", "replay", log, "--config", tmp_path / "c.toml", "--action-log", tmp_path / "a.jsonl")
    assert r.returncode == 0, r.stderr
    assert "command  fetch" in r.stdout and "event    delivered" in r.stdout
    assert (tmp_path / "a.jsonl").read_text().count("\n") > 5


@pytest.mark.parametrize("text, message", [
    ('[controller.grammar]\nfetch = "WAVE"\n', "c.toml: controller.grammar.fetch: Value error, unknown gesture"),
    ("[controller.robot]\njoint_speed_limit_rad_s = 5.0\n",
     "c.toml: controller.robot.joint_speed_limit_rad_s: Input should be less than or equal to 2.175"),
    ('[controller]\ncell = "a/b"\n', "c.toml: controller.cell: Value error, cell 'a/b': use 1-64 of"),
    ('[controller.robot]\ntype = "robo"\n', "c.toml: [controller.robot] type 'robo' is not one of 'sim', 'mock'"),
    ('[controller.robot]\ntype = "mock"\ngui = true\n', "c.toml: unknown key 'gui' in [controller.robot]"),
])
def test_a_bad_controller_config_is_one_line(tmp_path, text, message):
    (tmp_path / "c.toml").write_text(text)
    r = run("controller", "--config", tmp_path / "c.toml", "--duration", "1")
    assert r.returncode == 2 and message in r.stderr, r.stderr
    assert r.stderr.strip().count("\n") == 0 and "Traceback" not in r.stderr


def test_every_robot_side_command_shows_a_working_example():
    for cmd in (["controller"], ["cell", "demo"], ["cell", "replay"], ["keyboard"], ["kpi"]):
        r = run(*cmd, "--help")
        assert r.returncode == 0 and "Example: gesturelink " + " ".join(cmd) in " ".join(r.stdout.split()), cmd


def test_the_shipped_controller_config_loads():
    from pathlib import Path

    from edge.config import load
    from edge.controller.config import ControllerConfig

    cfg = load(ControllerConfig, Path(__file__).parents[3] / "deploy" / "controller.toml", section="controller")
    assert cfg.grammar.tools["TWO"] == 2 and cfg.robot.stations["s2"] == (0.05, 0.04) and cfg.zenoh.mode == "client"


def test_cell_replay_of_a_missing_file_is_one_line(tmp_path):
    r = run("cell", "replay", tmp_path / "none.jsonl")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines()[-1] == f"gesturelink: error: {tmp_path / 'none.jsonl'}: cannot read " \
                                                "input log: No such file or directory"


def _edge_only(tmp_path) -> dict[str, str]:
    """An environment without the cell extra: pybullet, pybullet_data and Pillow fail to import as on an edge box."""
    shadow = tmp_path / "edge-only"
    shadow.mkdir()
    for name in ("pybullet", "pybullet_data", "PIL"):
        (shadow / f"{name}.py").write_text(f"raise ModuleNotFoundError(\"No module named '{name}'\", name='{name}')\n")
    return {**os.environ, "PYTHONPATH": f"{shadow}:{os.environ.get('PYTHONPATH', '')}"}


def test_the_controller_runs_on_the_mock_robot_without_the_cell_extra(tmp_path):
    """`--robot mock` on an edge-only install: the real CLI, config loading (the file's sim settings set aside
    with its robot type), Zenoh and grammar; a gesture pair fetches a tool and the mock reports it done."""
    conf = tmp_path / "c.toml"
    conf.write_text("[controller.robot]\ntype = \"sim\"\njoint_speed_limit_rad_s = 2.0\n"
                    "[controller.robot.stations]\ns1 = [0.05, -0.28]\n")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = subprocess.Popen([sys.executable, "-m", "edge.cli", "controller", "--robot", "mock", "--config", conf,
                             "--listen", endpoint, "--duration", "60", "--action-log", tmp_path / "a.jsonl"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_edge_only(tmp_path))
    try:
        with bus.open_session(bus.ZenohConfig(connect=[endpoint])) as session:
            station = Station(session)
            pub = station.publisher(wire.station_key(CELL, "s1", "gesture"))
            pub.put(gesture("THREE", 1, now_us()).to_bytes())
            pub.put(gesture("GRAB", 2, now_us()).to_bytes())
            done = station.wait_for(lambda m: m.get("event") == "done", timeout=20)
            assert [m["event"] for m in station.received if m["kind"] == "event"] == [
                "accepted", "accepted", "started", "delivered", "done"]
            assert done["station"] == "s1"
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "mock robot ready: 1 s per skill, stations s1" in err
    summary = json.loads(out)
    assert summary["accepted"] == 2 and summary["gestures"] == 2


def test_a_robot_type_from_a_flag_or_the_environment_sets_the_files_other_backend_aside(tmp_path, monkeypatch):
    from pathlib import Path

    from edge.cell.config import MockRobotConfig, SimCellConfig
    from edge.controller.config import load_controller_config

    conf = tmp_path / "c.toml"
    conf.write_text("[controller.robot]\njoint_speed_limit_rad_s = 2.0\n[controller.robot.stations]\n"
                    "s1 = [0.05, -0.28]\n")
    sim = load_controller_config(conf, {}).robot
    assert isinstance(sim, SimCellConfig) and sim.joint_speed_limit_rad_s == 2.0  # no type: the sim, as before
    mock = load_controller_config(conf, {"robot.type": "mock"}).robot
    assert isinstance(mock, MockRobotConfig) and list(mock.stations) == ["s1"]  # what every robot shares, kept
    monkeypatch.setenv("GESTURELINK_CONTROLLER__ROBOT__TYPE", "mock")
    assert load_controller_config(conf, {}).robot.type == "mock"
    assert load_controller_config(conf, {"robot.type": "sim"}).robot.joint_speed_limit_rad_s == 2.0  # flag wins
    monkeypatch.delenv("GESTURELINK_CONTROLLER__ROBOT__TYPE")
    shipped = load_controller_config(Path(__file__).parents[3] / "deploy" / "controller.toml", {"robot.type": "mock"})
    assert shipped.robot.type == "mock" and shipped.robot.stations["s2"] == (0.05, 0.04)  # the cell spec's zones
