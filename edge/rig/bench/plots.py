"""The benchmark's pictures, drawn with pillow from its figures (so a picture never shows what the numbers do not):

    OUT.png            every per-call row: p50 (bar), p95 and p99 (ticks) on a log axis, the limit estimate and the
                       published method's 89 ms marked
    OUT-hist.png       the latency histogram of each per-call row, p50 and p99 marked
    OUT-e2e.png        end to end, per gesture: compute and transport to each point, and apart, the algorithmic delay
    OUT-accuracy.png   the validation figures the models carry (only when they carry them)
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from PIL import Image, ImageDraw

from edge.rig.bench.report import CATEGORIES, validation_rows
from edge.plots import GRID, INK, PAPER, _save

BAR, P95, P99, LIMIT, PUBLISHED = (90, 110, 190), (200, 160, 40), (200, 80, 60), (46, 139, 87), (120, 120, 120)


def draw(fig: dict[str, Any], out: Path) -> dict[str, Path]:
    stem = out.with_suffix("")
    drawn = {"plot": _save(overview(fig), stem.with_suffix(".png")),
             "histograms": _save(histograms(fig), stem.with_name(stem.name + "-hist.png"))}
    for i, e in enumerate(fig.get("end_to_end", [])):  # the default model's as -e2e.png, another kind's beside it
        if e.get("events"):
            name = "-e2e" if i == 0 else f"-e2e-{e['model'].split(' ')[0].removesuffix('.onnx')}"
            drawn[f"end_to_end_plot{'' if i == 0 else f'_{i}'}"] = _save(end_to_end(e), stem.with_name(stem.name + name
                                                                                                            + ".png"))
    rows, _ = validation_rows(fig["validation"])
    if rows:
        drawn["accuracy_plot"] = _save(accuracy(rows), stem.with_name(stem.name + "-accuracy.png"))
    return drawn


def _rows(fig: dict[str, Any]) -> list[dict[str, Any]]:
    return [r for r in fig["rows"] if "error" not in r]


def overview(fig: dict[str, Any]) -> Image.Image:
    rows = _rows(fig)
    lo, hi = 0.05, 200.0  # ms: below the limit of a stream step, above the published 89 ms
    label_w, pw, rh, top = 380, 560, 22, 40
    img = Image.new("RGB", (label_w + pw + 30, top + rh * (len(rows) + 1) + 40), PAPER)
    d = ImageDraw.Draw(img)
    x = lambda ms: label_w + pw * (math.log10(max(lo, min(hi, ms))) - math.log10(lo)) / math.log10(hi / lo)  # noqa: E731
    d.text((10, 8), "ms per call (log axis): bar p50, ticks p95 (yellow) and p99 (red); green: the limit estimate "
                    "of that model's call", fill=INK)
    for ms in (0.1, 0.3, 1, 3, 10, 30, 100):
        d.line((x(ms), top - 6, x(ms), top + rh * len(rows)), fill=GRID)
        d.text((x(ms) - 8, top + rh * len(rows) + 4), f"{ms:g}", fill=INK)
    d.line((x(fig["published_ms"]), top - 6, x(fig["published_ms"]), top + rh * len(rows)), fill=PUBLISHED, width=2)
    d.text((x(fig["published_ms"]) - 60, top + rh * len(rows) + 18), f"published {fig['published_ms']:g} ms",
           fill=PUBLISHED)
    for i, r in enumerate(rows):
        y = top + i * rh
        d.text((10, y + 5), r["name"][:58], fill=INK)
        d.rectangle((label_w, y + 4, x(r["p50"]), y + rh - 4), fill=BAR)
        for q, colour in (("p95", P95), ("p99", P99)):
            d.line((x(r[q]), y + 2, x(r[q]), y + rh - 2), fill=colour, width=2)
        limit_ms = fig["limit"]["models"][r["model"]]["limit_ms"]
        d.line((x(limit_ms), y + 1, x(limit_ms), y + rh - 1), fill=LIMIT, width=2)
    return img


def histograms(fig: dict[str, Any]) -> Image.Image:
    """One histogram per row (ms per call), p50 and p99 marked."""
    rows = _rows(fig)
    pw, ph, pad = 520, 110, 30
    img = Image.new("RGB", (pw + 2 * pad, max(1, len(rows)) * (ph + pad) + pad), PAPER)
    d = ImageDraw.Draw(img)
    for p, r in enumerate(rows):
        x0, y0 = pad, pad + p * (ph + pad)
        edges, counts = r["histogram"]["edges_ms"], r["histogram"]["counts"]
        lo, hi, peak = edges[0], edges[-1], max(counts) or 1
        scale = pw / (hi - lo) if hi > lo else 1.0
        d.text((x0, y0 - 16), f"{r['name']}: p50 {r['p50']:.2f} ms, p99 {r['p99']:.2f} ms, n {r['n']}", fill=INK)
        d.line((x0, y0 + ph, x0 + pw, y0 + ph), fill=INK)
        for c, a, b in zip(counts, edges[:-1], edges[1:]):
            h = int((ph - 10) * c / peak)
            d.rectangle((x0 + (a - lo) * scale, y0 + ph - h, x0 + (b - lo) * scale - 1, y0 + ph), fill=BAR)
        for q, colour in (("p50", LIMIT), ("p99", P99)):
            xq = x0 + (min(max(r[q], lo), hi) - lo) * scale
            d.line((xq, y0, xq, y0 + ph), fill=colour, width=2)
        d.text((x0, y0 + ph + 2), f"{lo:.2f} ms", fill=INK)
        d.text((x0 + pw - 60, y0 + ph + 2), f"{hi:.2f} ms", fill=INK)
    return img


def end_to_end(e: dict[str, Any]) -> Image.Image:
    """Each gesture a dot. Top: compute and transport from the completing frame's arrival to each point (ms).
    Bottom, on its own axis: the algorithmic delay (sensor ms)."""
    events, keys = e["events"], list(e["what"])
    label_w, pw, rh, top = 420, 480, 24, 40
    fast = [(e["what"][k], [ev[f"{k}_ms"] for ev in events]) for k in keys]
    slow = [("the decoder's onset estimate to the reported frame", [ev["algorithmic_ms"] for ev in events]),
            ("the performed gesture (static: start; dynamic: end) to it", [ev["reaction_ms"] for ev in events])]
    img = Image.new("RGB", (label_w + pw + 40, top + rh * (len(fast) + len(slow)) + 110), PAPER)
    d = ImageDraw.Draw(img)
    d.text((10, 8), f"end to end, {len(events)} gestures, each a dot", fill=INK)
    d.text((10, top - 14), "compute and transport, from the completing frame's arrival to:", fill=INK)
    y = _strips(d, fast, label_w, top, pw, rh, BAR)
    d.text((10, y + 26), "algorithmic delay, apart (sensor time):", fill=INK)
    _strips(d, slow, label_w, y + 40, pw, rh, P99)
    return img


def _strips(d: ImageDraw.ImageDraw, strips: list[tuple[str, list[float | None]]], x0: int, top: int, pw: int,
            rh: int, colour: tuple[int, int, int]) -> int:
    """One labelled line per strip, its values as dots on a shared 0..max axis; the y below the axis."""
    worst = max([v for _, vs in strips for v in vs if v is not None] + [1.0])
    for i, (label, values) in enumerate(strips):
        y = top + i * rh + rh // 2
        d.text((10, y - 6), label[:68], fill=INK)
        d.line((x0, y, x0 + pw, y), fill=GRID)
        for v in values:
            if v is not None:
                cx = x0 + pw * max(0.0, v) / worst
                d.ellipse((cx - 3, y - 3, cx + 3, y + 3), fill=colour)
    y = top + len(strips) * rh
    d.text((x0, y + 2), "0", fill=INK)
    d.text((x0 + pw - 50, y + 2), f"{worst:.1f} ms", fill=INK)
    return y


def accuracy(rows: list[dict[str, Any]]) -> Image.Image:
    """Per validation row: detection, false positives and Jaccard as bars; reaction p50 per category as text."""
    label_w, bw, rh, top = 330, 300, 30, 40
    img = Image.new("RGB", (label_w + bw + 420, top + rh * len(rows) + 30), PAPER)
    d = ImageDraw.Draw(img)
    d.text((10, 8), "validation folds: detection (blue), false positives (red), Jaccard (green); reaction p50 ms",
           fill=INK)
    for i, r in enumerate(rows):
        y = top + i * rh
        d.text((10, y + 8), f"{r['model']} stride {r['stride']} {r['quantization']} fold {r['fold']}"[:52], fill=INK)
        for j, (k, colour) in enumerate((("detection_rate", BAR), ("false_positive_rate", P99),
                                         ("jaccard", LIMIT))):
            d.rectangle((label_w, y + 3 + 8 * j, label_w + bw * min(1.0, r[k]), y + 9 + 8 * j), fill=colour)
        react = r.get("reaction_ms", {})
        text = "  ".join(f"{c} {react[c]['p50']:.0f}" for c in CATEGORIES if "p50" in react.get(c, {}))
        d.text((label_w + bw + 20, y + 8), text, fill=INK)
    return img
