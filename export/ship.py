"""Shipping: from trained runs to the files in models/ and the figures the model card (export.card) renders.

Two kinds of model are exported from the same final network:
- the stream models, shipped as `gesture.stream.onnx` / `gesture.stream.int8.onnx`: a decision every
  `STREAM_STRIDE` frames, each frame's graph convolution computed once and cached (export.model.StreamStep);
- the window models: a whole window every `STRIDE` frames, the published schedule, the reference the stream models
  are checked against (kept beside the report, not shipped).
The runtime's default, `gesture.int8.onnx` / `gesture.onnx`, stays the first release's window model until a stream
model beats it on the demo's task too (the card says where it stands); its card is export/card_first_release.md.
Each kind has its own decoder settings, cross-validated at its own stride, and its own thresholds alpha(C) (the
mean probability of correct validation windows at that stride). Every figure is the shipped pipeline (the
Recognizer, frame by frame) running a fold's model, exported and quantized as shipped, on that fold's validation
split; the rows go into the card and into the shipped files' metadata (`training.validation`), where
`gesturelink benchmark` reads them.

    python -m export.ship --data data/training_set --cv runs/fold0 runs/fold1 --final runs/all --out models
"""

from __future__ import annotations

import argparse
import json
import logging
import shutil
from pathlib import Path

import numpy as np

from edge.decoder import DecoderConfig
from edge.model import OnnxModel, file_sha256
from export import card, dataset, evaluate, onnx_export, pipeline as pl, requantize

log = logging.getLogger("export.ship")
KINDS = (("window", pl.STRIDE), ("stream", pl.STREAM_STRIDE))  # the window first: the stream files carry both rows
FILES = {"stream": ("gesture.stream.onnx", "gesture.stream.int8.onnx")}  # what goes into models/, per kind


def export_pair(net, info: dict, kind: str, stride: int, alpha, decoder: DecoderConfig, work: Path, name: str,
                extra: dict) -> dict[str, Path]:
    """fp32 and dynamic int8 (export.onnx_export.quantize_dynamic) of one network as `kind`."""
    training = {"data": "SHREC'21 training set, revised annotations (Caputo et al. 2021)",
                "train_ids": info["train_ids"], "val_ids": info["val_ids"], "epochs": info["config"]["epochs"],
                "seed": info["config"]["seed"], "git_revision": onnx_export.git_revision()} | extra
    contract = onnx_export.make_contract(net, name, stride, alpha, alpha, decoder, training, kind=kind)
    fp32 = onnx_export.export_fp32(net, work / f"{name}.onnx", contract)
    return {"fp32": fp32, "int8": onnx_export.quantize_dynamic(fp32, work / f"{name}.int8.onnx", contract)}


def validation_rows(runs, folds: list[dict], seqs: dict, kind: str, stride: int, decoder: DecoderConfig,
                    work: Path) -> tuple[list[dict], dict]:
    """Each fold's model exported as `kind` (fp32 and int8), run by the shipped pipeline on its validation split:
    official metrics and reaction times per category; and the decodings (for agreement and the card)."""
    rows, decoded_all = [], {}
    for k, ((net, info), f) in enumerate(zip(runs, folds)):
        exp = export_pair(net, info, kind, stride, f["alpha"], decoder, work, f"fold{k}-{kind}{stride}",
                          {"role": "validation"})
        val = [seqs[i] for i in info["val_ids"]]
        truth = {s.id: s.intervals for s in val}
        for q, path in exp.items():
            decoded = pl.detect_all(path, val)
            rep = evaluate.score_decoded(decoded, truth)
            s = rep.summary()
            rows.append({"model": kind, "stride": stride, "quantization": q, "fold": k,
                         "gestures": rep.gestures, "detection_rate": round(s["detection_rate"], 4),
                         "false_positive_rate": round(s["false_positive_rate"], 4),
                         "jaccard": round(s["jaccard"], 4), "reaction_ms": evaluate.reaction_ms(rep, decoded),
                         "per_class": pl.report_dict(rep)["per_class"], "bytes": path.stat().st_size})
            decoded_all[(k, q)] = decoded
            log.info("fold %d %s stride %d %s: det %.3f fp %.3f jaccard %.3f", k, kind, stride, q,
                     s["detection_rate"], s["false_positive_rate"], s["jaccard"])
    return rows, decoded_all


