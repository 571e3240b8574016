"""The pictures people look at, drawn with pillow alone (the `plots` extra; no plotting stack on any box):

    score --plot OUT.png        the 18 x 18 confusion matrix and per-class bars (correct, missed, misclassified, FP)

It takes the JSON the command writes (`Report.to_json()`), so a picture never shows something the numbers do not.
The benchmark's pictures (edge.rig.bench.plots) are drawn with the same pens.
"""

from __future__ import annotations

from pathlib import Path

from PIL import Image, ImageDraw

INK, GRID, PAPER = (30, 30, 30), (210, 210, 210), (255, 255, 255)
COLOURS = {"correct": (46, 139, 87), "missed": (200, 160, 40), "misclassified": (200, 80, 60),
           "false_positives": (90, 110, 190)}


def _save(img: Image.Image, out: Path) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    img.save(out)
    return out


def score_plot(report: dict, out: Path) -> Path:
    """Left: the confusion matrix (rows truth, columns prediction; darker = more). Right: per-class bars."""
    classes, matrix = report["classes"], report["confusion"]
    n, cell, left, top = len(classes), 26, 96, 134
    width, height = left + n * cell + 40 + 420, top + n * cell + 40
    img = Image.new("RGB", (width, height), PAPER)
    d = ImageDraw.Draw(img)
    d.text((10, 6), f"detection {report['detection_rate']:.3f}   false pos. {report['false_positive_rate']:.3f}   "
                     f"Jaccard {report['jaccard']:.3f}   ({report['gestures']} gestures)", fill=INK)
    d.text((left, 26), "confusion: rows truth, columns prediction", fill=INK)
    peak = max((v for row in matrix for v in row), default=0) or 1
    for i, name in enumerate(classes):
        d.text((8, top + i * cell + 7), name[:12], fill=INK)
        for k, ch in enumerate(name[:10]):  # column labels, one letter a line
            d.text((left + i * cell + 9, top - 86 + k * 8), ch, fill=INK)
        for j in range(n):
            v = matrix[i][j]
            shade = 255 - int(200 * v / peak)
            colour = (shade, shade, 255) if i == j else (255, shade, shade)
            box = (left + j * cell, top + i * cell, left + (j + 1) * cell - 1, top + (i + 1) * cell - 1)
            d.rectangle(box, fill=colour if v else PAPER, outline=GRID)
            if v:
                d.text((box[0] + 4, box[1] + 7), str(v), fill=INK)
    x0 = left + n * cell + 40
    d.text((x0, 26), "per class: correct, missed, misclassified, false positives", fill=INK)
    rows = {r["label"]: r for r in report["per_class"]}
    most = max((sum(r[k] for k in COLOURS) for r in rows.values()), default=0) or 1
    for i, name in enumerate(classes):
        r, x = rows.get(name), x0
        if r is None:
            continue
        for k, colour in COLOURS.items():
            w = int(380 * r[k] / most)
            d.rectangle((x, top + i * cell + 5, x + w, top + (i + 1) * cell - 5), fill=colour)
            x += w
    for k, (name, colour) in enumerate(COLOURS.items()):
        d.rectangle((x0 + k * 100, height - 24, x0 + k * 100 + 10, height - 14), fill=colour)
        d.text((x0 + k * 100 + 14, height - 26), name.replace("_", " "), fill=INK)
    return _save(img, out)
