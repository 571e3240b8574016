"""Build the shipped models and their model card (models/README.md) from cross-validation runs and a final run."""

from __future__ import annotations

import json
import logging
import shutil
from pathlib import Path

import numpy as np

from edge import bench, vocabulary
from edge.decoder import DecoderConfig
from edge.model import OrtConfig, file_sha256
from export import dataset, evaluate, pipeline as pl

log = logging.getLogger("export.card")


def latency_ms(path: Path) -> dict:
    """Single-window latency on one intra-op thread, the edge box's setting (edge.bench measures it the same way)."""
    return bench.window_latency(path, OrtConfig(intra_op_threads=1), n=400)


def build_and_write(args) -> dict:
    seqs = {s.id: s for s in dataset.load(args.data)}
    rule = dataset.LabelRule()
    runs = [pl.load_run(r) for r in args.cv]
    folds = [pl.fold_set(net, info, seqs, rule) for net, info in runs]
    W = runs[0][0].cfg.window
    cv = _cached_cv(Path(args.report).parent / "cv.json", args.cv, folds, W)
    decoder = DecoderConfig(**cv["decoder"])
    # The validation figure: the first CV model, exported and quantized, run by the shipped pipeline on its split.
    net0, info0 = runs[0]
    val0 = [seqs[i] for i in info0["val_ids"]]
    calib0 = pl.calibration_windows(net0, [seqs[i] for i in info0["train_ids"] if i in seqs])
    work = Path(args.report).parent / "export-fold0"
    exp0 = pl.export_models(net0, info0, folds[0]["alpha"], decoder, work, "fold0", calib0, {"role": "validation"})
    truth0 = {s.id: s.intervals for s in val0}
    variants = {}
    for kind in ("fp32", "dynamic", "static"):
        decoded = pl.detect_all(exp0[kind], val0)
        rep = evaluate.score_decoded(decoded, truth0)
        variants[kind] = {"decoded": decoded, "report": rep, "latency_ms": latency_ms(exp0[kind]),
                          "bytes": exp0[kind].stat().st_size}
    agreement0 = {k: pl.event_agreement(variants["fp32"]["decoded"], variants[k]["decoded"])
                  for k in ("dynamic", "static")}
    # Ship the int8 variant that stays closest to fp32 (events identical on validation): a gain in one split's
    # Jaccard from a variant that moves many events is noise we would be shipping. Ties go to the faster one.
    ship = max(("dynamic", "static"), key=lambda k: (round(agreement0[k], 2), -variants[k]["latency_ms"]["p50"]))
    # The shipped model: trained on every sequence; its thresholds are the folds' mean alpha(C), since a model
    # trained on all 108 has no validation windows of its own to learn them on.
    net_f, info_f = pl.load_run(args.final) if args.final else runs[0]
    alpha = np.mean([f["alpha"] for f in folds], axis=0) if args.final else folds[0]["alpha"]
    all_train = [seqs[i] for i in info_f["train_ids"] if i in seqs]  # real ones: calibrate on real hands
    calib = pl.calibration_windows(net_f, all_train)
    exp = pl.export_models(net_f, info_f, alpha, decoder, work / "final", "gesture", calib,
                           {"role": "shipped", "thresholds_from": "mean alpha(C) of the CV folds" if args.final
                            else "alpha(C) on this model's validation split"})
    for k, f in enumerate(folds):
        dataset.write_split_folder(args.data, f["val_ids"], Path("data/splits") / f"fold{k}-val")
    args.out.mkdir(parents=True, exist_ok=True)
    shutil.copy(exp["fp32"], args.out / "gesture.onnx")
    shutil.copy(exp[ship], args.out / "gesture.int8.onnx")
    cv_val = [seqs[i] for f in folds for i in f["val_ids"]]
    final_agree = pl.event_agreement(pl.detect_all(args.out / "gesture.onnx", cv_val),
                                     pl.detect_all(args.out / "gesture.int8.onnx", cv_val))
    summary = {
        "cv": {k: v for k, v in cv.items() if k != "top_trials"} | {"top_trials": cv["top_trials"][:5]},
        "validation_fold0": {k: pl.report_dict(v["report"]) | {"latency_ms": v["latency_ms"], "bytes": v["bytes"]}
                             for k, v in variants.items()},
        "int8_vs_fp32_event_agreement_fold0": agreement0,
        "shipped_quantization": ship,
        "parity_max_abs_fold0": exp0["parity_max_abs"],
        "parity_max_abs_shipped": exp["parity_max_abs"],
        "shipped_int8_vs_fp32_event_agreement": final_agree,
        "alpha": [float(a) for a in alpha],
        "decoder": decoder.model_dump(),
        "val_ids": [f["val_ids"] for f in folds],
        "final_train_ids": info_f["train_ids"],
        "files": {n: {"bytes": (args.out / n).stat().st_size, "sha256": file_sha256(args.out / n)}
                  for n in ("gesture.onnx", "gesture.int8.onnx")},
        "training": {"params": info_f["params"], "macs": info_f["macs"], "epochs": info_f["config"]["epochs"]},
    }
    Path(args.report).parent.mkdir(parents=True, exist_ok=True)
    Path(args.report).write_text(json.dumps(summary, indent=1, default=str))
    (args.out / "README.md").write_text(render(summary, variants, cv, ship))
    log.info("wrote %s and %s", args.out / "README.md", args.report)
    return summary


