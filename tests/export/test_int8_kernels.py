"""The shipped int8 files compute what fp32 computes on every CPU, decided by arithmetic rather than by the CPU the
tests run on: a proof from the weights that no adjacent pair of products can leave the range its kernel sums it in
(int16 for s8 weights on x86 without VNNI; the shipped u8 weights take the U8U8 kernel, int32), and the VNNI-less
kernels emulated in plain ONNX ops, checked against this CPU's real kernel on the recipe shipped before (whose pairs
do saturate) and then run on the shipped files against fp32.

Bounds from issue 26: largest probability difference to fp32 <= 0.05, top class agreeing in >= 99.5 % of windows,
events agreeing >= 0.99 through the shipped pipeline."""

from __future__ import annotations

import numpy as np
import onnx
import pytest

from edge import cpu, features
from edge.detect import detect_sequence
from edge.model import SHIPPED_MODELS, OnnxModel, fp32_sibling, probe_probabilities
from export import kernels, onnx_export, requantize
from export.pipeline import event_agreement

INT8 = sorted(SHIPPED_MODELS.glob("*.int8.onnx"))
MAX_DIFF, TOP_AGREE, EVENTS_AGREE = 0.05, 0.995, 0.99
KERNEL, SATURATES = cpu.u8s8_kernel(cpu.read_features())


@pytest.mark.parametrize("path", INT8, ids=lambda p: p.name)
def test_no_pair_of_products_can_leave_its_kernels_range_for_any_u8_activation(path):
    bounds = kernels.pair_bounds(onnx.load(str(path)))
    assert bounds, "no integer MatMul: the proof would be vacuous"
    for b in bounds:
        assert not b.saturates and b.safe_for_any_pairing, b
        # s8 weights would have to fit VPMADDUBSW's int16 pair sums; u8 ones are summed in int32 by every kernel
        assert b.weights == "u8" or (b.any_pair_high <= kernels.INT16_MAX and b.any_pair_low >= kernels.INT16_MIN)


@pytest.fixture(scope="module")
def eight_bit(tmp_path_factory):
    """The recipe shipped before (8-bit s8 weights, one scale per column, every MatMul) on the default fp32 file."""
    from onnxruntime.quantization import QuantType, quantize_dynamic

    out = tmp_path_factory.mktemp("old") / "gesture.8bit.onnx"
    quantize_dynamic(str(SHIPPED_MODELS / "gesture.onnx"), str(out), op_types_to_quantize=["MatMul"],
                     weight_type=QuantType.QInt8, per_channel=True)
    return out


def _probe_windows(path) -> np.ndarray:
    """The probe's windows (stored in the shipped file: no data needed) as model inputs."""
    c = OnnxModel(path, check=False).contract
    return features.windows_at(features.frame_features(c.probe.positions()), c.probe.ends, c.window)


def test_the_recipe_shipped_before_fails_the_bound(eight_bit):
    bounds = kernels.pair_bounds(onnx.load(str(eight_bit)))
    assert sum(b.saturates for b in bounds) > len(bounds) // 2
    assert max(b.adjacent_high for b in bounds) > 2 * kernels.INT16_MAX * 0.7  # pairs reach ~1.5x int16


def test_the_emulation_is_this_cpus_kernel_bit_for_bit(eight_bit, tmp_path, training_windows):
    """On this CPU, the emulation of the kernel it has (saturating without VNNI, exact with it) gives ORT's own
    probabilities to the bit on the 8-bit file; the saturating emulation departs from fp32 beyond the bounds."""
    x = np.concatenate([_probe_windows(SHIPPED_MODELS / "gesture.int8.onnx"), training_windows[:64]])
    real = OnnxModel(eight_bit, check=False)
    mine = requantize.emulated_copy(eight_bit, "vpmaddubsw" if SATURATES else "exact", tmp_path)
    np.testing.assert_array_equal(requantize._batched(mine, x), requantize._batched(real, x), err_msg=KERNEL)
    fp32 = requantize._batched(OnnxModel(SHIPPED_MODELS / "gesture.onnx", check=False), x)
    saturating = requantize.emulated_copy(eight_bit, "vpmaddubsw", tmp_path)
    assert np.abs(requantize._batched(saturating, x) - fp32).max() > 0.3


