"""A tiny real ONNX model with a real gesturelink contract, made in milliseconds with onnx.helper (no torch).

One linear layer over the flattened window, then softmax: enough to drive the real ONNX Runtime session, the real
Recognizer and the real decoder through the runtime, with events (thresholds near zero, so gestures open often). It
stands in for models/gesture.int8.onnx where the shipped model is not needed (its figures are never asserted on).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from edge import features, skeleton, vocabulary
from edge.decoder import DecoderConfig
from edge.model import ModelContract, contract_json

onnx = pytest.importorskip("onnx", reason="the onnx package (train extra) builds the tiny test model")
from onnx import TensorProto, helper, numpy_helper  # noqa: E402


def make_tiny_model(path: Path, window: int = 10, stride: int = 2, seed: int = 0, rate_hz: float = 50.0) -> Path:
    width = window * skeleton.NUM_JOINTS * features.CHANNELS
    rng = np.random.default_rng(seed)
    weights = (rng.standard_normal((width, len(vocabulary.CLASSES))) * 0.3).astype(np.float32)
    nodes = [
        helper.make_node("Reshape", ["windows", "shape"], ["flat"]),
        helper.make_node("MatMul", ["flat", "weights"], ["logits"]),
        helper.make_node("Softmax", ["logits"], ["probabilities"], axis=-1),
    ]
    graph = helper.make_graph(
        nodes, "tiny",
        [helper.make_tensor_value_info("windows", TensorProto.FLOAT,
                                       ["batch", window, skeleton.NUM_JOINTS, features.CHANNELS])],
        [helper.make_tensor_value_info("probabilities", TensorProto.FLOAT, ["batch", len(vocabulary.CLASSES)])],
        [numpy_helper.from_array(np.array([0, width], dtype=np.int64), "shape"),
         numpy_helper.from_array(weights, "weights")],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)])
    model.ir_version = 9
    contract = ModelContract(
        model_id=f"tiny-test-{seed}", input_shape=["batch", window, skeleton.NUM_JOINTS, features.CHANNELS],
        classes=list(vocabulary.CLASSES), joints=list(skeleton.JOINTS), window=window, stride=stride,
        frame_rate_hz=rate_hz, normalisation=features.describe(),
        thresholds=[0.05] * (len(vocabulary.CLASSES) - 1) + [0.0], alpha=[0.5] * len(vocabulary.CLASSES),
        decoder=DecoderConfig(), training={"data": "none: random weights for tests"},
    )
    model.metadata_props.add(key="gesturelink", value=contract_json(contract))
    path.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(model, str(path))
    return path
