"""ONNX export with the model contract in its metadata, int8 quantization (dynamic and static), and parity checks.

The contract travels inside the file (metadata key "gesturelink"), so the runtime reads window, stride, classes,
thresholds, normalisation and decoder settings from the model itself.
"""

from __future__ import annotations

import json
import logging
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import onnx
import onnx.numpy_helper
import torch

from edge import features, skeleton, vocabulary
from edge.model import (INPUT_NAME, METADATA_KEY, OUTPUT_NAME, STREAM_INPUTS, STREAM_OUTPUTS, ModelContract,
                        OnnxModel, OrtConfig, StreamState, contract_json)
from export.model import GestureNet, Probabilities, StreamStep, count_macs
from export.strip import strip_nodes

log = logging.getLogger(__name__)
OPSET = 18  # 18-20 are safe; 23 emits the Attention op, which ORT's quantization tools break on


def git_revision() -> str:
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True).stdout.strip()
        return rev.stdout.strip() + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def make_contract(net: GestureNet, model_id: str, stride: int, alpha, thresholds, decoder, training: dict,
                  quantization: str = "fp32", kind: str = "window") -> ModelContract:
    """The contract of a window model (a whole window in) or a stream model (kind "stream": `stride` new frames
    and the cached tokens in, see export.model.StreamStep)."""
    macs = count_macs(net.cfg, stride if kind == "stream" else None)
    return ModelContract(
        kind=kind,
        token_dim=net.cfg.d_model if kind == "stream" else 0,
        model_id=model_id,
        input_shape=["batch", net.cfg.window, skeleton.NUM_JOINTS, features.CHANNELS],
        classes=list(vocabulary.CLASSES),
        joints=list(skeleton.JOINTS),
        window=net.cfg.window,
        stride=stride,
        frame_rate_hz=50.0,
        normalisation=features.describe(),
        thresholds=[float(t) for t in thresholds],
        alpha=[float(a) for a in alpha],
        decoder=decoder,
        training={"macs": macs, "architecture": json.loads(json.dumps(net.cfg.to_dict()))} | training,  # as read back
        quantization=quantization,
    )


TINY_WEIGHT = 1e-12  # below this a weight is zero (export.onnx_export.flush_tiny)


def flush_tiny(m: onnx.ModelProto, below: float = TINY_WEIGHT) -> int:
    """Set the float32 initializers smaller than `below` in magnitude to exact zero; how many there were.

    Weight decay drives a dead attention head's weights toward zero without ever reaching it: after fine-tuning,
    whole columns of four layers' QKV weights sat at 1e-27 to 1e-41, many of them subnormal, and on x86 every
    multiply by a subnormal takes a slow path (the stream step ran at 1.1 ms instead of 0.6). Below 1e-12 a weight
    is five orders of magnitude under float32's resolution for a unit-scale activation: zero changes no output."""
    flushed = 0
    for t in m.graph.initializer:
        if t.data_type != onnx.TensorProto.FLOAT:
            continue
        a = onnx.numpy_helper.to_array(t)
        tiny = (a != 0) & (np.abs(a) < below)
        if tiny.any():
            flushed += int(tiny.sum())
            t.CopyFrom(onnx.numpy_helper.from_array(np.where(tiny, np.float32(0), a).astype(np.float32), t.name))
    return flushed


def write_metadata(path: str | Path, contract: ModelContract) -> None:
    """Put the contract into the file's metadata (replacing an older one), strip the build machine's traces
    (torch's per-node stack traces and source paths: a shipped file must not say where it was built) and flush
    tiny weights to zero (`flush_tiny`)."""
    m = onnx.load(str(path))
    strip_nodes(m)
    if n := flush_tiny(m):
        log.info("%s: %d weights under %g set to zero", path, n, TINY_WEIGHT)
    keep = [p for p in m.metadata_props if p.key != METADATA_KEY]
    del m.metadata_props[:]
    m.metadata_props.extend(keep)
    m.metadata_props.add(key=METADATA_KEY, value=contract_json(contract))
    m.doc_string = f"gesturelink gesture recognizer {contract.model_id}"
    onnx.save(m, str(path))


