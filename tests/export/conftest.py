"""A tiny real model, trained for nothing, exported once per session (real torch export, real ONNX Runtime)."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch", reason="the export tests need the train extra")


@pytest.fixture(scope="session")
def tiny(tmp_path_factory):
    import numpy as np

    from edge.decoder import DecoderConfig
    from export import onnx_export
    from export.model import GestureNet, ModelConfig

    torch.manual_seed(0)
    net = GestureNet(ModelConfig(window=12, gcn_channels=(8, 8), d_model=16, heads=4, layers=2, ffn=32)).eval()
    alpha = np.linspace(0.0, 0.05, 18)  # low: an untrained model is unsure, and the decoder should still fire
    decoder = DecoderConfig(open_windows={"static": 1, "coarse": 1, "fine": 1}, close_windows=1)
    contract = onnx_export.make_contract(net, "tiny-test", 3, alpha, alpha, decoder, {"train_ids": [1, 2]})
    path = onnx_export.export_fp32(net, tmp_path_factory.mktemp("tiny") / "tiny.onnx", contract)
    return net, path, contract
