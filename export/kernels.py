"""What an int8 model computes on each kind of CPU, decided from its weights rather than from the CPU at hand.

ONNX Runtime runs a dynamic-int8 MatMul as u8 activations times s8 weights (MatMulInteger, or the fused
DynamicQuantizeMatMul). On x86-64 without VNNI (AVX2, and AVX-512 without VNNI) MLAS does it with VPMADDUBSW: the
products of adjacent k pairs (2j, 2j+1) are summed in saturating int16 before they are widened to int32. With VNNI,
AMX or on aarch64 every product reaches its int32 sum exactly. So:

- `pair_bounds` proves from the weights alone whether any u8 activation can saturate a pair (then no kernel differs
  from exact integer arithmetic);
- `emulate` rewrites every MatMulInteger into plain ONNX ops that compute either the saturating pair sums
  (`"vpmaddubsw"`) or the exact sums (`"exact"`), so ORT on any machine computes what either kind of CPU would.
  u8 weights (U8U8) take MLAS's U8U8 kernel, which widens both sides to int16 and sums pairs in int32
  (VPMADDWD): exact everywhere, and emulated so.

    python -m export.kernels models/gesture.int8.onnx models/gesture.stream.int8.onnx
"""

from __future__ import annotations

import argparse
import logging
from dataclasses import dataclass
from typing import Literal

import numpy as np
import onnx
import onnx.numpy_helper
from onnx import TensorProto, helper

log = logging.getLogger(__name__)
INT16_MIN, INT16_MAX = -32768, 32767
U8_MAX = 255
Kernel = Literal["vpmaddubsw", "exact"]


@dataclass(frozen=True)
class PairBound:
    """The extreme pair sums one MatMulInteger's weights allow for u8 activations (0-255, any zero point), and
    the range the kernel sums a pair in: int16 for s8 weights (VPMADDUBSW), int32 for u8 (zero-extended to int16,
    VPMADDWD)."""

    node: str
    weights: str  # "s8" or "u8"
    k: int
    n: int
    limit_low: int
    limit_high: int
    adjacent_high: int  # max over columns and pairs (2j, 2j+1) of 255 * (w+ + w+): what VPMADDUBSW sums
    adjacent_low: int  # min over them of 255 * (w- + w-)
    any_pair_high: int  # the same for the two largest positive weights of a column, whatever the pairing
    any_pair_low: int

    @property
    def saturates(self) -> bool:
        """Some u8 activation makes an adjacent pair overflow the range the kernel sums it in."""
        return self.adjacent_high > self.limit_high or self.adjacent_low < self.limit_low

    @property
    def safe_for_any_pairing(self) -> bool:
        return self.any_pair_high <= self.limit_high and self.any_pair_low >= self.limit_low


def _initializers(model: onnx.ModelProto) -> dict[str, np.ndarray]:
    return {t.name: onnx.numpy_helper.to_array(t) for t in model.graph.initializer}


def _integer_matmuls(model: onnx.ModelProto):
    """(node, weight (K, N) as int64) of every MatMulInteger whose B is a constant int8 or uint8 matrix."""
    init = _initializers(model)
    for node in model.graph.node:
        w = init.get(node.input[1]) if node.op_type == "MatMulInteger" else None
        if w is not None and w.dtype in (np.int8, np.uint8) and w.ndim == 2:
            yield node, w


def _top2(w: np.ndarray) -> np.ndarray:
    """Per column, the sum of the two largest entries (K >= 2) or the one entry."""
    return np.sort(w, axis=0)[-2:].sum(axis=0)


def pair_bounds(model: onnx.ModelProto) -> list[PairBound]:
    """Per MatMulInteger, the largest and smallest sums a pair of u8 x weight products can reach."""
    out = []
    for node, raw in _integer_matmuls(model):
        w = raw.astype(np.int64)
        pos, neg = np.maximum(w, 0), np.minimum(w, 0)
        if len(w) % 2:  # MLAS pads K with zeros: the last product stands alone
            pos, neg = np.pad(pos, ((0, 1), (0, 0))), np.pad(neg, ((0, 1), (0, 0)))
        adj_hi = U8_MAX * (pos[0::2] + pos[1::2])
        adj_lo = U8_MAX * (neg[0::2] + neg[1::2])
        signed = raw.dtype == np.int8
        lo, hi = (INT16_MIN, INT16_MAX) if signed else (-(2**31), 2**31 - 1)
        out.append(PairBound(node.name or node.output[0], "s8" if signed else "u8", w.shape[0], w.shape[1], lo, hi,
                             int(adj_hi.max()), int(adj_lo.min()), int(U8_MAX * _top2(pos).max()),
                             int(-U8_MAX * _top2(-neg).max())))
    return out


