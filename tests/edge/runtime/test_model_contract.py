"""A model whose graph disagrees with its own contract is refused at load, before anything is declared on the bus:
a wrong window, an extra output, a wrong class count. The real CLI says so in one line and exits 2."""

from __future__ import annotations

import json
import logging
import shutil
import subprocess
import sys
import threading

import numpy as np
import pytest

from edge import cpu
from edge.errors import InputError
from edge.model import METADATA_KEY, SHIPPED_MODELS, ModelCheckError, OnnxModel, file_sha256, load_model
from tests.edge.netutil import endpoint

onnx = pytest.importorskip("onnx", reason="the onnx package (train extra) edits the test models")
import onnx.numpy_helper  # noqa: E402
from onnx import TensorProto, helper  # noqa: E402


def _edit(src, dst, contract=None, extra_output=False):
    model = onnx.load(str(src))
    if contract is not None:
        meta = next(p for p in model.metadata_props if p.key == METADATA_KEY)
        meta.value = json.dumps(contract(json.loads(meta.value)))
    if extra_output:
        model.graph.node.append(helper.make_node("Identity", ["logits"], ["logits_too"]))
        model.graph.output.append(helper.make_tensor_value_info("logits_too", TensorProto.FLOAT, ["batch", 18]))
    onnx.save(model, str(dst))
    return dst


def _window(c):
    return {**c, "window": c["window"] + 5}


def _output(c):
    return {**c, "output_name": "scores"}


@pytest.mark.parametrize("edit, message", [
    (dict(contract=_window), "graph input 'windows' has shape ['batch', 10, 20, 9], the contract says "
                             "['batch', 15, 20, 9]"),
    (dict(contract=_output), "graph outputs ['probabilities'] do not match the contract's ['scores']"),
    (dict(extra_output=True), "graph outputs ['probabilities', 'logits_too'] do not match the contract's "
                              "['probabilities']"),
])
def test_a_graph_that_disagrees_with_its_contract_is_refused_at_load(tiny_model, tmp_path, edit, message):
    bad = _edit(tiny_model, tmp_path / "bad.onnx", **edit)
    with pytest.raises(InputError) as err:
        OnnxModel(bad)
    assert str(err.value).startswith(f"{bad}: ") and message in str(err.value)


def test_run_refuses_the_model_before_declaring_anything(tiny_model, tmp_path):
    bad = _edit(tiny_model, tmp_path / "bad.onnx", contract=_window)
    proc = subprocess.run([sys.executable, "-m", "edge.cli", "run", "--source", "synthetic", "--cell", "c1",
                           "--station", "s1", "--model", str(bad), "--listen", endpoint()],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1].startswith(f"gesturelink: error: {bad}: metadata input_shape: graph input 'windows'")
    assert "Declaring" not in proc.stderr and "Traceback" not in proc.stderr


# ---- the model check at load: each shipped file's probe run on this CPU ------------------------------------------

SHIPPED_INT8 = SHIPPED_MODELS / "gesture.int8.onnx"


def _tamper_probe(src, dst):
    """The shipped int8 file with one of its probe's fp32 probabilities moved by 0.5."""
    def edit(c):
        c["probe"]["probabilities"][1][0] = round(abs(c["probe"]["probabilities"][1][0] - 0.5), 6)
        return c
    return _edit(src, dst, contract=edit)


def _tamper_weights(src, dst):
    """The shipped int8 file with the weights of its last quantized MatMul (the class head) mirrored: u8 w -> 255 - w
    (s8: -w), the same type and range, another matrix."""
    model = onnx.load(str(src))
    head = [n for n in model.graph.node if n.op_type == "MatMulInteger"][-1]
    w = next(t for t in model.graph.initializer if t.name == head.input[1])
    a = onnx.numpy_helper.to_array(w)
    mirrored = 255 - a if a.dtype == np.uint8 else (-a.astype(np.int16)).clip(-127, 127).astype(np.int8)
    w.CopyFrom(onnx.numpy_helper.from_array(mirrored.astype(a.dtype), w.name))
    onnx.save(model, str(dst))
    return dst


