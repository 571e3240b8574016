"""The two realism figures for the synthetic hands (edge/synth), as one JSON report and printed tables.

    python -m export.synthetic_check --skip-train      # figure 1 only: seconds
    python -m export.synthetic_check                   # both: the synthetic-only training takes ~15 min on 2 cores

1. Detection: the shipped model over fresh synthetic sequences, run by the shipped pipeline (edge.detect: frame by
   frame through the runtime's recognizer and decoder) and scored by the official protocol (edge.scoring). Any seed
   is fresh, because export.train never reads synthetic data; the seed is recorded. Target: detection >= 0.85,
   false positives <= 0.15 (reported, not asserted).
2. Realism: a model trained on synthetic streams only, scored on the real validation split (fold 0: id % 4 == 0) by
   the trainer's own event-level evaluation (export.train.evaluate_validation: alpha(C) learned on that split as
   published, the default decoder). A real-data run on the same split (--reference) is shown beside it.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from pydantic import Field

from edge import detect, scoring, shrec
from edge.config import Config, load
from edge.errors import GesturelinkError, InputError
from edge.model import OnnxModel
from edge.synth.dataset import write_dataset
from export.train import TrainConfig, train

log = logging.getLogger("export.synthetic_check")

TARGET_DETECTION = 0.85  # the shipped model should find the synthetic gestures about as well as real ones
TARGET_FALSE_POSITIVES = 0.15
_TRAIN = TrainConfig()  # the trainer's own defaults, so the caps below are not configured twice


class CheckConfig(Config):
    """What the check runs on and where it writes; every field is also a flag (--detect-seed, ...)."""

    model: Path = Field(Path("models/gesture.int8.onnx"), description="the shipped ONNX model (figure 1)")
    data: Path = Field(Path("data/training_set"), description="real SHREC'21 training folder; figure 2 validates "
                       "on its fold 0")  # fmt: skip
    out: Path = Field(Path("runs/synthetic-check.json"), description="the JSON report")
    work: Path = Field(Path("runs/synthetic-check"), description="folder for the generated data and submission; "
                       "its synthetic sequences are replaced on every run")  # fmt: skip
    run: Path = Field(Path("runs/synth-only"), description="the synthetic-only training run's folder (figure 2)")
    detect_sequences: int = Field(20, ge=1, description="synthetic sequences for figure 1")
    detect_seed: int = Field(2027, description="seed of figure 1's sequences; fresh, since training never uses "
                             "synthetic data")  # fmt: skip
    synth_sequences: int = Field(108, ge=1, description="synthetic training sequences for figure 2 (108: as many "
                                 "as the real training set)")  # fmt: skip
    synth_seed: int = Field(1000, description="seed of figure 2's synthetic training sequences")
    epochs: int = Field(8, ge=1, description="epochs of the synthetic-only training")
    class_cap: int = Field(_TRAIN.class_cap, ge=1, description="training windows per gesture class per epoch "
                           "(lower only for a smoke run)")  # fmt: skip
    no_gesture_windows: int = Field(_TRAIN.no_gesture_windows, ge=1, description="'no gesture' training windows "
                                    "per epoch (lower only for a smoke run)")  # fmt: skip
    reference: Path = Field(Path("runs/fold0/train.json"), description="a real-data training run on the same "
                            "split, shown beside figure 2 when the file exists")  # fmt: skip
    skip_train: bool = Field(False, description="figure 1 only")


# ---- figure 1: the shipped model on fresh synthetic sequences ------------------------------------------------------


def detection_figure(cfg: CheckConfig) -> tuple[dict, scoring.Report]:
    """Generate, detect with the shipped pipeline, score; the report's JSON part and the scorer's report."""
    model = OnnxModel(cfg.model)  # loaded first: a missing model fails before anything is generated or trained
    folder = cfg.work / "detect"
    log.info("Writing %d synthetic sequences (seed %d) to %s", cfg.detect_sequences, cfg.detect_seed, folder)
    made = write_dataset(folder, cfg.detect_sequences, cfg.detect_seed, force=True)
    submission, delays = cfg.work / "detect-submission.txt", cfg.work / "detect-delays.json"
    log.info("Detecting with %s (%s) -> %s", cfg.model, model.contract.model_id, submission)
    detect.detect_folder(folder, cfg.model, submission, delays)
    reported, rate = scoring.read_delays(delays)
    truth = shrec.read_annotations(shrec.find_annotations(folder))
    report = scoring.score(shrec.read_submission(submission), truth, reported, rate)
    doc = {
        "model": str(cfg.model), "model_id": model.contract.model_id, "model_sha256": model.sha256,
        "data": {"folder": str(folder), "seed": made_seed(folder), "sequences": made.sequences,
                 "gestures": made.gestures, "frames": made.frames, "dropped_frames": made.dropped_frames},
        "submission": str(submission), "delays": str(delays),
        "targets": {"detection_rate_min": TARGET_DETECTION, "false_positive_rate_max": TARGET_FALSE_POSITIVES},
        "meets": {"detection_rate": report.detection_rate >= TARGET_DETECTION,
                  "false_positive_rate": report.false_positive_rate <= TARGET_FALSE_POSITIVES},
        "score": report.to_json(),
    }  # fmt: skip
    return doc, report


def made_seed(folder: Path) -> int:
    """The seed as the generator recorded it in the folder's manifest (what the data really came from)."""
    return int(json.loads((folder / "synth.json").read_text())["seed"])