@pytest.fixture(scope="module")
def training_windows(training_set):
    """Stride-5 windows of real SHREC'21 sequences 1 and 2 (skips without `make data`)."""
    from edge import shrec

    files = shrec.sequence_files(training_set)
    ff = [features.frame_features(shrec.read_sequence(files[i])) for i in (1, 2)]
    return np.concatenate([features.windows_at(f, features.window_ends(len(f), 40, 5), 40) for f in ff])


@pytest.mark.parametrize("path", INT8, ids=lambda p: p.name)
def test_the_probe_passes_on_the_emulated_vnni_less_kernel(path, tmp_path):
    """Whatever CPU runs the tests, the probe's windows on the saturating kernel stay within the bounds."""
    emu = requantize.emulated_copy(path, "vpmaddubsw", tmp_path)
    probe = emu.contract.probe
    got = probe_probabilities(emu, probe)
    assert np.abs(got - np.asarray(probe.probabilities)).max() <= MAX_DIFF
    assert np.mean(got.argmax(1) == np.asarray(probe.probabilities).argmax(1)) == 1.0


@pytest.fixture(scope="module")
def sequences(training_set):
    """Per model kind, real recordings: sequences 2 and 6 whole for a window model (every fifth frame a window),
    frames 1-800 of sequence 6 (V, LEFT and FOUR) for a stream model (a window every frame, 16 ms a step emulated).
    The saturating default file found V and FOUR there and missed LEFT on a VNNI-less CPU (issue 26)."""
    import dataclasses

    from export import dataset

    seqs = {s.id: s for s in dataset.load(training_set) if s.id in (2, 6)}
    return {"window": [seqs[2], seqs[6]], "stream": [dataclasses.replace(seqs[6], frames=seqs[6].frames[:800])]}


@pytest.mark.parametrize("path", INT8, ids=lambda p: p.name)
@pytest.mark.parametrize("kernel", ["emulated vpmaddubsw", "this cpu"])
def test_int8_scores_as_fp32_on_real_sequences(path, kernel, sequences, tmp_path):
    """Every window of a real recording, one per call as the runtime calls them, and the events the shipped
    pipeline finds, against the fp32 file beside it."""
    fp32 = OnnxModel(fp32_sibling(path), check=False)
    model = (requantize.emulated_copy(path, "vpmaddubsw", tmp_path) if kernel.startswith("emulated")
             else OnnxModel(path))
    sequences = sequences[fp32.contract.kind]
    ref = requantize.probabilities(fp32, sequences)
    got = requantize.probabilities(model, sequences)
    assert np.abs(got - ref).max() <= MAX_DIFF
    assert np.mean(got.argmax(1) == ref.argmax(1)) >= TOP_AGREE
    events = [{s.id: detect_sequence(m, s.frames) for s in sequences} for m in (fp32, model)]
    assert sum(map(len, events[0].values())) >= 3
    assert event_agreement(*events) >= EVENTS_AGREE


@pytest.mark.parametrize("path", INT8, ids=lambda p: p.name)
def test_the_recipe_keeps_the_graph_convolution_in_fp32(path):
    """quantize_dynamic leaves the S-GCN's MatMuls (upstream of the frame-token projection) in fp32, and in a
    stream model the frame-token projection and the head too (its events are reported to the frame)."""
    fp32 = onnx.load(str(fp32_sibling(path)))
    kind = OnnxModel(path, check=False).contract.kind
    kept = onnx_export.graph_convolution_matmuls(fp32)
    extra = onnx_export.token_and_head_matmuls(fp32)
    names = {n.name for n in onnx.load(str(path)).graph.node if n.op_type == "MatMul"}
    assert kept and set(kept) <= names and len(extra) == 2
    assert set(extra) <= names if kind == "stream" else not set(extra) & names
    assert OnnxModel(path, check=False).contract.quantization == onnx_export.int8_recipe(kind)