def ship(data: str | Path, cv_runs: list[Path], final: Path | None, out: Path, report: Path,
         splits: Path = Path("data/splits")) -> dict:
    """From the CV runs (and the final run, trained on everything) to out/gesture*.onnx and out/README.md (the
    model card), with the pipeline's figures written to `report` and each fold's validation sequences to
    splits/fold<k>-val (what the README's detect and score examples read)."""
    seqs = {s.id: s for s in dataset.load(data)}
    runs = [pl.load_run(r) for r in cv_runs]
    rule = dataset.LabelRule(**runs[0][1]["config"].get("rule", {}))
    W = runs[0][0].cfg.window
    net_f, info_f = pl.load_run(final) if final else runs[0]
    work = Path(report).parent / "export"
    out.mkdir(parents=True, exist_ok=True)
    summary: dict = {"kinds": {}, "validation": [], "val_ids": [], "final_train_ids": info_f["train_ids"],
                     "training": {"params": info_f["params"], "macs": info_f["macs"],
                                  "epochs": info_f["config"]["epochs"], "architecture": net_f.cfg.to_dict(),
                                  "augment": info_f["config"].get("augment"), "rule": info_f["config"].get("rule"),
                                  "fine_tuned_from": _first_stage(info_f["config"])}}
    exported: dict[str, dict[str, Path]] = {}
    for kind, stride in KINDS:
        folds = [pl.fold_set(net, info, seqs, rule, stride) for net, info in runs]
        mean_alpha = np.mean([f["alpha"] for f in folds], axis=0)
        # the operators' probabilities from the shipped network, thresholded by the folds' mean alpha; computed
        # only when the search runs (a cached cross-validation does not need them)
        operators = lambda: [pl.operator_set(net_f, mean_alpha, stride)]  # noqa: E731
        cv = _cached_cv(Path(report).parent / f"cv-{kind}{stride}.json", cv_runs, folds, W, stride, operators)
        decoder = DecoderConfig(**cv["decoder"])
        rows, decoded = validation_rows(runs, folds, seqs, kind, stride, decoder, work)
        # The shipped model: trained on every sequence; its thresholds are the folds' mean alpha(C), since a model
        # trained on all 108 has no validation windows of its own to learn them on.
        alpha = mean_alpha if final else folds[0]["alpha"]
        agreement = [pl.event_agreement(decoded[(k, "fp32")], decoded[(k, "int8")]) for k in range(len(folds))]
        summary["validation"] += rows
        summary["val_ids"] = [f["val_ids"] for f in folds]
        summary["kinds"][kind] = {
            "stride": stride, "decoder": decoder.model_dump(), "alpha": [float(a) for a in alpha],
            "cv": {k: v for k, v in cv.items() if k != "top_trials"} | {"top_trials": cv["top_trials"][:5]},
            "int8_vs_fp32_event_agreement": agreement}
        # the rows travel in the shipped files too (benchmark reads them; per-class detail stays in the card)
        brief = [{k: v for k, v in r.items() if k != "per_class"} for r in summary["validation"]]
        exported[kind] = export_pair(net_f, info_f, kind, stride, alpha, decoder, work / "final", f"gesture-{kind}",
                                     {"role": "shipped", "thresholds_from": "mean alpha(C) of the CV folds" if final
                                      else "alpha(C) on this model's validation split", "validation": brief})
        # the load-time check's probe (edge.model.Probe), from the validation sequences of the folds
        requantize.add_probes(exported[kind]["fp32"], exported[kind]["int8"],
                              [seqs[i] for f in folds for i in f["val_ids"]], work)
        for q, name in zip(("fp32", "int8"), FILES.get(kind, ())):
            shutil.copy(exported[kind][q], out / name)
    for k, f in enumerate(folds):
        dataset.write_split_folder(data, f["val_ids"], Path(splits) / f"fold{k}-val")
    summary["parity"] = parity(net_f, exported, [seqs[i] for f in folds for i in f["val_ids"]][:6])
    summary["files"] = {n: {"bytes": (out / n).stat().st_size, "sha256": file_sha256(out / n)}
                        for names in FILES.values() for n in names}
    Path(report).parent.mkdir(parents=True, exist_ok=True)
    Path(report).write_text(json.dumps(summary, indent=1, default=str))
    (out / "README.md").write_text(card.render(summary, first_release=True))
    log.info("wrote %s and %s", out / "README.md", report)
    return summary