# ---- figure 2: a synthetic-only model on the real validation split --------------------------------------------------


def realism_figure(cfg: CheckConfig) -> dict:
    """Train on synthetic streams only with the project's trainer, validating on the real fold 0; its best epoch."""
    folder = cfg.work / "train"
    log.info("Writing %d synthetic training sequences (seed %d) to %s", cfg.synth_sequences, cfg.synth_seed, folder)
    made = write_dataset(folder, cfg.synth_sequences, cfg.synth_seed, force=True)
    # val_data: every synthetic sequence trains, and validation is the real split the real-data runs use.
    # One thread: this box runs other trainings beside it, and two-thread torch stalls when a core is taken.
    tc = TrainConfig(data=str(folder), val_data=str(cfg.data), folds=4, fold=0, out=str(cfg.run), epochs=cfg.epochs,
                     threads=1, class_cap=cfg.class_cap, no_gesture_windows=cfg.no_gesture_windows)  # fmt: skip
    log.info("Training on synthetic data only -> %s (%d epochs, validation: fold 0 of %s)", cfg.run, cfg.epochs,
             cfg.data)  # fmt: skip
    summary = train(tc)
    if summary["best"] is None:
        # the last epoch is always validated, so no best means an empty split
        raise InputError(cfg.data, "no validation sequences (no id % 4 == 0), so figure 2 has nothing to score")
    return {
        "train_data": {"folder": str(folder), "seed": made_seed(folder), "sequences": made.sequences,
                       "gestures": made.gestures, "frames": made.frames},
        "run": str(cfg.run), "train_json": str(cfg.run / "train.json"), "epochs": cfg.epochs,
        "validation": {"data": str(cfg.data), "folds": 4, "fold": 0, "ids": summary["val_ids"]},
        "evaluation": "export.train.evaluate_validation: official event-level metrics, alpha(C) learned on this "
                      "validation split as published, default decoder",
        "best": summary["best"], "reference": reference_run(cfg.reference, cfg.data),
    }  # fmt: skip


def reference_run(path: Path, data: Path) -> dict | None:
    """A real-data run's best epoch, if it validated on the same split of the same folder (else it compares nothing)."""
    if not path.is_file():
        log.info("No reference run at %s; figure 2 stands alone", path)
        return None
    try:
        doc = json.loads(path.read_text())
        c, best = doc["config"], doc["best"]
    except (OSError, ValueError, KeyError) as e:
        raise InputError(path, f"not a train.json: {e}") from None
    same = not c.get("val_data") and c.get("folds") == 4 and c.get("fold") == 0
    if not same or Path(c.get("data", "")).resolve() != data.resolve() or best is None:
        log.warning("%s did not validate on fold 0 of %s; left out of figure 2", path, data)
        return None
    return {"train_json": str(path), "data": c["data"], "epochs": c["epochs"], "best": best}


