"""The model card (models/README.md): renders the figures export.ship gathered; it computes and ships nothing."""

from __future__ import annotations

import json
from pathlib import Path

from edge import shrec, vocabulary

FIRST_RELEASE = Path(__file__).with_name("card_first_release.md")  # the default model's card (the first release)


def _ms(r: dict, cat: str) -> str:
    v = r.get(cat) or {}
    return f"{v['p50']:.0f} / {v['p90']:.0f}" if v.get("n") else "-"


def _metrics(r: dict) -> str:
    return f"{r['detection_rate']:.3f} | {r['false_positive_rate']:.3f} | {r['jaccard']:.3f}"


def render(s: dict, first_release: bool = False) -> str:
    """The stream candidate's card; with `first_release`, under the default model's own card (FIRST_RELEASE)."""
    text = _render_candidate(s)
    if not first_release or not FIRST_RELEASE.is_file():
        return text + "\nReproduce: `make train` (see the README for the commands it runs).\n"
    demoted = "\n".join("#" + line if line.startswith("#") else line for line in text.splitlines())
    return (FIRST_RELEASE.read_text().rstrip("\n") + "\n\n" + demoted.rstrip("\n") + "\n\n"
            + "Reproduce: `make train` writes the stream models and this card (see the README for the commands it "
              "runs); the default model is the first release's, whose recipe is in its git revision's training "
              "provenance.\n")


