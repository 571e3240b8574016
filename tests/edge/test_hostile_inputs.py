"""Property tests (hypothesis) for the other decoders: TOML configs (runtime, controller, demo), wire messages, the
model contract in a model's metadata, the time rule (pacing and resampling of any timestamps), and `gesturelink score`
end to end. Each input is either accepted with every number finite and in range, or refused with one line (exit 2 on
the command line); never a traceback, never a hang (pytest-timeout bounds each test)."""

from __future__ import annotations

import json
import sys
import typing
from pathlib import Path

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st
from pydantic import BaseModel

from edge import config as config_mod
from edge import model as model_mod
from edge import vocabulary, wire
from edge.controller.config import ControllerConfig
from edge.rig.demo.config import DemoConfig
from edge.errors import GesturelinkError, InputError
from edge.runtime.base import Pacer, Sample
from edge.runtime.config import RuntimeConfig, load_config
from edge.runtime.resample import Frame, Reset, ResampleConfig, Resampler
from tests.edge.hostile import CLI, HOSTILE_JSON_NUMBERS, READER, all_finite, corrupt, json_values, one_line
from tests.edge.test_hostile_files import annotation_files, delays_files

pytestmark = pytest.mark.timeout(300)


# ---- TOML configs --------------------------------------------------------------------------------------------------


def _paths(cls: type[BaseModel], prefix: str = "") -> list[str]:
    """Every dotted field path of a config model, through nested models and unions of models (the source)."""
    out = []
    for name, f in cls.model_fields.items():
        kids = [a for a in _flatten(f.annotation) if isinstance(a, type) and issubclass(a, BaseModel)]
        out += [p for k in kids for p in _paths(k, f"{prefix}{name}.")] if kids else [f"{prefix}{name}"]
    return sorted(set(out))


def _flatten(t) -> list:
    args = typing.get_args(t)
    return [x for a in args for x in _flatten(a)] if args else [t]


TOML_VALUES = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "+inf", "1e400", "1e39", "0", "-1", "0.0", "1", "2", "600", "1e-9",
                     "9" * 25, "true", "false", '""', '"x"', '"12"', '"s1"', '"tcp/127.0.0.1:7447"', "[]", "[1, 2]",
                     "[nan, 1.0]", '["a"]', "{}", '{ x = 1 }', '"cobot"', '"replay"', '"synthetic"', '"leap"']),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.integers(-10**20, 10**20).map(str),
)


def toml_docs(cls: type[BaseModel], base: dict[str, str], table: str | None):
    paths = _paths(cls) + ["bogus", "source.bogus"]

    @st.composite
    def doc(draw) -> bytes:
        values = dict(base)
        for _ in range(draw(st.sampled_from([0, 0, 1, 1, 1, 2, 3]))):
            values[draw(st.sampled_from(paths))] = draw(TOML_VALUES)
        lines = ([f"[{table}]"] if table else []) + [f"{k} = {v}" for k, v in values.items()]
        return corrupt(("\n".join(lines) + "\n").encode(), draw)

    return doc()


def _check_config(path: Path, load) -> None:
    try:
        cfg = load(path)
    except InputError as e:
        event("refused")
        one_line(e, path)
        return
    event("accepted")
    assert all_finite(cfg.model_dump())


RUNTIME_BASE = {"cell": '"c1"', "station": '"s1"', "source.type": '"replay"', "source.input": '"x.txt"'}


