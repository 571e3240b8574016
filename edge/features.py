"""Window preprocessing: the one implementation used by training, offline evaluation and the live runtime.

Per frame (computed once per frame, never per window, so overlapping windows share the work):
    ch 0-2  joint position minus the palm joint, in hand units       -> hand shape, independent of where the hand is
    ch 3-5  joint velocity (this frame minus the previous), hand units x VELOCITY_GAIN
    ch 6-8  palm position in hand units (the same for every joint)
A hand unit is this frame's palm-to-middleA distance (about 8.7 cm), which makes the features independent of hand
size. Per window, channels 6-8 become the palm trajectory relative to the window's last frame: coarse gestures
(LEFT, CIRCLE, ...) live there, while the absolute position (SHREC'21 world metres, or a Leap centred on the sensor)
cancels out.
"""

from __future__ import annotations

import numpy as np

from edge.skeleton import JOINTS, NUM_JOINTS

VERSION = "palm-hand-units-v1"
CHANNELS = 9
SCALE_JOINT = JOINTS.index("middleA")  # palm -> middle-finger root: the most rigid length in the hand
VELOCITY_GAIN = 10.0  # at 50 Hz a brisk motion moves ~0.1 hand units per frame; x10 puts it near the positions' scale
MIN_SCALE_M = 0.03  # below 3 cm the skeleton is degenerate (a tracking glitch); clamp instead of dividing by ~0


def describe() -> dict:
    """The normalisation as carried in the model's metadata."""
    return {
        "version": VERSION,
        "channels": ["rel_x", "rel_y", "rel_z", "vel_x", "vel_y", "vel_z", "traj_x", "traj_y", "traj_z"],
        "center_joint": "palm",
        "scale": "palm-to-middleA distance per frame (hand units)",
        "velocity_gain": VELOCITY_GAIN,
        "trajectory": "palm minus the window's last palm, hand units",
    }


def frame_features(frames: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
    """(T, 20, 9) float32 per-frame features from (T, 20, >=3) frames (positions in metres first).

    `previous`: the (20, >=3) frame before `frames[0]` when streaming; None at the start of a stream, where the
    first velocity is zero.
    """
    pos = np.asarray(frames, dtype=np.float32)[..., :3]
    if pos.ndim != 3 or pos.shape[1] != NUM_JOINTS:
        raise ValueError(f"frames must be (T, {NUM_JOINTS}, >=3), got {np.shape(frames)}")
    palm = pos[:, :1, :]  # (T, 1, 3)
    scale = np.linalg.norm(pos[:, SCALE_JOINT] - pos[:, 0], axis=-1)  # (T,)
    scale = np.maximum(scale, MIN_SCALE_M)[:, None, None]
    prev = pos[:1] if previous is None else np.asarray(previous, dtype=np.float32)[None, :, :3]
    vel = np.diff(np.concatenate([prev, pos]), axis=0)  # (T, 20, 3)
    out = np.empty((len(pos), NUM_JOINTS, CHANNELS), dtype=np.float32)
    out[..., 0:3] = (pos - palm) / scale
    out[..., 3:6] = vel / scale * VELOCITY_GAIN
    out[..., 6:9] = palm / scale
    return out


def window_features(frame_feats: np.ndarray) -> np.ndarray:
    """(..., W, 20, 9) model input from (..., W, 20, 9) per-frame features of consecutive frames."""
    out = np.array(frame_feats, dtype=np.float32, copy=True)
    out[..., 6:9] -= out[..., -1:, :, 6:9]
    return out


def windows_at(frame_feats: np.ndarray, ends, window: int) -> np.ndarray:
    """(N, W, 20, 9) model inputs of the windows ending at the 1-based frames `ends` of one stream's features."""
    return window_features(np.stack([frame_feats[e - window : e] for e in ends]))


def window_ends(num_frames: int, window: int, stride: int) -> np.ndarray:
    """1-based last frames of the windows a stream of `num_frames` yields: the first once `window` frames are in,
    then every `stride` frames. The runtime's ring buffer and the offline evaluator both follow this schedule."""
    return np.arange(window, num_frames + 1, stride)