@pytest.mark.parametrize("tamper", [_tamper_probe, _tamper_weights], ids=["probe", "weights"])
def test_a_model_that_fails_its_probe_is_refused_in_one_line(tmp_path, tamper):
    bad = tamper(SHIPPED_INT8, tmp_path / "gesture.int8.onnx")  # no fp32 file beside it: nothing to fall back to
    with pytest.raises(ModelCheckError) as err:
        load_model(bad)
    line = str(err.value)
    assert "\n" not in line and line.startswith(f"{bad}: model check FAILED on this CPU (")
    assert cpu.read_features().describe() in line and "refusing the model" in line
    assert err.value.check.max_diff > 0.05 and err.value.check.verdict == "fail"
    # the runtime refuses it before declaring anything; `gesturelink model check` says FAIL and exits 1
    proc = subprocess.run([sys.executable, "-m", "edge.cli", "run", "--source", "synthetic", "--cell", "c1",
                           "--station", "s1", "--model", str(bad), "--listen", endpoint()],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stderr.strip().splitlines()[-1] == f"gesturelink: error: {line}"
    assert "Declaring" not in proc.stderr and "Traceback" not in proc.stderr
    check = subprocess.run([sys.executable, "-m", "edge.cli", "model", "check", str(bad), "--json", "-q"],
                           capture_output=True, text=True, timeout=60)
    assert check.returncode == 1 and json.loads(check.stdout)["verdict"] == "fail"


def test_an_int8_file_that_fails_its_probe_falls_back_to_the_fp32_beside_it_and_says_so(tmp_path, caplog):
    from edge import bus, wire
    from edge.runtime.config import load_config
    from edge.runtime.loop import run
    from tests.edge.netutil import listening, wait_until

    bad = _tamper_probe(SHIPPED_INT8, tmp_path / "gesture.int8.onnx")
    shutil.copy(SHIPPED_MODELS / "gesture.onnx", tmp_path / "gesture.onnx")
    ep = endpoint()
    cfg = load_config(None, {"cell": "c1", "station": "s1", "model": str(bad), "source.type": "synthetic",
                             "zenoh.listen": [ep]})
    stop, results = threading.Event(), []
    caplog.set_level(logging.INFO, logger="edge.model")
    worker = threading.Thread(target=lambda: results.append(run(cfg, stop)))
    worker.start()
    try:
        assert wait_until(lambda: listening(ep), 20), "the runtime never listened"
        beats = []
        with bus.open_session(bus.ZenohConfig(connect=[ep])) as other:
            other.declare_subscriber(wire.station_key("c1", "s1", "heartbeat"),
                                     lambda s: beats.append(wire.decode(wire.Heartbeat, s.payload.to_bytes())))
            assert wait_until(lambda: beats, 10)
            status = bus.query_json(other, "gesturelink/c1/s1/status", 2.0)[0]
    finally:
        stop.set()
        worker.join(20)
    verdict = "fp32 fallback (gesture.int8.onnx failed its probe)"
    assert beats[-1].model_check == verdict and status["model_check"] == verdict
    assert status["model_sha256"] == file_sha256(tmp_path / "gesture.onnx") == results[0].model_sha256
    refusal = [r.getMessage() for r in caplog.records if "falling back to" in r.getMessage()]
    assert len(refusal) == 1 and refusal[0].startswith(f"{bad}: model check FAILED on this CPU (")
    assert refusal[0].endswith(f"refusing the model; falling back to {tmp_path / 'gesture.onnx'}")


@pytest.mark.parametrize("path", sorted(SHIPPED_MODELS.glob("*.onnx")), ids=lambda p: p.name)
def test_every_shipped_file_carries_a_probe_of_a_few_kb_and_passes_it_here(path):
    model = OnnxModel(path)
    assert model.check.verdict == "pass" and model.check.max_diff <= 0.05 and model.check.windows >= 2
    assert len(model.contract.probe.model_dump_json()) < 10_000  # a few kB
    check = subprocess.run([sys.executable, "-m", "edge.cli", "model", "check", str(path), "-q"],
                           capture_output=True, text=True, timeout=60)
    assert check.returncode == 0 and check.stdout.splitlines()[-1] == "verdict:     PASS", check.stdout
    assert f"{cpu.u8s8_kernel(cpu.read_features())[0]})" in check.stdout  # what this CPU would do with s8
