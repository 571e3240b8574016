"""Frames that are numbers in range and a hand's place too: random joints around where the training hands rest,
so the glitch rule (edge.glitch) keeps every one of them."""

import numpy as np

from edge import frames


def random_frames(n: int, seed: int = 0) -> np.ndarray:
    """(n, 20, 7) float32: positions within 5 cm of the training frame's resting hand, quaternion components
    within +-1 (not unit: nothing that reads a file may touch them)."""
    f = np.clip(np.random.default_rng(seed).normal(size=(n, 20, 7)), -1, 1)
    f[..., :3] = np.asarray(frames.TRAINING_REST_M) + 0.05 * f[..., :3]
    return f.astype(np.float32)