def _render_candidate(s: dict) -> str:
    t, arch = s["training"], s["training"]["architecture"]
    stream, window = s["kinds"]["stream"], s["kinds"]["window"]
    lines = ["# The stream models, `gesture.stream*.onnx`: decisions every frame", "",
             "Not the default: the runtime loads `gesture.int8.onnx` (the first release) unless `--model "
             "models/gesture.stream.int8.onnx` names these. Whether they replace it is decided on the demo's task "
             "too (`gesturelink demo --rehearse --seed 100 --operators 40 --model models/gesture.stream.int8.onnx`; "
             "the README says where it stands).", "",
             "S-GCN over the 20-joint hand in each frame, then a 6-layer, 8-head transformer across the frames of a",
             f"{arch['window']}-frame window (0.8 s at 50 Hz), mean pooling, 18-way softmax (17 SHREC'21 gestures + no "
             "gesture). The graph convolution sees each frame's hand shape and joint velocities; the palm trajectory",
             "(relative to the window's last frame) enters each frame's token linearly after it, so a frame's token",
             "never changes while it is in the window and a live stream computes it once (`export/model.py`).",
             f"{t['params']:,} parameters, {t['macs'] / 1e6:.1f} M multiply-adds per whole window.", "",
             "Data: SHREC'21 training set, revised annotations (Caputo et al., Computers & Graphics 99, 2021); ",
             "sequence 64's `TAP;1135;162` repaired to 1135;1162. The test half (109-180) was never used.",
             _training_line(t), "",
             "## Files", "", "| file | kind | bytes | sha256 |", "|---|---|---|---|"]
    for name, f in s["files"].items():
        kind = "window, stride %d" % window["stride"] if "window" in name else "stream, stride %d" % stream["stride"]
        lines.append(f"| {name} | {kind} | {f['bytes']:,} | `{f['sha256']}` |")
    lines += ["", f"Stream models: every {stream['stride']} frame(s), the new frames go in with the cached tokens "
              "of the 39 before them and the window's probabilities come out. The window rows below are the same "
              f"network as whole-window graphs at the published stride of {window['stride']} frames (the parity "
              "reference, not shipped). int8: dynamic quantization of the MatMul weights, u8 with one scale and "
              "zero point per output column, the graph convolution in fp32 (the same on every CPU: see int8 on "
              "every CPU above).", "", "## Splits", ""]
    for k, ids in enumerate(s["val_ids"]):
        lines.append(f"- fold {k} validation ({len(ids)} sequences, id % 4 == {k}): {', '.join(map(str, ids))}")
    real = [i for i in s["final_train_ids"] if i < 10_000]
    extra = len(s["final_train_ids"]) - len(real)
    lines += [f"- shipped model trained on {len(real)} SHREC'21 sequences"
              + (f" and {extra} synthetic ones (edge.synth, ids from 10001)" if extra else ""), "",
              "## Validation: official SHREC'21 protocol, the shipped pipeline frame by frame", "",
              "Each fold's model (trained without its validation split), exported as shipped, its thresholds from",
              "its own split, the decoder settings cross-validated for its stride, run by the Recognizer frame by",
              "frame. Reaction, median / p90 ms over the correct detections: static from the gesture's start to its",
              "report, dynamic (coarse and fine) from its end to its report.", "",
              "| model | stride | precision | fold | gestures | detection | false pos. | Jaccard | static ms | "
              "dynamic ms | coarse ms | fine ms |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in s["validation"]:
        re_ = r["reaction_ms"]
        lines.append(f"| {r['model']} | {r['stride']} | {r['quantization']} | {r['fold']} | {r['gestures']} | "
                     f"{_metrics(r)} | {_ms(re_, 'static')} | {_ms(re_, 'dynamic')} | {_ms(re_, 'coarse')} | "
                     f"{_ms(re_, 'fine')} |")
    lines += ["", "## Published thresholds alone vs our decoder (validation, window probabilities from torch)", "",
              "Our decoder's honest figure: tuned without the fold it is scored on.", "",
              "| stride | decoding | fold | detection | false pos. | Jaccard | static ms | dynamic ms |",
              "|---|---|---|---|---|---|---|---|"]
    for kind in ("window", "stream"):
        cv = s["kinds"][kind]["cv"]
        for name, key in (("alpha(C), one event per run of windows", "published"),
                          ("our decoder, tuned on the other fold", "tuned_on_other_fold")):
            for k, r in enumerate(cv[key]):
                re_ = r["reaction_ms"]
                lines.append(f"| {cv['stride']} | {name} | {k} | {_metrics(r)} | {_ms(re_, 'static')} | "
                             f"{_ms(re_, 'dynamic')} |")
    lines += [""]
    for kind in ("stream", "window"):
        k = s["kinds"][kind]
        ops = k["cv"].get("extra_sets") and " and 20 synthetic operators doing the demo's task (seeds 200-219)"
        lines += [f"Decoder, {kind} models (stride {k['stride']}, {k['cv']['trials']} settings tried by coordinate "
                  f"ascent on the two folds{ops or ''}, objective Jaccard less 0.5 per second of reaction past the "
                  f"goals{' on the folds' if ops else ''}; shipped in the metadata):", "",
                  f"`{json.dumps(k['decoder'])}`", ""]
    lines += ["## Per class (fold 0 validation, stream int8)", "",
              "| class | category | n | correct | missed | misclassified | false pos. | Jaccard |",
              "|---|---|---|---|---|---|---|---|"]
    row0 = next(r for r in s["validation"] if r["model"] == "stream" and r["quantization"] == "int8" and r["fold"] == 0)
    for row in row0["per_class"]:
        jac = "-" if row["jaccard"] is None else f"{row['jaccard']:.2f}"
        lines.append(f"| {row['label']} | {vocabulary.category(row['label'])} | {row['gestures']} | {row['correct']} | "
                     f"{row['missed']} | {row['misclassified']} | {row['false_positives']} | {jac} |")
    lines += ["", "## Thresholds", "", "alpha(C), the published rule (mean probability of correctly predicted",
              "validation windows, at each model's stride); the runtime applies alpha(C) x "
              "`decoder.threshold_scale`.", "", "| class | alpha, stream | alpha, window |", "|---|---|---|"]
    for name, a, b in zip(vocabulary.GESTURE_NAMES, stream["alpha"], window["alpha"]):
        lines.append(f"| {name} | {a:.3f} | {b:.3f} |")
    p = s["parity"]
    lines += ["", "## Parity", "", f"On {p['windows']:,} windows of validation sequences {p['sequences']}, every "
              "window at the stream stride (max absolute difference in any probability):", ""]
    lines += [f"- {k}: {v:.2e}" for k, v in p["max_abs_probability"].items()]
    lines += [f"- stream int8 picks the same class as stream fp32 in {p['int8_argmax_agrees_with_fp32']:.4f} of "
              "the windows", "- int8 vs fp32 events identical to the frame (label, start, end) on the fold validation "
              "splits: "
              + ", ".join(f"{kind} {', '.join(f'{a:.3f}' for a in s['kinds'][kind]['int8_vs_fp32_event_agreement'])}"
                          for kind in ("stream", "window")), ""]
    return "\n".join(lines)


def _training_line(t: dict) -> str:
    rule = f"window labels `{json.dumps(t.get('rule'))}` (export/dataset.py)."
    first = t.get("fine_tuned_from")
    if not first:
        return f"Training: {t['epochs']} epochs, augmentation `{json.dumps(t.get('augment'))}`, {rule}"
    return (f"Training, in two stages (export/reproduce.py): {first['epochs']} epochs from scratch, augmentation "
            f"`{json.dumps(first['augment'])}`; then {t['epochs']} epochs from those weights at learning rate "
            f"{first['lr']:g}, {first['hard_negatives'] * 100:.0f} % of the no-gesture windows from the "
            f"{first['hard_negative_frames'] / shrec.FRAME_RATE_HZ:g} s around gestures (hard negatives), "
            f"augmentation `{json.dumps(t.get('augment'))}`; {rule}")
