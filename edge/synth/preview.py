"""A picture to judge the synthetic hand by: for each class, a real example beside a synthetic one.

Each panel is the skeleton at a few moments of the gesture projected on the world x-y plane (x right, y up: the
view over the operator's shoulder), coloured by time from blue (start) to red (end), with the palm's and the index
tip's paths over the whole gesture. A pair shares one scale, so sizes and path lengths compare directly.

    gesturelink synth --preview docs/synth-preview.png --data data/training_set
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from edge import shrec, vocabulary
from edge.skeleton import EDGES, FINGERS
from edge.synth.sequence import SynthConfig, scripted

log = logging.getLogger(__name__)

PANEL = 170  # px, one skeleton panel
HEADER = 18  # px, the class name above a pair
COLUMNS = 3  # pairs per row
POSES = 6  # skeletons drawn per gesture
MARGIN_FRAMES = 5  # frames shown before and after the annotated gesture, to see it begin


def real_examples(folder: Path) -> dict[str, np.ndarray]:
    """Per class, the frames of the real instance whose length is nearest the class's median (the typical one)."""
    truth = shrec.read_annotations(shrec.find_annotations(folder))
    files = shrec.sequence_files(folder)
    chosen: dict[str, tuple[int, shrec.Interval]] = {}
    for g in vocabulary.GESTURES:
        found = [(abs(iv.frames - g.median_frames), seq, iv) for seq, ivs in truth.sequences.items()
                 for iv in ivs if iv.label == g.name and seq in files]  # fmt: skip
        if found:
            _, seq, iv = min(found, key=lambda x: (x[0], x[1], x[2].start))
            chosen[g.name] = (seq, iv)
    out = {}
    for label, (seq, iv) in chosen.items():
        frames = shrec.read_sequence(files[seq])
        out[label] = frames[max(0, iv.start - 1 - MARGIN_FRAMES) : iv.end + MARGIN_FRAMES]
    return out


def synthetic_examples(seed: int, config: SynthConfig | None = None) -> dict[str, np.ndarray]:
    """Per class, one scripted synthetic instance of the class's median length (chosen as the real one is), with
    the same margins as the real ones."""
    out = {}
    for i, g in enumerate(vocabulary.GESTURES):
        label, duration = g.name, g.median_frames / shrec.FRAME_RATE_HZ
        s = scripted([label], gaps_s=1.0, seed=seed * 100 + i, config=config, durations_s=[duration])
        iv = s.intervals[0]
        out[label] = s.frames[iv.start - 1 - MARGIN_FRAMES : iv.end + MARGIN_FRAMES]
    return out


def _colour(u: float) -> tuple[int, int, int]:
    return (int(40 + 215 * u), int(70 + 60 * (1 - abs(2 * u - 1))), int(255 - 215 * u))  # blue -> red


def _draw_panel(draw: ImageDraw.ImageDraw, frames: np.ndarray, origin: tuple[int, int], centre: np.ndarray,
                scale: float) -> None:  # fmt: skip
    x0, y0 = origin

    def px(p: np.ndarray) -> tuple[float, float]:
        return (x0 + PANEL / 2 + (p[0] - centre[0]) * scale, y0 + PANEL / 2 - (p[1] - centre[1]) * scale)

    draw.rectangle([x0, y0, x0 + PANEL - 1, y0 + PANEL - 1], outline=(200, 200, 200))
    n = len(frames)
    for joint, width in ((0, 2), (FINGERS["index"][-1], 1)):  # the palm's and the index tip's paths
        pts = [px(f[joint, :3]) for f in frames]
        for k in range(n - 1):
            draw.line([pts[k], pts[k + 1]], fill=_colour(k / max(n - 2, 1)), width=width)
    for k in np.linspace(0, n - 1, POSES).round().astype(int):
        c = _colour(k / max(n - 1, 1))
        for p, ch in EDGES:
            draw.line([px(frames[k, p, :3]), px(frames[k, ch, :3])], fill=c, width=2)


def render(real: dict[str, np.ndarray], synth: dict[str, np.ndarray]) -> Image.Image:
    """The picture: per class, the real example (left) and the synthetic one (right)."""
    labels = list(vocabulary.GESTURE_NAMES)
    rows = -(-len(labels) // COLUMNS)
    cell_w, cell_h = 2 * PANEL + 16, PANEL + HEADER + 8
    img = Image.new("RGB", (COLUMNS * cell_w, rows * cell_h + HEADER), "white")
    draw = ImageDraw.Draw(img)
    draw.text((6, 3), "left: real (SHREC'21)   right: synthetic   skeleton on world x-y, time blue -> red",
              fill=(0, 0, 0))  # fmt: skip
    for i, label in enumerate(labels):
        x, y = (i % COLUMNS) * cell_w + 4, (i // COLUMNS) * cell_h + HEADER
        pair = [f for f in (real.get(label), synth.get(label)) if f is not None]
        extent = max(np.ptp(f[:, :, :3].reshape(-1, 3)[:, :2], axis=0).max() for f in pair)
        scale = 0.88 * PANEL / max(extent, 0.05)  # px per m; at least a 5 cm field, so a still hand is not blown up
        draw.text((x + 2, y + 3), f"{label} ({vocabulary.category(label)})", fill=(0, 0, 0))
        for j, frames in enumerate((real.get(label), synth.get(label))):
            if frames is None:
                continue
            pts = frames[:, :, :3].reshape(-1, 3)
            centre = (pts.min(0) + pts.max(0)) / 2
            _draw_panel(draw, frames, (x + j * (PANEL + 8), y + HEADER), centre, scale)
    return img


def preview(out: Path, data: Path | None = None, seed: int = 0, config: SynthConfig | None = None) -> Path:
    """Write the real-versus-synthetic picture to `out` (PNG); `data` is the SHREC'21 training folder."""
    folder = shrec.training_set(data)
    img = render(real_examples(folder), synthetic_examples(seed, config))
    out.parent.mkdir(parents=True, exist_ok=True)
    img.save(out, optimize=True)
    log.info("wrote %s (%d x %d px, %.0f KB)", out, img.width, img.height, out.stat().st_size / 1024)
    return out
