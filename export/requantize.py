"""Re-quantize shipped fp32 files with the current int8 recipe, give every file its probe, and measure what the
int8 files compute against fp32 on real windows, on this CPU and on the emulated VNNI-less kernel.

    python -m export.requantize --data data/training_set --sequences 1-20 --report runs/requantize.json \
        models/gesture.onnx models/gesture.stream.onnx

Each fp32 file's int8 sibling (gesture.onnx -> gesture.int8.onnx) is rewritten from it with
export.onnx_export.quantize_dynamic, keeping the old int8 file's contract except its quantization and probe; the fp32
files keep their weights and gain a probe (probe_positions): the frames where 8-bit int8 files of the same network
depart most from fp32 on the saturating kernel, the likeliest place for a CPU's arithmetic to show.
"""

from __future__ import annotations

import argparse
import json
import logging
import tempfile
import time
from pathlib import Path

import numpy as np
import onnx

from edge import cpu, features
from edge.detect import detect_sequence
from edge.model import PROBE_UNIT_M, OnnxModel, OrtConfig, Probe, encode_positions, probe_probabilities
from export import dataset, kernels, onnx_export
from export.pipeline import event_agreement

log = logging.getLogger("export.requantize")
PROBE_SEGMENT = 45  # frames per probe segment: the window (40) ends at its last frame, which the window models'
# schedule (40, 45, ...) reaches at every multiple of 5; the frames before it give the first velocity
SEARCH_STRIDE = 10  # frames between the windows searched for the probe (the emulation costs ~75 ms a window)


def int8_path(fp32: Path) -> Path:
    return fp32.with_name(fp32.name.replace(".onnx", ".int8.onnx"))


def _batched(model: OnnxModel, x: np.ndarray) -> np.ndarray:
    """One window per call, as the runtime calls it: dynamic quantization takes one activation scale per call, so
    a batch's windows would share theirs and change each other's int8 results."""
    return np.concatenate([model.infer(x[i : i + 1]) for i in range(len(x))])


def emulated_copy(int8: Path, kernel: kernels.Kernel, folder: Path) -> OnnxModel:
    """The int8 file with its s8 MatMulIntegers computed as `kernel` computes them (metadata kept), unchecked."""
    out = folder / f"{int8.stem}.{kernel}.onnx"
    onnx.save(kernels.emulate(onnx.load(str(int8)), kernel), str(out))
    return OnnxModel(out, check=False)


def saturating_model(int8: Path, folder: Path) -> OnnxModel:
    """What a VNNI-less x86 CPU computes for `int8`: this CPU's ORT when it is one (fast), else the emulation; the
    two agree to the bit (tests/export/test_int8_kernels.py)."""
    if cpu.u8s8_kernel(cpu.read_features())[1]:
        return OnnxModel(int8, check=False)
    return emulated_copy(int8, "vpmaddubsw", folder)


def _departures(ref: OnnxModel, other: OnnxModel, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ends, largest |p - fp32| per window) over one sequence's frames, at the model's own schedule (window
    models every SEARCH_STRIDE frames), for windows that a probe segment ending there can hold."""
    ff = features.frame_features(frames)
    c = ref.contract
    if c.kind == "stream":
        (a, ends), (b, _) = onnx_export.stream_probs(ref, ff), onnx_export.stream_probs(other, ff)
    else:
        ends = features.window_ends(len(ff), c.window, SEARCH_STRIDE)
        x = features.windows_at(ff, ends, c.window)
        a, b = _batched(ref, x), _batched(other, x)
    d = np.abs(a - b).max(1)
    fits = ends >= PROBE_SEGMENT
    return ends[fits], d[fits]


def probe_positions(fp32: Path, seqs: list[dataset.Sequence], folder: Path,
                    replaced: Path | None = None) -> np.ndarray:
    """(45 k, 20, 3) positions: for each of the file being replaced (if any) and the two 8-bit recipes shipped
    before (one weight scale per column, one per matrix), the PROBE_SEGMENT frames ending where it departs most
    from fp32 on the saturating kernel: where a CPU's int8 arithmetic is likeliest to show. Searched on positions
    already rounded as the probe stores them, so the reference is what was searched."""
    from onnxruntime.quantization import QuantType, quantize_dynamic

    candidates = [replaced] if replaced is not None else []
    for per_channel in (True, False):
        candidates.append(folder / f"eight-bit-{per_channel}.onnx")
        quantize_dynamic(str(fp32), str(candidates[-1]), op_types_to_quantize=["MatMul"],
                         weight_type=QuantType.QInt8, per_channel=per_channel)
    grid = {s.id: np.round(s.frames[..., :3] / PROBE_UNIT_M) * PROBE_UNIT_M for s in seqs}
    ref, picked = OnnxModel(fp32, check=False), []
    for q in candidates:
        sat = saturating_model(q, folder)
        diff, sid, end = max((float(d.max()), sid, int(e[d.argmax()])) for sid, f in grid.items()
                             for e, d in [_departures(ref, sat, f)] if len(d))
        log.info("probe segment: sequence %d frames %d-%d (%s departs %.3f there)", sid, end - PROBE_SEGMENT + 1,
                 end, q.name, diff)
        if (sid, end) not in picked:
            picked.append((sid, end))
    return np.concatenate([grid[sid][end - PROBE_SEGMENT : end] for sid, end in picked])


def make_probe(fp32: OnnxModel, positions: np.ndarray) -> Probe:
    """The probe of `positions` (segments of PROBE_SEGMENT frames) with fp32's probabilities at the window ending
    each segment."""
    c = fp32.contract
    enc = encode_positions(positions)
    ends = list(range(PROBE_SEGMENT, enc["num_frames"] + 1, PROBE_SEGMENT))
    stub = Probe(**enc, ends=ends, probabilities=[[0.0] * len(c.classes)] * len(ends))
    probs = np.clip(probe_probabilities(fp32, stub).astype(np.float64), 0.0, 1.0)
    return stub.model_copy(update={"probabilities": np.round(probs, 6).tolist()})


def add_probes(fp32: Path, int8: Path, seqs: list[dataset.Sequence], folder: Path,
               replaced: Path | None = None) -> Probe:
    """Give an fp32 file and its int8 sibling the same probe, with fp32's probabilities (export.ship, reship)."""
    ref = OnnxModel(fp32, check=False)
    probe = make_probe(ref, probe_positions(fp32, seqs, folder, replaced))
    for path in (fp32, int8):
        onnx_export.write_metadata(path, OnnxModel(path, check=False).contract.model_copy(update={"probe": probe}))
    return probe