def export_fp32(net: GestureNet, path: str | Path, contract: ModelContract) -> Path:
    """Export softmax(net) with a dynamic batch axis at opset 18 (a stream contract: one StreamStep, static
    shapes), then attach the contract."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if contract.kind == "stream":
        W, S, d = net.cfg.window, contract.stride, net.cfg.d_model
        example = (torch.zeros(1, S, skeleton.NUM_JOINTS, features.CHANNELS), torch.zeros(1, W, d),
                   torch.zeros(1, W, 3))
        torch.onnx.export(StreamStep(net).eval(), example, str(path), input_names=list(STREAM_INPUTS),
                          output_names=list(STREAM_OUTPUTS), opset_version=OPSET, dynamo=True, external_data=False)
        write_metadata(path, contract)
        return path
    wrapped = Probabilities(net).eval()
    example = torch.zeros(2, net.cfg.window, skeleton.NUM_JOINTS, features.CHANNELS)
    batch = torch.export.Dim("batch", min=1, max=4096)
    torch.onnx.export(
        wrapped, (example,), str(path), input_names=[INPUT_NAME], output_names=[OUTPUT_NAME],
        opset_version=OPSET, dynamo=True, dynamic_shapes={"x": {0: batch}}, external_data=False,
    )
    write_metadata(path, contract)
    return path


INT8_RECIPE = "int8-dynamic-matmul-u8u8-per-channel-gcn-fp32"
# a stream model reports its events to the frame, so its token projection and head stay fp32 too (see quantize_dynamic)
INT8_RECIPE_STREAM = "int8-dynamic-matmul-u8u8-per-channel-gcn-token-head-fp32"


def int8_recipe(kind: str) -> str:
    return INT8_RECIPE_STREAM if kind == "stream" else INT8_RECIPE


def graph_convolution_matmuls(m: onnx.ModelProto) -> list[str]:
    """The weight MatMuls upstream of the frame-token projection (the weight MatMul with the largest K, joints x
    channels): the S-GCN, which reads the raw features. Their nine channels (positions, velocities, palm) differ in
    scale by orders of magnitude, and one activation scale per call cannot hold them all."""
    producer = {o: n for n in m.graph.node for o in n.output}
    mm, k = _weight_matmuls(m)
    token = mm[max(k, key=k.get)]
    upstream, todo = set(), [token.input[0]]
    while todo:
        node = producer.get(todo.pop())
        if node is not None and node.name not in upstream:
            upstream.add(node.name)
            todo += list(node.input)
    return sorted(name for name in mm if name in upstream)


def _weight_matmuls(m: onnx.ModelProto) -> tuple[dict, dict]:
    """({name: node} of the MatMuls and Gemms with a constant 2-D weight, {name: K}; a Gemm's weight is (N, K)
    when transB)."""
    weights = {t.name: t.dims for t in m.graph.initializer}
    mm = {n.name: n for n in m.graph.node
          if n.op_type in ("MatMul", "Gemm") and n.input[1] in weights and len(weights[n.input[1]]) == 2}
    trans = {name: any(a.name == "transB" and a.i for a in n.attribute) for name, n in mm.items()}
    return mm, {name: weights[n.input[1]][1 if trans[name] else 0] for name, n in mm.items()}


def token_and_head_matmuls(m: onnx.ModelProto) -> list[str]:
    """The frame-token projection (the largest K) and the classifier head (the last weight MatMul before the
    output), named as ONNX Runtime's quantizer names them (a Gemm becomes `<name>_MatMul` before it quantizes)."""
    mm, k = _weight_matmuls(m)
    order = [n.name for n in m.graph.node if n.name in mm]
    picked = {max(k, key=k.get), order[-1]}
    return sorted(f"{name}_MatMul" if mm[name].op_type == "Gemm" else name for name in picked)


def quantize_dynamic(fp32: Path, out: Path, contract: ModelContract) -> Path:
    """Dynamic int8 on MatMul: weights u8 offline with one scale and zero point per output column, activations u8
    quantized per call; the graph convolution stays fp32 (graph_convolution_matmuls).

    u8 weights, not s8: x86 CPUs without VNNI sum two u8 x s8 products in saturating int16 (VPMADDUBSW), which
    the s8 files shipped before overflowed; u8 x u8 goes through MLAS's U8U8 kernel, which sums in int32 on every
    CPU (export.kernels emulates both). 7-bit s8 weights (`reduce_range`) fit int16 too but moved more events
    than u8 did (the card has the measurements). Per column, not per tensor: one scale per matrix cost the stream
    models fold-1 Jaccard (0.903 against fp32's 0.927). A stream model also keeps its frame-token projection and
    head in fp32: its decoder reports to the frame, and with them in int8 two of 20 sequences' events moved by one
    frame on an AVX2 CPU (0.942 against fp32; the card has the measurements)."""
    from onnxruntime.quantization import QuantType, quantize_dynamic as qd

    m = onnx.load(str(fp32))
    keep = graph_convolution_matmuls(m) + (token_and_head_matmuls(m) if contract.kind == "stream" else [])
    qd(str(fp32), str(out), op_types_to_quantize=["MatMul"], weight_type=QuantType.QUInt8, per_channel=True,
       nodes_to_exclude=keep)
    write_metadata(out, contract.model_copy(update={"quantization": int8_recipe(contract.kind), "probe": None}))
    return out


def quantize_static(fp32: Path, out: Path, contract: ModelContract, calibration: np.ndarray) -> Path:
    """Static QDQ int8, MatMul only, U8 activations / S8 weights, per-tensor, calibrated on validation windows."""
    from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static as qs
    from onnxruntime.quantization.shape_inference import quant_pre_process

    class Reader(CalibrationDataReader):
        def __init__(self):
            self.batches = iter([{INPUT_NAME: calibration[k : k + 64]} for k in range(0, len(calibration), 64)])

        def get_next(self):
            return next(self.batches, None)

    with tempfile.TemporaryDirectory() as tmp:
        pre = Path(tmp) / "pre.onnx"
        quant_pre_process(str(fp32), str(pre), skip_symbolic_shape=True)
        qs(str(pre), str(out), Reader(), quant_format=QuantFormat.QDQ, op_types_to_quantize=["MatMul"],
           activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8, per_channel=False)
    write_metadata(out, contract.model_copy(update={"quantization": "int8-static-qdq-matmul"}))
    return out


def stream_probs(model: OnnxModel, frame_feats: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A stream model run over one stream's (T, 20, 9) per-frame features as the live recognizer runs it (one
    step per stride, the token cache carried along): the probabilities of the windows it completes and their
    1-based end frames, the same schedule as features.window_ends."""
    state = StreamState(model)
    probs, ends = [], []
    for t in range(len(frame_feats)):
        p = state.push(frame_feats[t])
        if p is not None:
            probs.append(p)
            ends.append(t + 1)
    return np.asarray(probs), np.asarray(ends)


def parity_torch_vs_ort(net: GestureNet, path: Path, windows: np.ndarray) -> float:
    """Max |torch - ORT| over the given windows' probabilities."""
    with torch.no_grad():
        ref = torch.softmax(net.eval()(torch.from_numpy(windows)), dim=-1).numpy()
    got = OnnxModel(path, OrtConfig()).infer(windows)
    return float(np.abs(ref - got).max())
