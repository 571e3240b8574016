"""The arithmetic limit: a model's multiply-adds over this box's single-core matrix-product rate, both measured in
the same run. No implementation of the model can be faster on one core than its multiply-adds at the rate the
BLAS reaches on a large dense product (fp32; an int8 kernel can beat it, which the ratio then shows).

- the rate: numpy float32 N x N matmuls in a process of its own, BLAS and OpenMP held to one thread by their
  environment variables (they are read once, at import) and the process pinned to one core;
- the multiply-adds: counted from the ONNX graph as ONNX Runtime runs it (one call profiled; each MatMul-like node's
  output size times its inner dimension, attention products included), so a window file and a stream step are each
  counted for what they compute. The contract's training["macs"] (the exporter's count) is reported beside it
  when the file carries one.

    python -m edge.rig.bench.limit 512 30      (prints the rate as JSON; what `matmul_rate` runs)
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ONE_THREAD = {k: "1" for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")}
# ONNX Runtime's matrix products, float and quantized; the first input is the activation (A in A x B)
MATMUL_OPS = {"MatMul", "FusedMatMul", "Gemm", "FusedGemm", "MatMulInteger", "MatMulIntegerToFloat",
              "DynamicQuantizeMatMul", "QLinearMatMul"}


def matmul_rate(n: int = 512, repeats: int = 30, timeout_s: float = 60.0) -> dict[str, Any]:
    """GFLOP/s (2 n^3 per product) of one core: the best and the median of `repeats` products after a warm-up."""
    env = {**os.environ, **ONE_THREAD}
    done = subprocess.run([sys.executable, "-m", "edge.rig.bench.limit", str(n), str(repeats)], env=env,
                          capture_output=True, text=True, timeout=timeout_s, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _rate(n: int, repeats: int) -> dict[str, Any]:
    import numpy as np

    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    rng = np.random.default_rng(0)
    a, b = (rng.standard_normal((n, n), dtype=np.float32) for _ in range(2))
    for _ in range(3):
        a @ b
    s = []
    for _ in range(repeats):
        t = time.perf_counter()
        a @ b
        s.append(time.perf_counter() - t)
    flops = 2.0 * n**3
    return {"n": n, "repeats": repeats, "gflops_best": flops / min(s) / 1e9,
            "gflops_median": flops / float(np.median(s)) / 1e9, "threads": "1 (" + ", ".join(ONE_THREAD) + ")"}


def graph_macs(path: Path) -> int:
    """Multiply-adds of one call of the model (a window, or a stream step), from one profiled ONNX Runtime run."""
    import onnxruntime as ort

    from edge.rig.bench.latency import model_call
    from edge.model import OnnxModel

    with tempfile.TemporaryDirectory() as tmp:
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.enable_profiling = True
        opts.profile_file_prefix = str(Path(tmp) / "profile")
        model = OnnxModel(path)  # the contract and the graph check; the profiled session runs the same file
        model.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        model_call(model)()
        events = json.loads(Path(model.session.end_profiling()).read_text())
    return sum(_node_macs(e["args"]) for e in events
               if e.get("cat") == "Node" and e["name"].endswith("_kernel_time")
               and e["args"].get("op_name") in MATMUL_OPS)


def _node_macs(args: dict[str, Any]) -> int:
    """A matrix product's multiply-adds: each output element is a dot product over the inner dimension K. The
    profile lists the activation's shape (weights are initializers, not listed): K is its size over the output's
    rows, which holds whether A is transposed or not."""
    a = next(iter(args["input_type_shape"][0].values()))
    out = next(iter(args["output_type_shape"][0].values()))
    size_a, size_out = _prod(a), _prod(out)
    if not out or not size_out:
        return 0
    k = size_a * out[-1] // size_out if len(a) == len(out) else a[-1]
    return size_out * k


def _prod(shape: list[int]) -> int:
    p = 1
    for d in shape:
        p *= d
    return p


if __name__ == "__main__":
    print(json.dumps(_rate(int(sys.argv[1]), int(sys.argv[2]))))
