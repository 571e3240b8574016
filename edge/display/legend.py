"""The legend: which gesture does what in this cell's grammar, each with a small picture of it being made.

The pictures are drawn by the page from skeletons the synthetic hand (edge.synth) performs now, one instance of
each gesture at its SHREC'21 median length, with a fixed seed: no image files to keep in step with the grammar.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from edge import vocabulary
from edge.synth.sequence import scripted
from edge.controller.config import GrammarConfig
from edge.skeleton import FINGERS, ROOT

POSES = 4  # skeletons per picture, across the gesture
PATH_POINTS = 24  # points of the palm's and the index tip's paths
SEED = 11  # fixes the pictures


def meanings(g: GrammarConfig) -> list[tuple[str, str]]:
    """(gesture, what it does) in the order an operator uses them."""
    rows = [(label, f"select tool {tool}") for label, tool in sorted(g.tools.items(), key=lambda kv: kv[1])]
    return rows + [(g.fetch, "fetch the selected tool to this station"),
                   (g.give_back, "return the tool at this station to its slot"),
                   (g.cancel, "cancel the pending selection"),
                   (g.hold, "hold the cobot (protective stop)"),
                   (g.resume, "resume after a hold")]


def legend(g: GrammarConfig) -> list[dict[str, Any]]:
    out = []
    for i, (label, does) in enumerate(meanings(g)):
        info = vocabulary.gesture(label)
        s = scripted([label], gaps_s=0.3, seed=SEED + i, durations_s=[info.median_frames / 50])
        iv = s.intervals[0]
        frames = np.asarray(s.frames[iv.start - 1 : iv.end], dtype=np.float64)[:, :, :3] * 1e3  # (T, 20, 3) mm
        poses = frames[np.linspace(0, len(frames) - 1, POSES).round().astype(int)]
        path = frames[np.linspace(0, len(frames) - 1, PATH_POINTS).round().astype(int)]
        out.append({"label": label, "does": does, "category": info.category.value,
                    "poses_mm": np.round(poses, 1).reshape(POSES, -1).tolist(),
                    "palm_path_mm": np.round(path[:, ROOT], 1).tolist(),
                    "tip_path_mm": np.round(path[:, FINGERS["index"][-1]], 1).tolist()})
    return out
