import numpy as np
import onnx
import onnx.numpy_helper
import torch

from edge import features, vocabulary
from edge.decoder import DecoderConfig, decode_windows
from edge.detect import detect_sequence
from edge.model import OnnxModel
from export import onnx_export
from export.model import GestureNet, ModelConfig, count_macs


def test_model_output_shape_and_attention_runs_across_frames():
    cfg = ModelConfig()
    net = GestureNet(cfg).eval()
    out = net(torch.zeros(3, cfg.window, 20, features.CHANNELS))
    assert out.shape == (3, len(vocabulary.CLASSES))
    # attention is over the frame axis: permuting frames changes the output (positional embedding, per-frame tokens)
    x = torch.randn(1, cfg.window, 20, features.CHANNELS)
    assert not torch.allclose(net(x), net(x.flip(1)))
    assert 5e6 < count_macs(cfg) < 3e7


def test_export_loads_in_ort_with_matching_outputs(tiny):
    net, path, _ = tiny
    x = features.window_features(np.random.default_rng(0).normal(size=(5, 12, 20, 9)).astype(np.float32))
    assert onnx_export.parity_torch_vs_ort(net, path, x) < 1e-5
    probs = OnnxModel(path).infer(x)
    np.testing.assert_allclose(probs.sum(axis=1), 1.0, rtol=1e-5)


def test_metadata_read_back_equals_what_was_written(tiny):
    _, path, contract = tiny
    model = OnnxModel(path)
    assert model.contract == contract
    assert model.contract.window == 12 and model.contract.stride == 3 and model.contract.classes[-1] == "NO_GESTURE"


def test_int8_variants_keep_the_contract(tiny, tmp_path):
    _, path, contract = tiny
    calib = np.random.default_rng(1).normal(size=(64, 12, 20, 9)).astype(np.float32)
    dyn = OnnxModel(onnx_export.quantize_dynamic(path, tmp_path / "d.onnx", contract))
    sta = OnnxModel(onnx_export.quantize_static(path, tmp_path / "s.onnx", contract, calib))
    assert dyn.contract.quantization == onnx_export.INT8_RECIPE and sta.contract.quantization == "int8-static-qdq-matmul"
    assert dyn.contract.thresholds == contract.thresholds
    ref = OnnxModel(path).infer(calib[:8])
    assert np.abs(dyn.infer(calib[:8]) - ref).max() < 0.1


def test_detect_on_a_stream_equals_the_decoder_fed_window_by_window(tiny):
    _, path, contract = tiny
    model = OnnxModel(path)
    rng = np.random.default_rng(2)
    # a wandering hand: a random walk, so windows differ and several classes win in turn
    frames = np.cumsum(rng.normal(scale=0.01, size=(150, 20, 7)), axis=0).astype(np.float32)
    frames[:, 8, :3] = frames[:, 0, :3] + 0.09  # keep the hand-size joint at a sane distance
    streamed = detect_sequence(model, frames)
    ff = features.frame_features(frames)
    ends = features.window_ends(len(frames), contract.window, contract.stride)
    windows = features.windows_at(ff, ends, contract.window)
    batch = decode_windows(model.infer(windows), ends, model.thresholds, contract.window, contract.decoder)
    key = lambda gs: [(g.label, g.start, g.end, g.reported_frame) for g in gs]  # noqa: E731
    assert len(streamed) >= 2 and key(streamed) == key(batch)
    # scores agree to float precision (batch 1 vs batch N in ORT)
    np.testing.assert_allclose([g.score for g in streamed], [g.score for g in batch], rtol=1e-5)


def test_a_model_without_or_with_foreign_metadata_is_refused(tiny, tmp_path):
    import onnx
    import pytest

    from edge.errors import InputError

    _, path, contract = tiny
    m = onnx.load(str(path))
    del m.metadata_props[:]
    onnx.save(m, str(tmp_path / "bare.onnx"))
    with pytest.raises(InputError, match=r"bare\.onnx: not a gesturelink model: no 'gesturelink' metadata"):
        OnnxModel(tmp_path / "bare.onnx")
    onnx_export.write_metadata(tmp_path / "bare.onnx", contract.model_copy(update={"classes": ["A", "B"]}))
    with pytest.raises(InputError, match=r"bare\.onnx: model metadata classes \['A', 'B'\] does not match"):
        OnnxModel(tmp_path / "bare.onnx")


def test_tiny_weights_are_exported_as_zero(tmp_path):
    """Weights that weight decay left at 1e-30 (dead attention heads) are written as exact zeros: the same
    probabilities, and no subnormal multiply in the graph."""
    torch.manual_seed(0)
    net = GestureNet(ModelConfig(window=12, gcn_channels=(8, 8), d_model=16, heads=4, layers=2, ffn=32)).eval()
    with torch.no_grad():
        net.blocks[1].qkv.weight[:8] = 1e-30  # a dead head's query weights
        net.blocks[1].qkv.bias[:8] = 3e-41  # subnormal
    contract = onnx_export.make_contract(net, "tiny-flush", 3, np.zeros(18), np.zeros(18), DecoderConfig(), {})
    path = onnx_export.export_fp32(net, tmp_path / "f.onnx", contract)
    weights = [onnx.numpy_helper.to_array(t) for t in onnx.load(str(path)).graph.initializer
               if t.data_type == onnx.TensorProto.FLOAT]
    assert sum(int(((w != 0) & (np.abs(w) < onnx_export.TINY_WEIGHT)).sum()) for w in weights) == 0
    assert sum(int((w == 0).sum()) for w in weights) >= 8 * 16 + 8  # the head's weights and biases, now zero
    x = features.window_features(np.random.default_rng(0).normal(size=(4, 12, 20, 9)).astype(np.float32))
    assert onnx_export.parity_torch_vs_ort(net, path, x) < 1e-5
    m = onnx.load(str(path))
    assert onnx_export.flush_tiny(m) == 0  # nothing left to flush
