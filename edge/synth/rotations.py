"""Rotations for the synthetic hand, in numpy: quaternions (x, y, z, w, as the SHREC'21 files carry them), matrices,
rotation vectors and the three elementary rotations. Every function broadcasts over leading axes.

The matrix of a quaternion is the standard one (R @ local = world); on the real files it maps each bone's local x onto
the bone's direction to better than 1e-6, so the same formula serves for writing them.
"""

from __future__ import annotations

import numpy as np


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of quaternions (..., 4) in x, y, z, w order, normalised first: a quaternion
    rounded for a file is a hair off unit length, and its raw matrix would stretch the hand."""
    q = np.asarray(q, dtype=np.float64)
    x, y, z, w = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions x, y, z, w of rotation matrices (..., 3, 3), w >= 0.

    Uses the largest of the four candidate divisors per matrix (Shepperd's method), so no branch loses precision.
    """
    m = np.asarray(m, dtype=np.float64)
    t = np.stack(
        [
            1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2],
            1 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2],
            1 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2],
            1 + m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2],
        ],
        -1,
    )  # (..., 4): 4 * (x², y², z², w²)
    k = np.argmax(t, axis=-1)[..., None]
    r = np.sqrt(np.maximum(np.take_along_axis(t, k, -1), 1e-300))  # (..., 1) = 2 |component k|
    off = np.stack(
        [
            m[..., 2, 1] - m[..., 1, 2],  # 4wx
            m[..., 0, 2] - m[..., 2, 0],  # 4wy
            m[..., 1, 0] - m[..., 0, 1],  # 4wz
            m[..., 1, 0] + m[..., 0, 1],  # 4xy
            m[..., 0, 2] + m[..., 2, 0],  # 4xz
            m[..., 2, 1] + m[..., 1, 2],  # 4yz
        ],
        -1,
    )
    wx, wy, wz, xy, xz, yz = np.moveaxis(off, -1, 0)
    cand = np.stack(
        [
            np.stack([t[..., 0], xy, xz, wx], -1),
            np.stack([xy, t[..., 1], yz, wy], -1),
            np.stack([xz, yz, t[..., 2], wz], -1),
            np.stack([wx, wy, wz, t[..., 3]], -1),
        ],
        -2,
    )  # (..., 4 candidates, 4): candidate k is q * 4 q_k
    q = np.take_along_axis(cand, k[..., None], -2)[..., 0, :] / (2 * r)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:] < 0, -q, q)


def axis_angle(axis: int, angle: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation by `angle` (rad) about the local x (0), y (1) or z (2) axis."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    one = np.ones_like(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]  # the plane the rotation turns: i towards j
    m = np.zeros(a.shape + (3, 3))
    m[..., axis, axis] = one
    m[..., i, i], m[..., j, j] = c, c
    m[..., j, i], m[..., i, j] = s, -s
    return m


def rotvec_to_matrix(v: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation of rotation vectors (..., 3): axis times angle in rad (Rodrigues)."""
    v = np.asarray(v, dtype=np.float64)
    theta = np.linalg.norm(v, axis=-1)[..., None, None]
    k = np.zeros(v.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    k = k - np.swapaxes(k, -1, -2)  # the cross-product matrix [v]x
    small = theta < 1e-8  # below this, sin(t)/t and (1-cos t)/t² are their limits 1 and 1/2
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0, np.sin(safe) / safe)
    b = np.where(small, 0.5, (1 - np.cos(safe)) / safe**2)
    return np.eye(3) + a * k + b * (k @ k)


def matrix_to_rotvec(m: np.ndarray) -> np.ndarray:
    """(..., 3) rotation vectors (axis times angle, rad, angle in [0, pi]) of rotation matrices (..., 3, 3)."""
    q = matrix_to_quat(m)  # w >= 0, so the angle is at most pi
    s = np.linalg.norm(q[..., :3], axis=-1, keepdims=True)
    angle = 2 * np.arctan2(s, q[..., 3:])
    return np.where(s > 1e-12, q[..., :3] / np.maximum(s, 1e-300) * angle, 2 * q[..., :3])


def swing_twist(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Decompose (..., 3, 3) as Rz(-flexion) @ Ry(-abduction) @ Rx(twist): three (...) angle arrays in rad.

    The hand's convention (measured on the real files): a bone's local x runs along it, its local -y faces the
    palm side and its local +z the thumb side. Flexion curls x towards -y; abduction turns it towards +z. Flexion
    comes first because it reaches 90 degrees (a fist) and abduction never does: this order's gimbal lock, at 90
    degrees of abduction, is out of a hand's reach.
    """
    d = m[..., :, 0]  # the bone direction in the parent frame
    abd = np.arcsin(np.clip(d[..., 2], -1.0, 1.0))
    flex = np.arctan2(-d[..., 1], d[..., 0])
    rest = np.swapaxes(axis_angle(2, -flex) @ axis_angle(1, -abd), -1, -2) @ m  # Rx(twist) up to rounding
    twist = np.arctan2(rest[..., 2, 1], rest[..., 1, 1])
    return abd, flex, twist


def compose(abd: np.ndarray, flex: np.ndarray, twist: np.ndarray) -> np.ndarray:
    """(..., 3, 3) Rz(-flexion) @ Ry(-abduction) @ Rx(twist), the inverse of `swing_twist`."""
    return axis_angle(2, -np.asarray(flex)) @ axis_angle(1, -np.asarray(abd)) @ axis_angle(0, twist)
