"""Robust to the floor: the recognizer's validation figures under what a real rig does to the frames, measured on the
cross-validation folds' own validation sequences with the fold models (exported and quantized as shipped), run by
the shipped pipeline frame by frame.

    python -m export.robustness --cv runs/fold0 runs/fold1 --out runs/robustness.json --card models/README.md

Perturbations (each on whole sequences, in the training frame; positions are all the features read):
- yaw +-30 deg: about the vertical through the sequence's mean palm position (an operator or a sensor turned);
- tilt +-20 deg: about the operator's left-right axis through the same point (a sensor pitched on its mount);
- jitter 3 mm: independent Gaussian noise, sd 3 mm per joint, axis and frame (far above the 0.04 mm a Leap's
  filtered output carries in SHREC'21);
- 90 and 120 Hz sensors with 1 % dropped frames: the 50 Hz motion interpolated to the sensor's rate, 1 % of its
  frames deleted at random, and the stream resampled back to 50 Hz by the runtime's own Resampler;
- left hand: the mirror image of each sequence read as a left hand through edge.frames and mirrored back, LEFT and
  RIGHT swapped in the ground truth and mapped back by edge.frames.unmirror_label;
- uncorrected mirror (for reference): the mirror image with no correction, what the model saw of a live right hand
  before edge.frames existed.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import multiprocessing as mp
from dataclasses import replace
from pathlib import Path

import numpy as np

from edge import frames as sensor_frames
from edge import shrec
from edge.detect import detect_sequence
from edge.model import OnnxModel, OrtConfig
from edge.runtime.base import Sample
from edge.runtime.resample import Frame, Resampler, interpolate
from export import dataset, evaluate, onnx_export
from export import pipeline as pl

log = logging.getLogger("export.robustness")
TOLERANCE = 0.03  # detection may fall at most this far below the unperturbed figure
SEED = 14


def _rotate(seq: np.ndarray, axis: np.ndarray, deg: float) -> np.ndarray:
    """`seq` (T, 20, 7) with positions turned by `deg` about `axis` through the mean palm position."""
    a = axis / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    t = math.radians(deg)
    r = np.eye(3) + math.sin(t) * k + (1 - math.cos(t)) * k @ k  # Rodrigues
    centre = seq[:, 0, :3].astype(np.float64).mean(axis=0)
    out = seq.copy()
    out[..., :3] = ((seq[..., :3] - centre) @ r.T + centre).astype(np.float32)
    return out


def _operator_right() -> np.ndarray:
    return sensor_frames.operator_to_training() @ np.array([1.0, 0.0, 0.0])


def _jitter(seq: np.ndarray, mm: float, rng: np.random.Generator) -> np.ndarray:
    out = seq.copy()
    out[..., :3] += rng.normal(0.0, mm * 1e-3, size=seq[..., :3].shape).astype(np.float32)
    return out


def _sensor_rate(seq: np.ndarray, rate_hz: float, drop: float, rng: np.random.Generator) -> np.ndarray:
    """The 50 Hz motion as a `rate_hz` sensor with `drop` of its frames lost, back on the 50 Hz grid (Resampler)."""
    t_in = np.arange(len(seq)) * 20_000.0
    t_out = np.arange(0.0, t_in[-1], 1e6 / rate_hz)
    t_out = np.append(t_out, t_in[-1])  # the sensor's last frame lands on the file's: the same frame count
    keep = rng.random(len(t_out)) >= drop
    keep[0] = keep[-1] = True  # the stream's ends are where the file's are
    resampler, out = Resampler(shrec.FRAME_RATE_HZ), []
    for t in t_out[keep]:
        i = min(int(t // 20_000), len(seq) - 2)
        frame = interpolate(seq[i], seq[i + 1], (t - t_in[i]) / 20_000.0)
        out += [f.joints for f in resampler.push(Sample(int(round(t)), frame, 0.0)) if isinstance(f, Frame)]
    return np.stack(out)


def _mirror_image(seq: np.ndarray) -> np.ndarray:
    """The mirror image of a training-frame sequence across the operator's left-right axis (a left hand's motion)."""
    m = sensor_frames.operator_to_training()
    mirror = m @ np.diag([-1.0, 1, 1]) @ np.linalg.inv(m)
    out = seq.copy()
    out[..., :3] = (seq[..., :3].astype(np.float64) @ mirror.T).astype(np.float32)
    return out


def _left_hand(seq: np.ndarray) -> np.ndarray:
    """The recorded motion mirrored into a left hand as a desktop Leap reports it (mm), mapped back by edge.frames."""
    left = sensor_frames.sensor_frame("desktop", "left")
    device_mm = sensor_frames.sensor_frame("desktop", "right").positions_to_device(seq[..., :3])
    device_mm[..., 0] *= -1  # the right hand's motion mirrored across the operator's left-right axis: a left hand
    out = seq.copy()
    out[..., :3] = left.positions(device_mm).astype(np.float32)
    return out


def _swap(truth: tuple[shrec.Interval, ...]) -> tuple[shrec.Interval, ...]:
    return tuple(shrec.Interval(iv.start, iv.end, sensor_frames.unmirror_label(iv.label, True)) for iv in truth)


CONDITIONS = ("unperturbed", "yaw +30", "yaw -30", "tilt +20", "tilt -20", "jitter 3 mm", "90 Hz, 1 % dropped",
              "120 Hz, 1 % dropped", "left hand, mirrored back", "uncorrected mirror (reference)")


def perturb(name: str, seq: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    up = np.array([0.0, 1.0, 0.0])
    if name == "unperturbed":
        return seq
    if name.startswith("yaw"):
        return _rotate(seq, up, float(name.split()[1]))
    if name.startswith("tilt"):
        return _rotate(seq, _operator_right(), float(name.split()[1]))
    if name.startswith("jitter"):
        return _jitter(seq, 3.0, rng)
    if name.endswith("dropped"):
        return _sensor_rate(seq, float(name.split()[0]), 0.01, rng)
    if name.startswith("left"):
        return _left_hand(seq)
    return _mirror_image(seq)


def evaluate_fold(model_path: Path, val: list[dataset.Sequence]) -> dict:
    model = OnnxModel(model_path, OrtConfig())
    out = {}
    for c, name in enumerate(CONDITIONS):
        rng = np.random.default_rng(SEED + c)
        decoded, truth = {}, {}
        for s in val:
            found = detect_sequence(model, perturb(name, s.frames, rng))
            if name.startswith("left"):  # what the runtime publishes for a left hand
                found = [replace(g, label=sensor_frames.unmirror_label(g.label, True)) for g in found]
            decoded[s.id] = found
            truth[s.id] = _swap(s.intervals) if name.startswith("left") else s.intervals
        rep = evaluate.score_decoded(decoded, truth)
        summary = rep.summary()
        out[name] = {k: round(float(summary[k]), 4) for k in ("detection_rate", "false_positive_rate", "jaccard")}
        out[name]["per_class_correct"] = {r["label"]: [r["correct"], r["gestures"]] for r in rep.to_json()["per_class"]}
        log.info("%s: %s", name, {k: v for k, v in out[name].items() if k != "per_class_correct"})
    return out


def fold_model(run: Path, seqs: dict, shipped: OnnxModel, work: Path) -> tuple[Path, list[dataset.Sequence]]:
    """A CV run exported as the shipped model is (its kind and stride, fp32 -> dynamic int8), its thresholds
    learned on its own validation split at that stride, the shipped decoder settings."""
    net, info = pl.load_run(run)
    c = shipped.contract
    rule = dataset.LabelRule(**info["config"].get("rule", {}))
    fold = pl.fold_set(net, info, seqs, rule, c.stride)
    contract = onnx_export.make_contract(net, run.name, c.stride, fold["alpha"], fold["alpha"], c.decoder,
                                         {"role": "robustness", "val_ids": info["val_ids"]}, kind=c.kind)
    fp32 = onnx_export.export_fp32(net, work / f"{run.name}.onnx", contract)
    return onnx_export.quantize_dynamic(fp32, work / f"{run.name}.int8.onnx", contract), [seqs[i] for i in
                                                                                           info["val_ids"]]


def render_table(result: dict) -> str:
    folds, label = result["folds"], result.get("label")
    title = "## Robustness" + (f": {label}" if label else "") + " (validation folds, fold models, shipped pipeline)"
    lines = [title, "",
             *([f"Fold models trained with {result['recipe']}; not shipped, measured to see what training for the",
                "failing rows buys.", ""] if result.get("recipe") else []),
             "Each fold's model (trained without its validation sequences, exported as shipped: kind, stride, dynamic",
             "int8; its thresholds alpha(C) from its own validation split, the shipped decoder settings) on its validation",
             "sequences, perturbed as `export/robustness.py` says. Pass: detection within "
             f"{TOLERANCE} of the unperturbed figure, on each fold.", "",
             "| condition | " + " | ".join(f"fold {k} det. / FP / Jaccard" for k in range(len(folds)))
             + " | worst drop | |", "|---|" + "---|" * len(folds) + "---|---|"]
    for name in CONDITIONS:
        cells, drops = [], []
        for f in folds:
            r, base = f[name], f["unperturbed"]
            cells.append(f"{r['detection_rate']:.3f} / {r['false_positive_rate']:.3f} / {r['jaccard']:.3f}")
            drops.append(base["detection_rate"] - r["detection_rate"])
        worst = max(drops)
        verdict = "" if name == "unperturbed" else ("reference" if "reference" in name
                                                     else ("ok" if worst <= TOLERANCE + 1e-9 else "**fails**"))
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {worst:+.3f} | {verdict} |")
    sizes = [sum(n for _, n in f["unperturbed"]["per_class_correct"].values()) for f in folds]
    lines += ["", f"Models: {', '.join(result['models'])}; `python -m export.robustness` reproduces the table. "
              f"One gesture is {1 / min(sizes):.3f} of a fold's detection ({' and '.join(map(str, sizes))} "
              "gestures), so a drop of 0.03 is three gestures.", ""]
    return "\n".join(lines)


def write_card_section(card: Path, table: str) -> None:
    """Put the robustness section into the model card: in place of an earlier one, else before its closing line."""
    text, marker = card.read_text(), "Reproduce: `make train`"
    title = table.splitlines()[0]
    start = text.find(title + "\n")
    if start >= 0:
        ends = [e for e in (text.find("\n## ", start + 3), text.find(marker, start)) if e >= 0]
        end = min(ends) if ends else len(text)
        text = text[:start] + text[end:].lstrip("\n")
    at = text.find(marker)
    text = text[:at] + table + "\n" + text[at:] if at >= 0 else text.rstrip("\n") + "\n\n" + table
    card.write_text(text)


def _fold_task(args: tuple) -> tuple[dict, str]:
    data, run, shipped, work = args
    logging.basicConfig(level=logging.INFO, format=f"%(asctime)s {Path(run).name}: %(message)s", datefmt="%H:%M:%S")
    seqs = {s.id: s for s in dataset.load(data)}
    path, val = fold_model(Path(run), seqs, OnnxModel(shipped, OrtConfig()), work)
    log.info("fold %s: %d validation sequences, model %s", run, len(val), path)
    return evaluate_fold(path, val), f"{Path(run).name} ({len(val)} validation sequences)"


def measure(data: str | Path, cv: list[Path], shipped: Path, out: Path, card: Path | None = None,
            label: str | None = None, recipe: str | None = None) -> dict:
    """The table for every CV run in `cv`, written to `out` (JSON) and, given `card`, into the model card (a
    `label`led table for another training recipe goes in its own section). The folds run side by side, one
    process each (one ORT thread each, as the edge box runs it)."""
    tasks = [(str(data), str(run), str(shipped), out.parent / "robustness-models") for run in cv]
    with mp.get_context("spawn").Pool(min(len(tasks), 2)) as pool:
        done = pool.map(_fold_task, tasks)
    folds, models = [d[0] for d in done], [d[1] for d in done]
    result = {"folds": folds, "models": models, "tolerance": TOLERANCE, "conditions": list(CONDITIONS),
              "label": label, "recipe": recipe}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    if card is not None:
        write_card_section(card, render_table(result))
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="data/training_set")
    ap.add_argument("--cv", nargs="+", type=Path, required=True, help="cross-validation run folders")
    ap.add_argument("--shipped", type=Path, default=Path("models/gesture.int8.onnx"), help="its decoder settings")
    ap.add_argument("--out", type=Path, default=Path("runs/robustness.json"))
    ap.add_argument("--card", type=Path, default=None, help="write the table into this model card")
    ap.add_argument("--label", default=None, help="a candidate recipe's name: its own section of the card")
    ap.add_argument("--recipe", default=None, help="what that recipe changes, for the card")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s", datefmt="%H:%M:%S")
    print(render_table(measure(args.data, args.cv, args.shipped, args.out, args.card, args.label, args.recipe)))


if __name__ == "__main__":
    main()