# ---- the report ----------------------------------------------------------------------------------------------------


def format_detection(doc: dict, report: scoring.Report) -> str:
    d, m = doc["data"], doc["meets"]
    verdict = {True: "met", False: "NOT met"}
    head = [
        f"Figure 1: {doc['model_id']} ({doc['model']}) on {d['sequences']} synthetic sequences, seed {d['seed']} "
        f"({d['gestures']} gestures, {d['frames']} frames)",
        f"detection {report.detection_rate:.3f} (target >= {TARGET_DETECTION}: {verdict[m['detection_rate']]})   "
        f"false positives {report.false_positive_rate:.3f} (target <= {TARGET_FALSE_POSITIVES}: "
        f"{verdict[m['false_positive_rate']]})",
        "",
    ]
    return "\n".join(head) + scoring.format_report(report)


def format_realism(doc: dict) -> str:
    v = doc["validation"]
    lines = [f"Figure 2: real validation split (fold {v['fold']} of {v['data']}, {len(v['ids'])} sequences), "
             "trainer's evaluation (alpha(C) learned on that split, default decoder)",
             f"{'trained on':<40}{'epochs':>7}{'best':>6}{'det':>8}{'fp':>8}{'jaccard':>9}{'win acc':>9}"]  # fmt: skip
    rows = [(f"synthetic only ({doc['train_data']['sequences']} seq, seed {doc['train_data']['seed']})",
             doc["epochs"], doc["best"])]  # fmt: skip
    if doc["reference"]:
        rows.append((f"real ({doc['reference']['train_json']})", doc["reference"]["epochs"], doc["reference"]["best"]))
    for name, epochs, b in rows:
        lines.append(f"{name:<40}{epochs:>7}{b['epoch']:>6}{b['det']:>8.3f}{b['fp']:>8.3f}{b['jaccard']:>9.3f}"
                     f"{b['window_acc']:>9.3f}")  # fmt: skip
    return "\n".join(lines)


def check(cfg: CheckConfig) -> tuple[dict, str]:
    """Both figures (or figure 1 alone), written to cfg.out; the report and its printed tables."""
    cfg.work.mkdir(parents=True, exist_ok=True)
    detection, report = detection_figure(cfg)  # first: it is quick, and it checks the model before a long training
    doc = {"config": cfg.model_dump(mode="json"), "detection": detection, "realism": None}
    text = [format_detection(detection, report)]
    if not cfg.skip_train:
        doc["realism"] = realism_figure(cfg)
        text.append(format_realism(doc["realism"]))
    cfg.out.parent.mkdir(parents=True, exist_ok=True)
    cfg.out.write_text(json.dumps(doc, indent=1) + "\n")
    log.info("Wrote %s", cfg.out)
    return doc, "\n\n".join(text)


def _parser() -> argparse.ArgumentParser:
    """One flag per CheckConfig field, so the flags and the model cannot drift apart."""
    ap = argparse.ArgumentParser(prog="python -m export.synthetic_check", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    for name, f in CheckConfig.model_fields.items():
        flag = "--" + name.replace("_", "-")
        if f.annotation is bool:
            ap.add_argument(flag, dest=name, action="store_true", default=None, help=f.description)
        else:  # None = not given: the model's default stands, and the model does the parsing and the checking
            ap.add_argument(flag, dest=name, default=None, metavar=name.upper(),
                            help=f"{f.description} (default: {f.default})")  # fmt: skip
    return ap


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s", datefmt="%H:%M:%S")
    try:
        _, text = check(load(CheckConfig, overrides=vars(args)))
    except GesturelinkError as e:
        print(f"synthetic_check: error: {e}", file=sys.stderr)
        return e.exit_code
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