def reship(fp32: Path, seqs: list[dataset.Sequence], folder: Path, keep_probe: bool = False) -> Path:
    """Re-quantize the int8 sibling of a shipped fp32 file from it (keeping the old int8 contract, but for its
    quantization) and probe both, the file it replaces among the probe's candidates; with `keep_probe`, the int8
    file takes the fp32 file's probe as it is (the fp32 file unchanged)."""
    int8 = int8_path(fp32)
    old = OnnxModel(int8 if int8.is_file() else fp32, check=False).contract
    replaced = None
    if int8.is_file():
        replaced = folder / f"replaced-{int8.name}"
        replaced.write_bytes(int8.read_bytes())
    onnx_export.quantize_dynamic(fp32, int8, old)
    probe = OnnxModel(fp32, check=False).contract.probe if keep_probe else None
    if probe is None:
        probe = add_probes(fp32, int8, seqs, folder, replaced)
    else:
        onnx_export.write_metadata(int8, OnnxModel(int8, check=False).contract.model_copy(update={"probe": probe}))
    log.info("%s: re-quantized (%s) from %s, probe of %d windows on both", int8, onnx_export.int8_recipe(old.kind),
             fp32, len(probe.ends))
    return int8


def probabilities(model: OnnxModel, seqs: list[dataset.Sequence]) -> np.ndarray:
    """Every window's probabilities over the sequences, at the model's stride, as the runtime computes them."""
    out = []
    for s in seqs:
        ff = features.frame_features(s.frames)
        if model.contract.kind == "stream":
            out.append(onnx_export.stream_probs(model, ff)[0])
        else:
            out.append(_batched(model, features.windows_at(ff, features.window_ends(
                len(ff), model.contract.window, model.contract.stride), model.contract.window)))
    return np.concatenate(out)


def figures(ref_probs: np.ndarray, probs: np.ndarray, ref_events: dict, events: dict) -> dict:
    """Largest probability difference, top-class agreement and event agreement (the shipped pipeline) to fp32."""
    return {"max_abs_probability": round(float(np.abs(probs - ref_probs).max()), 4),
            "top_class_agreement": round(float(np.mean(probs.argmax(1) == ref_probs.argmax(1))), 4),
            "event_agreement": round(event_agreement(ref_events, events), 4), "windows": len(probs)}


def compare(fp32: OnnxModel, other: OnnxModel, seqs: list[dataset.Sequence], ref: dict) -> dict:
    """`figures` of `other` against fp32's `ref` ({"probs", "events"}) on `seqs`."""
    decoded = {s.id: detect_sequence(other, s.frames) for s in seqs}
    return figures(ref["probs"], probabilities(other, seqs), ref["events"], decoded)


def _one_sequence(paths: dict[str, Path], seq: dataset.Sequence) -> dict[str, tuple[np.ndarray, list]]:
    """{name: (probabilities, events)} of each model on one sequence (a worker's share of `measure`)."""
    out = {}
    for name, path in paths.items():
        m = OnnxModel(path, check=False)
        out[name] = (probabilities(m, [seq]), detect_sequence(m, seq.frames))
    return out


