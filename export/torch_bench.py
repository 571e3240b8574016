"""The benchmark's eager-PyTorch row: what a user who keeps the trained network in torch would run instead of the
shipped ONNX file. Started by edge.rig.bench.variant.measure as a process of its own (`python -m export.torch_bench
SPEC`, one JSON line of figures back), and only where torch imports: edge never imports export.

The network is the file's architecture (the contract's training["architecture"], as the exporter writes it; else
`ModelConfig` defaults at the file's window), for a stream file one StreamStep, for a window file a whole window,
with fresh weights: the shipped files carry ONNX initializers, not a
torch state dict, and eager torch costs the same whatever the weights' values (no branch depends on them).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import onnx
import torch

from edge import features
from edge.rig.bench.latency import unit
from edge.rig.bench.variant import Variant, timed
from edge.model import ModelContract, parse_contract
from edge.skeleton import NUM_JOINTS
from export.model import GestureNet, ModelConfig, Probabilities, StreamStep, count_macs


def prepare(path: Path, threads: int) -> ModelContract:
    """torch's threads (the ORT rows' 1 or 2), set before any work; the file's contract (window, stride, kind)."""
    torch.set_num_threads(threads)
    torch.set_num_interop_threads(1)
    m = onnx.load(str(path))
    return parse_contract(path, {p.key: p.value for p in m.metadata_props})


def eager_call(c: ModelContract, seed: int = 0) -> tuple[Callable[[], Any], dict[str, Any]]:
    """One call as the recognizer would make it (a window, or a stream step), and what it is."""
    torch.manual_seed(seed)
    arch = c.training.get("architecture")
    cfg = (ModelConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in arch.items()}) if arch
           else ModelConfig(window=c.window, streaming=c.kind == "stream"))
    net = GestureNet(cfg).eval()
    g = torch.Generator().manual_seed(seed)
    if c.kind == "stream":
        module: torch.nn.Module = StreamStep(net).eval()
        inputs = (torch.randn(1, c.stride, NUM_JOINTS, features.CHANNELS, generator=g),
                  torch.randn(1, c.window, cfg.d_model, generator=g), torch.randn(1, c.window, 3, generator=g))
    else:
        module = Probabilities(net).eval()
        inputs = (torch.randn(1, c.window, NUM_JOINTS, features.CHANNELS, generator=g),)

    def call() -> Any:
        with torch.inference_mode():
            return module(*inputs)

    macs = count_macs(cfg, stream_frames=c.stride if c.kind == "stream" else None)
    return call, {"kind": c.kind, "stride": c.stride, "window": c.window, "quantization": "fp32",
                  "unit": unit(c.kind, c.stride), "macs_count": macs, "torch": torch.__version__}


def main(spec: str) -> dict[str, Any]:
    """One torch variant's figures (edge.rig.bench.variant.Variant, engine torch), in this process of its own."""
    v = Variant.model_validate_json(spec)
    contract = prepare(v.model, v.threads)
    return timed(v, lambda: (None, *eager_call(contract, v.seed)))


if __name__ == "__main__":  # edge.rig.bench.variant.measure starts it: one JSON line of figures
    print(json.dumps(main(sys.argv[1])))