def _first_stage(config: dict) -> dict | None:
    """A fine-tuned run's first stage (export.reproduce.fine_tune_config): its epochs, and the second stage's
    settings; None for a run trained from scratch."""
    if not config.get("init"):
        return None
    first = json.loads((Path(config["init"]) / "train.json").read_text())["config"]
    return {"run": config["init"], "epochs": first["epochs"], "augment": first.get("augment"), "lr": config["lr"],
            "hard_negatives": config.get("hard_negatives"), "hard_negative_frames": config.get("hard_negative_frames"),
            "extra_data": config.get("extra_data")}


def parity(net, exported: dict[str, dict[str, Path]], seqs: list[dataset.Sequence]) -> dict:
    """The shipped files against each other and torch, on real validation streams: the stream models step by
    step (tokens cached) against the window models' whole windows at the stream's stride, and fp32 against torch."""
    import torch

    from edge import features

    W, S = net.cfg.window, pl.STREAM_STRIDE
    models = {(kind, q): OnnxModel(p) for kind, pair in exported.items() for q, p in pair.items()}
    worst = {"stream fp32 vs window fp32": 0.0, "stream int8 vs window int8": 0.0, "stream fp32 vs torch": 0.0,
             "stream int8 vs stream fp32": 0.0}
    argmax_same, windows = 0, 0
    for s in seqs:
        ff = features.frame_features(s.frames)
        got = {q: onnx_export.stream_probs(models["stream", q], ff)[0] for q in ("fp32", "int8")}
        ends = features.window_ends(len(ff), W, S)
        x = features.windows_at(ff, ends, W)
        ref = {q: np.concatenate([models["window", q].infer(x[i : i + 256]) for i in range(0, len(x), 256)])
               for q in ("fp32", "int8")}
        with torch.no_grad():
            eager = np.concatenate([torch.softmax(net(torch.from_numpy(x[i : i + 256])), -1).numpy()
                                    for i in range(0, len(x), 256)])
        for key, a, b in (("stream fp32 vs window fp32", got["fp32"], ref["fp32"]),
                          ("stream int8 vs window int8", got["int8"], ref["int8"]),
                          ("stream fp32 vs torch", got["fp32"], eager),
                          ("stream int8 vs stream fp32", got["int8"], got["fp32"])):
            worst[key] = max(worst[key], float(np.abs(a - b).max()))
        argmax_same += int((got["int8"].argmax(1) == got["fp32"].argmax(1)).sum())
        windows += len(ends)
    return {"max_abs_probability": worst, "int8_argmax_agrees_with_fp32": argmax_same / max(windows, 1),
            "windows": windows, "sequences": [s.id for s in seqs]}


def _cached_cv(path: Path, runs: list[Path], folds: list[dict], window: int, stride: int, extra) -> dict:
    """The cross-validation (minutes of decoder search) is reused while its runs' weights are unchanged. `extra()`
    gives the search's extra sets (pipeline.cross_validate), asked for only when the search runs."""
    stamp = {str(r): (Path(r) / "model.pt").stat().st_mtime for r in runs} | {"search": evaluate.SEARCH_VERSION}
    if path.is_file():
        cached = json.loads(path.read_text())
        if cached.get("stamp") == stamp:
            log.info("reusing the cross-validation in %s", path)
            return cached["cv"]
    log.info("cross-validating decoder settings at stride %d over %d folds", stride, len(folds))
    cv = pl.cross_validate(folds, window, stride, extra())
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"stamp": stamp, "cv": cv}, default=str))
    return cv


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default="data/training_set")
    ap.add_argument("--cv", nargs="+", type=Path, required=True, help="cross-validation run folders")
    ap.add_argument("--final", type=Path, help="the run trained on every sequence (default: ship the first CV run)")
    ap.add_argument("--out", type=Path, default=Path("models"))
    ap.add_argument("--report", type=Path, default=Path("runs/pipeline.json"))
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s", datefmt="%H:%M:%S")
    ship(args.data, args.cv, args.final, args.out, args.report)


if __name__ == "__main__":
    main()