def _cached_cv(path: Path, runs: list[Path], folds: list[dict], window: int) -> dict:
    """The cross-validation (minutes of decoder search) is reused while its runs' weights are unchanged."""
    stamp = {str(r): (Path(r) / "model.pt").stat().st_mtime for r in runs}
    if path.is_file():
        cached = json.loads(path.read_text())
        if cached.get("stamp") == stamp:
            log.info("reusing the cross-validation in %s", path)
            return cached["cv"]
    log.info("cross-validating decoder settings over %d folds", len(folds))
    cv = pl.cross_validate(folds, window)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"stamp": stamp, "cv": cv}, default=str))
    return cv


def _rates(r: dict) -> str:
    d = r.get("delay") or {}
    delay = f"{d['frames_median']:.0f} fr / {d['ms_median']:.0f} ms" if d.get("count") else "-"
    return (f"{r['detection_rate']:.3f} | {r['false_positive_rate']:.3f} | {r['misclassification_rate']:.3f} | "
            f"{r['jaccard']:.3f} | {delay}")


def render(s: dict, variants: dict, cv: dict, ship: str) -> str:
    head = "| | detection | false pos. | misclass. | Jaccard | median delay |\n|---|---|---|---|---|---|"
    lines = ["# gesturelink gesture recognizer: model card", "",
             "S-GCN over the 20-joint hand in each frame, then a 6-layer, 8-head transformer across the frames of a",
             "40-frame window (0.8 s at 50 Hz), mean pooling, 18-way softmax (17 SHREC'21 gestures + no gesture).",
             f"{s['training']['params']:,} parameters, {s['training']['macs'] / 1e6:.1f} M multiply-adds per window, "
             f"a window every {pl.STRIDE} frames.", "",
             "Data: SHREC'21 training set, revised annotations (Caputo et al., Computers & Graphics 99, 2021); ",
             "sequence 64's `TAP;1135;162` repaired to 1135;1162. The test half (109-180) was never used.", "",
             "## Files", "", "| file | bytes | sha256 |", "|---|---|---|"]
    for name, f in s["files"].items():
        lines.append(f"| {name} | {f['bytes']:,} | `{f['sha256']}` |")
    lines += ["", f"`gesture.int8.onnx` is the {ship} int8 variant (the one whose validation events agree most with fp32).",
              "", "## Splits", ""]
    for k, ids in enumerate(s["val_ids"]):
        lines.append(f"- fold {k} validation ({len(ids)} sequences, id % 4 == {k}): {', '.join(map(str, ids))}")
    real = [i for i in s["final_train_ids"] if i < 10_000]
    extra = len(s["final_train_ids"]) - len(real)
    lines += [f"- shipped model trained on {len(real)} SHREC'21 sequences"
              + (f" and {extra} synthetic ones (edge.synth, ids from 10001)" if extra else ""), "",
              "## Validation (fold 0), official SHREC'21 protocol, the shipped pipeline frame by frame", "", head]
    for k in ("fp32", "dynamic", "static"):
        v = s["validation_fold0"][k]
        lines.append(f"| {k} ({v['bytes']:,} B, {v['latency_ms']['p50']:.2f} / {v['latency_ms']['p99']:.2f} ms "
                     f"p50/p99) | {_rates(v)} |")
    lines += ["", "## Published thresholds alone vs our decoder (validation, window probabilities from torch)", "",
              head]
    for k, r in enumerate(cv["published"]):
        lines.append(f"| fold {k}: alpha(C), one event per run of windows | {_rates(r)} |")
    for k, r in enumerate(cv["tuned_on_other_fold"]):
        lines.append(f"| fold {k}: our decoder, tuned on the other fold(s) | {_rates(r)} |")
    lines += ["", f"Decoder (cross-validated, shipped in the metadata): `{json.dumps(s['decoder'])}`", "",
              "## Per class (fold 0 validation, shipped quantization)", "",
              "| class | category | n | correct | missed | misclassified | false pos. | Jaccard |",
              "|---|---|---|---|---|---|---|---|"]
    for row in s["validation_fold0"][ship]["per_class"]:
        jac = "-" if row["jaccard"] is None else f"{row['jaccard']:.2f}"
        lines.append(f"| {row['label']} | {vocabulary.category(row['label'])} | {row['gestures']} | {row['correct']} | "
                     f"{row['missed']} | {row['misclassified']} | {row['false_positives']} | {jac} |")
    lines += ["", "## Thresholds", "", "alpha(C), the published rule (mean probability of correctly predicted",
              "validation windows); the runtime applies alpha(C) x `decoder.threshold_scale`.", "",
              "| class | alpha |", "|---|---|"]
    for name, a in zip(vocabulary.GESTURE_NAMES, s["alpha"]):
        lines.append(f"| {name} | {a:.3f} |")
    lines += ["", "## Parity", "",
              f"- torch vs ORT fp32, max abs probability difference: {s['parity_max_abs_shipped']:.2e} (shipped), "
              f"{s['parity_max_abs_fold0']:.2e} (fold 0)",
              f"- int8 vs fp32 event agreement (fold 0 validation): dynamic {s['int8_vs_fp32_event_agreement_fold0']['dynamic']:.3f},"
              f" static {s['int8_vs_fp32_event_agreement_fold0']['static']:.3f}",
              f"- shipped int8 vs fp32 event agreement on the CV validation sequences: "
              f"{s['shipped_int8_vs_fp32_event_agreement']:.3f}", "",
              "Reproduce: `make train` (see the README for the commands it runs).", ""]
    return "\n".join(lines)