def emulate(model: onnx.ModelProto, kernel: Kernel) -> onnx.ModelProto:
    """A copy of `model` whose s8 MatMulIntegers compute what `kernel` computes, in int32 ONNX ops (Slice, Mul,
    Add, Clip, ReduceSum), so no optimizer can fuse them back into ORT's own integer kernel."""
    m = onnx.ModelProto()
    m.CopyFrom(model)
    init = _initializers(m)
    nodes = []
    for node in m.graph.node:
        w = init.get(node.input[1]) if node.op_type == "MatMulInteger" else None
        if w is None or w.dtype not in (np.int8, np.uint8) or w.ndim != 2:
            nodes.append(node)
            continue
        # u8 weights go through MLAS's U8U8 kernel, which sums pairs in int32: exact on every CPU
        zb = init.get(node.input[3]) if len(node.input) > 3 and node.input[3] else None
        nodes += _pairwise_nodes(m, node, w.astype(np.int32), kernel if w.dtype == np.int8 else "exact",
                                 None if zb is None else zb.astype(np.int32))
    del m.graph.node[:]
    m.graph.node.extend(nodes)
    used = {i for n in m.graph.node for i in n.input}  # the replaced nodes' weights and zero points go
    keep = [t for t in m.graph.initializer if t.name in used]
    del m.graph.initializer[:]
    m.graph.initializer.extend(keep)
    return m


def _pairwise_nodes(m: onnx.ModelProto, node: onnx.NodeProto, w: np.ndarray, kernel: Kernel,
                    zb: np.ndarray | None) -> list:
    """sum_j clip(a[2j] w[2j] + a[2j+1] w[2j+1]) - zb * rowsum(a) - za * colsum(w) + K za zb, for a (..., K) u8
    and w (K, N), where clip is int16's range for "vpmaddubsw" and nothing for "exact"."""
    a, out, p = node.input[0], node.output[0], f"{node.output[0]}__emu"
    zb = np.zeros(w.shape[1], np.int32) if zb is None else np.broadcast_to(zb, (w.shape[1],)).astype(np.int32)
    odd = len(w) % 2
    w2 = np.pad(w, ((0, odd), (0, 0)))
    consts = {"we": w2[0::2], "wo": w2[1::2], "colsum": w.sum(0, dtype=np.int32), "zb": zb,
              "kzb": (len(w) * zb).astype(np.int32),
              "lo": np.array(INT16_MIN, np.int32), "hi": np.array(INT16_MAX, np.int32),
              "ax": np.array([-1], np.int64), "ax2": np.array([-2], np.int64), "s0": np.array([0], np.int64),
              "s1": np.array([1], np.int64), "end": np.array([np.iinfo(np.int64).max], np.int64),
              "step": np.array([2], np.int64)}
    if odd:
        consts |= {"last": np.array([len(w) - 1], np.int64), "zero": np.array(0, np.int32)}
    m.graph.initializer.extend(onnx.numpy_helper.from_array(v, f"{p}_{k}") for k, v in consts.items())
    c = lambda *names: [f"{p}_{x}" for x in names]  # noqa: E731
    n = [helper.make_node("Cast", [a], c("a32"), to=TensorProto.INT32)]
    if odd:  # MLAS pads K with zeros: so does the emulation, with one zero column on the activations
        n += [helper.make_node("Slice", c("a32", "last", "end", "ax"), c("tail")),
              helper.make_node("Mul", c("tail", "zero"), c("zcol")),
              helper.make_node("Concat", c("a32", "zcol"), c("apad"), axis=-1)]
    src = "apad" if odd else "a32"
    n += [helper.make_node("Slice", c(src, "s0", "end", "ax", "step"), c("ae")),
          helper.make_node("Slice", c(src, "s1", "end", "ax", "step"), c("ao")),
          helper.make_node("Unsqueeze", c("ae", "ax"), c("ae1")),  # (..., K/2, 1)
          helper.make_node("Unsqueeze", c("ao", "ax"), c("ao1")),
          helper.make_node("Mul", c("ae1", "we"), c("pe")),  # (..., K/2, N)
          helper.make_node("Mul", c("ao1", "wo"), c("po")),
          helper.make_node("Add", c("pe", "po"), c("pair"))]
    pair = "pair"
    if kernel == "vpmaddubsw":
        n.append(helper.make_node("Clip", c("pair", "lo", "hi"), c("sat")))
        pair = "sat"
    n += [helper.make_node("ReduceSum", c(pair, "ax2"), c("sum"), keepdims=0),  # (..., N)
          helper.make_node("Cast", [node.input[2]], c("za"), to=TensorProto.INT32),
          helper.make_node("Mul", c("za", "colsum"), c("corr")),  # za * colsum(w)
          helper.make_node("Sub", c("sum", "corr"), c("s1_")),
          helper.make_node("ReduceSum", c("a32", "ax"), c("rowsum"), keepdims=1),  # (..., 1)
          helper.make_node("Mul", c("rowsum", "zb"), c("corr2")),  # zb * rowsum(a)
          helper.make_node("Sub", c("s1_", "corr2"), c("s2_")),
          helper.make_node("Mul", c("za", "kzb"), c("corr3")),  # K za zb
          helper.make_node("Add", c("s2_", "corr3"), [out])]
    return n
