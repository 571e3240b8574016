"""docs/frames.png: LeapC's frame in each tracking mode, and the training frame the model knows (edge.frames).

    gesturelink rig frames-picture docs/frames.png

Drawn from edge.frames' own matrices (the mountings' device axes, the training frame's heading and mirror), so the
picture cannot drift from the transform.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from edge import frames

W, H = 1200, 470
PANEL = W // 4
COLOURS = {"x": (210, 50, 50), "y": (40, 150, 60), "z": (50, 90, 210)}
GREY, BLACK = (120, 120, 120), (20, 20, 20)


def _project(v: np.ndarray) -> tuple[float, float]:
    """Operator-frame vector (x right, y up, z toward the viewer) -> screen offset (oblique view)."""
    k = 0.55 * math.cos(math.radians(40))
    return v[0] - k * v[2], -v[1] + k * v[2]


def _arrow(d: ImageDraw.ImageDraw, origin, vec, colour, label: str, scale: float = 70.0) -> None:
    ox, oy = origin
    dx, dy = _project(np.asarray(vec, dtype=float) * scale)
    tip = (ox + dx, oy + dy)
    d.line([origin, tip], fill=colour, width=4)
    ang = math.atan2(dy, dx)
    for s in (-1, 1):
        d.line([tip, (tip[0] - 12 * math.cos(ang + s * 0.45), tip[1] - 12 * math.sin(ang + s * 0.45))],
               fill=colour, width=4)
    width = d.textlength(label)
    tx = tip[0] + 8 if dx > 4 else (tip[0] - width - 8 if dx < -4 else tip[0] - width / 2)
    ty = tip[1] - 6 if abs(dx) > 4 else (tip[1] + 8 if dy > 0 else tip[1] - 20)
    d.text((tx, ty), label, fill=colour)


def _device(d: ImageDraw.ImageDraw, centre, axes: np.ndarray) -> None:
    """The sensor as a flat box, its long edge along device x, its face (the cameras) toward device y."""
    cx, cy = centre
    corners = []
    for sx, sz in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        p = axes @ np.array([sx * 40.0, 0.0, sz * 12.0])
        px, py = _project(p)
        corners.append((cx + px, cy + py))
    d.polygon(corners, outline=BLACK, fill=(225, 225, 225))


def _mount_panel(d: ImageDraw.ImageDraw, k: int, mode: str, title: str, lines: list[str]) -> None:
    axes = frames.MOUNTINGS[mode]
    x0 = k * PANEL
    centre = (x0 + PANEL / 2, 230)
    d.text((x0 + 14, 16), title, fill=BLACK)
    _device(d, centre, axes)
    for i, name in enumerate("xyz"):
        _arrow(d, centre, axes[:, i], COLOURS[name], f"device {name}")
    for j, line in enumerate(lines):
        d.text((x0 + 14, 360 + 16 * j), line, fill=BLACK)


def _training_panel(d: ImageDraw.ImageDraw) -> None:
    """Top view of the training frame's x-z plane, y (up) out of the page."""
    x0 = 3 * PANEL
    cx, cy, r = x0 + PANEL / 2, 220, 95
    d.text((x0 + 14, 16), "training frame (SHREC'21), from above", fill=BLACK)

    def to_screen(x: float, z: float) -> tuple[float, float]:
        return cx + r * x, cy - r * z  # +z up the page

    for name, (x, z) in (("x", (1, 0)), ("z", (0, 1))):
        d.line([(cx, cy), to_screen(x, z)], fill=COLOURS[name], width=4)
        tx, tz = to_screen(x * 1.1, z * 1.1)
        d.text((tx - 4, tz - 6), name, fill=COLOURS[name])
    d.ellipse([cx - 5, cy - 5, cx + 5, cy + 5], outline=COLOURS["y"], width=2)
    d.text((cx + 8, cy + 4), "y up", fill=COLOURS["y"])
    m = frames.operator_to_training()
    right, toward = m @ np.array([1.0, 0, 0]), m @ np.array([0, 0, 1.0])
    for vec, label, colour in ((right, "RIGHT", (170, 60, 170)),
                               (-right, "LEFT", (170, 60, 170)), (-toward, "forward", GREY)):
        d.line([(cx, cy), to_screen(vec[0] * 0.9, vec[2] * 0.9)], fill=colour, width=2)
        tx, tz = to_screen(vec[0], vec[2])
        d.text((tx - 20, tz - 6), label, fill=colour)
    notes = [f"RIGHT (the operator's right) = x turned {frames.TRAINING_RIGHT_HEADING_DEG:g} deg toward +z",
             "(48 LEFT/RIGHT swipes); y up (gravity)",
             "a mirror of LeapC: (x, y, z) -> (x, y, -z),",
             "then that heading (det -1): recorded in",
             "Unity's left-handed frame",
             "a left hand: mirrored across the",
             "operator's left-right axis first"]
    for j, line in enumerate(notes):
        d.text((x0 + 14, 340 + 16 * j), line, fill=BLACK)


def draw(out: str | Path) -> Path:
    img = Image.new("RGB", (W, H), "white")
    d = ImageDraw.Draw(img)
    _mount_panel(d, 0, "desktop", "desktop: LeapC's frame = the operator frame",
                 ["on the bench, looking up", "x: operator's right, y: up,", "z: toward the operator (right-handed)"])
    _mount_panel(d, 1, "head_mounted", "head_mounted: on a headset",
                 ["looking forward, LED down", "x: operator's left, y: forward,", "z: down"])
    _mount_panel(d, 2, "screentop", "screentop: above a screen",
                 ["looking down at the hands, LED to", "the operator: x: operator's left,", "y: down, z: toward "
                  "the operator"])
    _training_panel(d)
    for k in range(1, 4):
        d.line([(k * PANEL, 10), (k * PANEL, H - 10)], fill=(210, 210, 210), width=1)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    img.save(out)
    return out
