"""The streaming path computes what the whole window computes: a stream model (one step per stride, frame tokens
cached) against the window model of the same network, exported from the same weights, in ONNX Runtime.

Tolerances: fp32, 1e-5 in every probability (the two graphs differ only in the order of float additions); int8,
each quantized on its own (dynamic MatMul), 0.05 in every probability and the same argmax in 99 % of windows, which
is what two int8 files of one network can promise each other."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from edge import features
from edge.decoder import DecoderConfig
from edge.detect import detect_sequence
from edge.model import OnnxModel
from edge.recognizer import Recognizer
from edge.errors import InputError
from export import onnx_export
from export.model import GestureNet, ModelConfig, StreamStep

W = 12
DECODER = DecoderConfig(open_windows={"static": 1, "coarse": 1, "fine": 1}, close_windows=1)


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """A tiny streaming network exported as a window model (stride 3) and as stream models at strides 1 and 3."""
    torch.manual_seed(3)
    net = GestureNet(ModelConfig(window=W, gcn_channels=(8, 8), d_model=16, heads=4, layers=2, ffn=32)).eval()
    with torch.no_grad():  # an untrained network's probabilities are nearly flat; sharpen them so argmax means something
        net.head.weight.mul_(6)
    alpha = np.full(18, 0.01)
    tmp = tmp_path_factory.mktemp("stream")
    out = {}
    for name, kind, stride in (("window", "window", 3), ("stream1", "stream", 1), ("stream3", "stream", 3)):
        contract = onnx_export.make_contract(net, f"tiny-{name}", stride, alpha, alpha, DECODER, {}, kind=kind)
        out[name] = onnx_export.export_fp32(net, tmp / f"{name}.onnx", contract)
    return net, out


def _stream_frames(n=90, seed=0) -> np.ndarray:
    """A moving, flexing hand: (n, 20, 3) metres, palm about 2.4 m up as in SHREC'21."""
    rng = np.random.default_rng(seed)
    base = rng.normal(scale=0.04, size=(20, 3)).astype(np.float32)
    base[0] = 0
    t = np.arange(n, dtype=np.float32)[:, None, None]
    drift = np.stack([np.sin(t[..., 0] / 9) * 0.15, 2.4 + np.cos(t[..., 0] / 7) * 0.05, t[..., 0] * 0.002], -1)
    return (base[None] * (1 + 0.2 * np.sin(t / 5)) + drift).astype(np.float32)


def _window_probs(model: OnnxModel, ff: np.ndarray, stride: int) -> tuple[np.ndarray, np.ndarray]:
    ends = features.window_ends(len(ff), W, stride)
    return model.infer(features.windows_at(ff, ends, W)), ends


@pytest.mark.parametrize("stride", [1, 3])
def test_stream_steps_give_the_window_probabilities_fp32(pair, stride):
    net, paths = pair
    ff = features.frame_features(_stream_frames())
    got, ends = onnx_export.stream_probs(OnnxModel(paths[f"stream{stride}"]), ff)
    want, want_ends = _window_probs(OnnxModel(paths["window"]), ff, stride)
    np.testing.assert_array_equal(ends, want_ends)  # the same schedule: first at W, then every stride
    assert np.abs(got - want).max() < 1e-5
    with torch.no_grad():  # and both agree with the network itself
        ref = torch.softmax(net(torch.from_numpy(features.windows_at(ff, ends, W))), -1).numpy()
    assert np.abs(got - ref).max() < 1e-5


def test_stream_step_in_torch_is_the_network_on_the_window(pair):
    net, _ = pair
    ff = torch.from_numpy(features.frame_features(_stream_frames(30)))
    with torch.no_grad():
        cache = net.frame_tokens(ff[:W])[None]  # frames 1..W
        probs, new = StreamStep(net)(ff[W : W + 1][None], cache, ff[1 : W + 1, 0, 6:9][None])  # window 2..W+1
        ref = torch.softmax(net(torch.from_numpy(features.windows_at(ff.numpy(), [W + 1], W))), -1)
    assert torch.abs(probs - ref).max() < 1e-6
    assert torch.allclose(new[0, 0], net.frame_tokens(ff[W : W + 1])[0], atol=1e-6)


def test_int8_stream_stays_within_tolerance_of_the_int8_window(pair, tmp_path):
    _, paths = pair
    q = {}
    for name in ("window", "stream1"):
        m = OnnxModel(paths[name])
        q[name] = OnnxModel(onnx_export.quantize_dynamic(paths[name], tmp_path / f"{name}.int8.onnx", m.contract))
    ff = features.frame_features(_stream_frames(200, seed=1))
    got, _ = onnx_export.stream_probs(q["stream1"], ff)
    want, _ = _window_probs(q["window"], ff, 1)
    assert np.abs(got - want).max() < 0.05
    assert np.mean(got.argmax(1) == want.argmax(1)) >= 0.99


def test_recognizer_events_are_the_same_with_either_model_and_after_a_reset(pair):
    """detect (the Recognizer, frame by frame) finds the same gestures with the stream and the window model."""
    _, paths = pair
    frames = np.concatenate([_stream_frames(80, seed=2), _stream_frames(80, seed=3)])
    pad = np.zeros((len(frames), 20, 7), dtype=np.float32)
    pad[..., :3] = frames
    a = detect_sequence(OnnxModel(paths["stream3"]), pad)
    b = detect_sequence(OnnxModel(paths["window"]), pad)
    assert a == b and len(a) > 0
    # a reset mid-stream (a lost hand) starts both over at the same frame
    scored = []
    for rec in (Recognizer(OnnxModel(paths["stream3"])), Recognizer(OnnxModel(paths["window"]))):
        steps = [rec.push(f, i) for i, f in enumerate(pad[:50], 1)]
        rec.reset()
        steps += [rec.push(f, i) for i, f in enumerate(pad[50:], 51)]
        scored.append([s for s in steps if s.scored])
    a, b = scored
    assert [s.window for s in a] == [s.window for s in b] == list(range(len(a))) and len(a) > 0
    assert np.abs(a[-1].probs - b[-1].probs).max() < 1e-5


def test_a_stream_model_whose_graph_disagrees_with_its_contract_is_refused(pair, tmp_path):
    net, paths = pair
    bad = OnnxModel(paths["stream1"]).contract.model_copy(update={"stride": 2, "window": W})  # graph has S = 1
    path = onnx_export.export_fp32(net, tmp_path / "s1.onnx", OnnxModel(paths["stream1"]).contract)
    onnx_export.write_metadata(path, bad)
    with pytest.raises(InputError, match="frames"):
        OnnxModel(path)
    odd = bad.model_copy(update={"stride": 5})  # 5 does not divide 12
    onnx_export.write_metadata(path, odd)
    with pytest.raises(InputError, match="does not divide"):
        OnnxModel(path)