def per_call_ms(models: dict[str, OnnxModel], calls: int = 300) -> dict[str, float]:
    """p50 ms of one call (a window, or a stream step), the models interleaved so a loaded box loads them alike."""
    inputs = {}
    for name, m in models.items():
        c, rng = m.contract, np.random.default_rng(0)
        if c.kind == "stream":
            inputs[name] = (rng.normal(size=(1, c.stride, 20, 9)).astype(np.float32),
                            rng.normal(size=(1, c.window, c.token_dim)).astype(np.float32),
                            rng.normal(size=(1, c.window, 3)).astype(np.float32))
        else:
            inputs[name] = (rng.normal(size=(1, c.window, 20, 9)).astype(np.float32),)
    times: dict[str, list[float]] = {n: [] for n in models}
    for i in range(calls + 20):
        for name, m in models.items():
            t = time.perf_counter()
            m.step(*inputs[name]) if m.contract.kind == "stream" else m.infer(*inputs[name])
            if i >= 20:
                times[name].append(time.perf_counter() - t)
    return {n: round(float(np.median(t)) * 1e3, 3) for n, t in times.items()}


def measure(fp32_path: Path, seqs: list[dataset.Sequence], folder: Path, emulate_seqs: int | None = None,
            jobs: int = 1) -> dict:
    """The int8 sibling of `fp32_path` against it: this CPU's ORT, the emulated VNNI-less kernel (on the first
    `emulate_seqs` sequences: it is slow), the pair bound, and the price per call; the sequences shared among
    `jobs` processes (each sequence is independent of the others)."""
    from concurrent.futures import ProcessPoolExecutor

    int8 = int8_path(fp32_path)
    emulated = emulated_copy(int8, "vpmaddubsw", folder).path
    sub = {s.id for s in (seqs[:emulate_seqs] if emulate_seqs else seqs)}
    work = [({"fp32": fp32_path, "int8": int8} | ({"emulated": emulated} if s.id in sub else {}), s) for s in seqs]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        done = dict(zip([s.id for s in seqs], pool.map(_one_sequence, *zip(*work))))

    def figures_of(name: str) -> dict:
        ids = [s.id for s in seqs if name in done[s.id]]
        probs = {n: np.concatenate([done[i][n][0] for i in ids]) for n in ("fp32", name)}
        return figures(probs["fp32"], probs[name], {i: done[i]["fp32"][1] for i in ids},
                       {i: done[i][name][1] for i in ids})

    real = OnnxModel(int8, check=False)
    out = {"file": int8.name, "quantization": real.contract.quantization, "this_cpu": figures_of("int8"),
           "emulated_vpmaddubsw": figures_of("emulated")}
    bounds = kernels.pair_bounds(onnx.load(str(int8)))
    out["pair_bounds"] = {"matmuls": len(bounds), "can_saturate": sum(b.saturates for b in bounds),
                          "largest_pair_sum": max((b.adjacent_high for b in bounds), default=0),
                          "smallest_pair_sum": min((b.adjacent_low for b in bounds), default=0)}
    out["ms_per_call"] = per_call_ms({"fp32": OnnxModel(fp32_path, OrtConfig(), check=False),
                                      "int8": OnnxModel(int8, OrtConfig(), check=False)})
    return out


def _ids(text: str) -> list[int]:
    """'1-20' or '9,18' (or both: '1-6,9')."""
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += range(int(a), int(b or a) + 1)
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("fp32", type=Path, nargs="+", help="shipped fp32 files")
    ap.add_argument("--data", default="data/training_set")
    ap.add_argument("--sequences", default="1-20", help="SHREC'21 ids to measure on: a-b, a,b")
    ap.add_argument("--emulate-sequences", type=int, default=None, help="measure the emulation on the first N")
    ap.add_argument("--measure-only", action="store_true", help="measure the int8 files as they are")
    ap.add_argument("--keep-probe", action="store_true",
                    help="give the int8 file the fp32 file's probe as it is (no search; the fp32 file unchanged)")
    ap.add_argument("--report", type=Path, default=Path("runs/requantize.json"))
    ap.add_argument("--jobs", type=int, default=1, help="processes to share the sequences among")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s", datefmt="%H:%M:%S")
    wanted = set(_ids(args.sequences))
    seqs = [s for s in dataset.load(args.data) if s.id in wanted]
    report = {"sequences": sorted(wanted), "files": []}
    with tempfile.TemporaryDirectory() as tmp:
        if not args.measure_only:
            for f in args.fp32:
                reship(f, seqs, Path(tmp), args.keep_probe)
        for f in args.fp32:
            report["files"].append(measure(f, seqs, Path(tmp), args.emulate_sequences, args.jobs))
            log.info("%s", json.dumps(report["files"][-1]))
    args.report.parent.mkdir(parents=True, exist_ok=True)
    args.report.write_text(json.dumps(report, indent=1))
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
