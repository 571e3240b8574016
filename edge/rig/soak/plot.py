"""The soak's picture, drawn with pillow (already a dependency; a plotting library is not): RSS of every process and
the p99 latencies the status queries returned, both against minutes into the run."""

from __future__ import annotations

from pathlib import Path

from PIL import Image, ImageDraw

W, H = 900, 650
PANEL_H = 250
LEFT, RIGHT, TOP = 70, 190, 30
COLOURS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
           (227, 119, 194), (127, 127, 127)]


def draw(path: str | Path, t_min: list[float], panels: list[tuple[str, dict[str, list[float | None]]]]) -> Path:
    """One panel per (title, {series name: values at t_min}); None values are left out of their line."""
    img = Image.new("RGB", (W, H), "white")
    d = ImageDraw.Draw(img)
    for i, (title, series) in enumerate(panels):
        _panel(d, TOP + i * (PANEL_H + 60), title, t_min, series)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    img.save(path)
    return path


def _panel(d: ImageDraw.ImageDraw, top: int, title: str, t: list[float], series: dict[str, list[float | None]]):
    x0, x1, y0, y1 = LEFT, W - RIGHT, top + PANEL_H, top
    values = [v for vs in series.values() for v in vs if v is not None]
    lo, hi = (min(values), max(values)) if values else (0.0, 1.0)
    lo, hi = min(0.0, lo), max(hi, 0.0)
    lo, hi = (lo, hi + 0.1 * (hi - lo)) if hi - lo > 1e-9 else (lo - 1, hi + 1)
    t_hi = max(t) if t and max(t) > 0 else 1.0
    d.rectangle([x0, y1, x1, y0], outline="black")
    d.text((x0, y1 - 18), title, fill="black")
    for k in range(6):  # y ticks
        v = lo + (hi - lo) * k / 5
        y = y0 - (y0 - y1) * k / 5
        d.line([x0 - 4, y, x0, y], fill="black")
        d.text((5, y - 6), f"{v:8.1f}", fill="black")
    for k in range(6):  # x ticks, minutes
        v = t_hi * k / 5
        x = x0 + (x1 - x0) * k / 5
        d.line([x, y0, x, y0 + 4], fill="black")
        d.text((x - 10, y0 + 6), f"{v:.1f}", fill="black")
    d.text(((x0 + x1) // 2 - 20, y0 + 22), "minutes", fill="black")
    for n, (name, vs) in enumerate(series.items()):
        colour = COLOURS[n % len(COLOURS)]
        pts = [(x0 + (x1 - x0) * ti / t_hi, y0 - (y0 - y1) * (v - lo) / (hi - lo)) for ti, v in zip(t, vs)
               if v is not None]
        if len(pts) > 1:
            d.line(pts, fill=colour, width=2)
        for p in pts:
            d.ellipse([p[0] - 2, p[1] - 2, p[0] + 2, p[1] + 2], fill=colour)
        d.line([x1 + 12, y1 + 10 + 16 * n, x1 + 32, y1 + 10 + 16 * n], fill=colour, width=3)
        d.text((x1 + 38, y1 + 4 + 16 * n), name[:24], fill="black")