@READER
@given(data=toml_docs(RuntimeConfig, RUNTIME_BASE, "runtime"))
def test_runtime_toml(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("toml") / "edge.toml"
    path.write_bytes(data)
    _check_config(path, lambda p: load_config(p, {}))


@READER
@given(data=toml_docs(ControllerConfig, {}, "controller"))
def test_controller_toml(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("toml") / "controller.toml"
    path.write_bytes(data)
    _check_config(path, lambda p: config_mod.load(ControllerConfig, p, section="controller"))


@READER
@given(data=toml_docs(DemoConfig, {}, None))
def test_demo_toml(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("toml") / "demo.toml"
    path.write_bytes(data)
    _check_config(path, lambda p: config_mod.load(DemoConfig, p))


def test_a_non_utf8_config_is_one_line_with_its_line(tmp_path):
    (tmp_path / "c.toml").write_bytes(b'[runtime]\ncell = "c\xff1"\n')
    with pytest.raises(InputError, match=r"c\.toml:2: config is not UTF-8 text \(byte 0xff at column 10\)"):
        load_config(tmp_path / "c.toml", {})


# ---- wire messages -------------------------------------------------------------------------------------------------

SHA = "ab" * 32
BASE_MESSAGES: dict[type[wire.Message], dict] = {
    wire.GestureEvent: dict(seq=3, cell="c1", station="s1", label="TWO", category="static", score=0.97, threshold=0.8,
                            onset_frame=100, onset_time_us=2_000_000, detection_frame=130,
                            detection_time_us=2_600_000, published_time_us=1_700_000_000_000_000,
                            model_id="gesture", model_sha256=SHA),
    wire.WindowScores: dict(cell="c1", station="s1", window=4, end_frame=40, end_time_us=800_000,
                            probabilities=[1 / 18] * 18),
    wire.CobotCommand: dict(seq=1, cell="c1", cobot="arm1", action="fetch", tool=2, station="s1", origin="keyboard",
                            issued_time_us=1),
    wire.CobotState: dict(cell="c1", cobot="arm1", mode="idle", tool_at={"1": "slot"}, joints_rad=[0.0] * 7,
                          time_us=1),
    wire.CobotEvent: dict(cell="c1", cobot="arm1", event="accepted", reason="ok", command_seq=1, cause_seq=3,
                          station="s1", time_us=1),
    wire.StatusReply: dict(component="edge", cell="c1", id="s1", uptime_s=1.5, counters={"frames": 3},
                           latency_ms={"infer": {"p50": 1.0, "p95": 2.0, "p99": 3.0}}),
}


@st.composite
def payloads(draw) -> tuple[type[wire.Message], bytes]:
    cls = draw(st.sampled_from(sorted(BASE_MESSAGES, key=lambda c: c.__name__)))
    doc = dict(BASE_MESSAGES[cls])
    for _ in range(draw(st.sampled_from([0, 0, 1, 1, 2]))):
        key = draw(st.sampled_from(sorted(doc) + ["extra", "kind", "schema_version"]))
        how = draw(st.sampled_from(["number", "json", "label", "delete"]))
        if how == "number":
            doc[key] = f"@{draw(st.sampled_from(HOSTILE_JSON_NUMBERS))}@"
        elif how == "json":
            doc[key] = draw(json_values(8))
        elif how == "label":
            doc[key] = draw(st.sampled_from(list(vocabulary.GESTURE_NAMES) + ["static", "coarse", "fine", "none"]))
        else:
            doc.pop(key, None)
    if draw(st.integers(0, 8)) == 0:
        return cls, draw(st.binary(max_size=200))
    text = json.dumps(doc).replace('"@', "").replace('@"', "").replace('\\"', '"')
    return cls, corrupt(text.encode(), draw)


@READER
@given(case=payloads())
def test_wire_messages(case):
    cls, payload = case
    key = "gesturelink/c1/s1/x"
    try:
        msg = wire.decode(cls, payload, key)
    except wire.WireError as e:
        event(f"{cls.__name__} refused")
        assert one_line(e).startswith(f"{key}: {cls.__name__}: ")
        return
    event(f"{cls.__name__} accepted")
    assert all_finite(msg.model_dump()) and wire.decode(cls, msg.to_bytes(), key) == msg
    if isinstance(msg, wire.GestureEvent):
        assert msg.category == vocabulary.category(msg.label).value and 0 <= msg.score <= 1


def test_a_gesture_event_whose_category_disagrees_with_its_label_is_refused():
    doc = BASE_MESSAGES[wire.GestureEvent] | {"category": "fine"}  # TWO is static
    with pytest.raises(wire.WireError, match=r"category 'fine' is not TWO's \(static\)"):
        wire.decode(wire.GestureEvent, json.dumps(doc), "gesturelink/c1/s1/gesture")


# ---- the model contract --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def shipped_contract():
    import onnxruntime as ort

    path = Path(model_mod.__file__).resolve().parents[1] / "models" / "gesture.int8.onnx"
    if not path.is_file():
        pytest.skip("no shipped model")
    meta = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).get_modelmeta().custom_metadata_map
    return json.loads(meta[model_mod.METADATA_KEY])


CONTRACT_KEYS = ["model_id", "window", "stride", "frame_rate_hz", "thresholds", "alpha", "decoder", "classes",
                 "joints", "normalisation", "contract_version", "input_shape", "extra"]


@READER
@given(data=st.data())
def test_model_contract_metadata(shipped_contract, data):
    doc = json.loads(json.dumps(shipped_contract))
    for _ in range(data.draw(st.sampled_from([0, 0, 1, 1, 2]))):
        key = data.draw(st.sampled_from(CONTRACT_KEYS))
        how = data.draw(st.sampled_from(["number", "json", "element", "decoder"]))
        if how == "number":
            doc[key] = f"@{data.draw(st.sampled_from(HOSTILE_JSON_NUMBERS))}@"
        elif how == "json":
            doc[key] = data.draw(json_values(8))
        elif how == "element" and isinstance(doc.get(key), list) and doc[key]:
            doc[key][data.draw(st.integers(0, len(doc[key]) - 1))] = f"@{data.draw(st.sampled_from(HOSTILE_JSON_NUMBERS))}@"
        elif how == "decoder" and isinstance(doc.get("decoder"), dict):
            field = data.draw(st.sampled_from(["smoothing", "open_windows", "threshold_scale", "close_windows"]))
            doc["decoder"][field] = data.draw(st.one_of(st.sampled_from([0, -1, 10**9, {"static": 0}, {"x": 1}]),
                                                        json_values(4)))
    text = json.dumps(doc).replace('"@', "").replace('@"', "").replace('\\"', '"')
    try:
        contract = model_mod.parse_contract("m.onnx", {model_mod.METADATA_KEY: text})
    except InputError as e:
        event("refused")
        assert one_line(e).startswith("m.onnx: ")
        return
    event("accepted")
    assert all_finite(contract.model_dump()) and 1 <= contract.window <= model_mod.MAX_WINDOW
    assert 0 < contract.frame_rate_hz <= 1000 and all(0 <= t <= 1 for t in contract.thresholds)
    assert all(1 <= n <= 20 for n in contract.decoder.open_windows.values()) and len(contract.model_id) <= 128


# ---- the time rule: any timestamps, paced and resampled ------------------------------------------------------------

STEPS = st.sampled_from([20_000, 20_000, 20_000, 8_333, 0, -5_000, -10**9, 10**15, 149_000, 151_000])


@READER
@given(steps=st.lists(STEPS, max_size=30), speed=st.sampled_from([0.0, 0.5, 1.0, 2.0]))
def test_pacing_never_waits_out_a_step_past_the_limit(steps, speed):
    now = [100.0]
    slept: list[float] = []

    def sleep(s):
        slept.append(s)
        now[0] += s

    pacer = Pacer(speed, 0.150, clock=lambda: now[0], sleep=sleep)
    t = 10**12
    for step in [0] + steps:
        t = max(0, t + step)
        pacer.wait(t)
    bound = sum(min(abs(s), 150_000) for s in steps) / 1e6 / speed if speed else 0.0
    assert all(s > 0 for s in slept) and sum(slept) <= bound + 1e-6


@READER
@given(steps=st.lists(STEPS, max_size=40), hands=st.lists(st.booleans(), max_size=40))
def test_resampling_any_timestamps_keeps_indices_increasing_and_counts_every_case(steps, hands):
    r = Resampler(50.0, ResampleConfig(max_gap_ms=150))
    frame = np.zeros((20, 7), np.float32)
    t, indices, resets = 10**12, [], 0
    for i, step in enumerate([0] + steps):
        t = max(0, t + step)
        hand = hands[i] if i < len(hands) else True
        for item in r.push(Sample(t, frame if hand else None, 0.0)):
            if isinstance(item, Frame):
                indices.append(item.index)
            else:
                assert isinstance(item, Reset) and item.reason in ("gap", "hand lost", "clock reset")
                resets += 1
    assert indices == sorted(set(indices))  # increasing, never a frame twice
    assert r.counts["gaps"] + r.counts["clock_resets"] <= resets and r.dropped == r.counts["repeats"] + r.counts[
        "out_of_order"]


# ---- `gesturelink score`, end to end -------------------------------------------------------------------------------


def _cli(argv, capsys, monkeypatch) -> tuple[int, str]:
    from edge import cli

    capsys.readouterr()
    monkeypatch.setattr(sys, "argv", ["gesturelink", *map(str, argv)])
    try:
        cli.main()
        code = 0
    except SystemExit as e:
        code = int(e.code or 0)
    return code, capsys.readouterr().err


@CLI
@given(sub=annotation_files(), ann=annotation_files(), delays=delays_files())
def test_score_on_hostile_files_exits_0_or_2_with_one_line(tmp_path_factory, capsys, monkeypatch, sub, ann, delays):
    d = tmp_path_factory.mktemp("score")
    for name, data in (("sub.txt", sub), ("ann.txt", ann), ("d.json", delays)):
        (d / name).write_bytes(data)
    code, err = _cli(["score", d / "sub.txt", d / "ann.txt", "--delays", d / "d.json", "--only-submitted"], capsys,
                     monkeypatch)
    event(f"exit {code}")
    errors = [ln for ln in err.splitlines() if "gesturelink: error:" in ln]
    assert code in (0, 2) and "Traceback" not in err
    assert (code == 2) == (len(errors) == 1) and len(errors) <= 1


def test_gesturelink_errors_are_exit_2(tmp_path):
    assert GesturelinkError.exit_code == 2 and issubclass(InputError, GesturelinkError)
