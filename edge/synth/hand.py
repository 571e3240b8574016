"""A kinematic hand in the SHREC'21 20-joint layout: per-person bone lengths, 26 joint angles with anatomical
limits, and a palm pose; out come frames as the real files carry them (positions in metres, per-joint quaternions).

The model is the one the real files obey (measured by `edge.rig.synth.calibrate`):
- every joint's quaternion is the rotation of the bone that starts there; the bone runs along its local x, its local
  -y faces the palm side and +z the thumb side; each *End joint repeats the quaternion of the joint before it;
- the palm joint sits at the wrist end of the metacarpals; the finger roots (thumbA, indexA, ...) are fixed offsets
  in the palm's frame, 7-9 cm away (the Leap's hand model keeps its palm rigid), except the thumb's, which swings
  on its carpometacarpal joint;
- a finger's proximal bone turns relative to the palm by abduction, flexion and twist; the middle and distal bones
  are hinges (pure flexion about the local -z) on the bone before them.
So bone lengths are constant by construction, as a Leap's fitted hand model keeps them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import Field

from edge.config import Config
from edge.skeleton import FINGERS, NUM_JOINTS, VALUES_PER_JOINT, bone_lengths
from edge.synth import rotations as rot
from edge.synth.stats import HandStats, Spread

LONG_FINGERS = ("index", "middle", "ring", "pinky")
THUMB_ANGLES = ("thumb_cmc_abd", "thumb_cmc_flex", "thumb_mcp_abd", "thumb_mcp_flex", "thumb_mcp_twist", "thumb_ip")
ANGLES: tuple[str, ...] = THUMB_ANGLES + tuple(
    f"{f}_{j}" for f in LONG_FINGERS for j in ("mcp_abd", "mcp_flex", "mcp_twist", "pip", "dip")
)
NUM_ANGLES = len(ANGLES)
ANGLE_INDEX = {name: i for i, name in enumerate(ANGLES)}

# The reach of each kind of angle (deg) in this model's conventions (which carry the Leap's offsets: the thumb's
# twist sits near 70 deg at rest), generous bounds that contain the real data's 0.1-99.9 percentiles (stats.json;
# a test checks it): a hard clip against impossible poses, never a shaping tool.
_LIMITS_DEG = {
    "thumb_cmc_abd": (0, 75), "thumb_cmc_flex": (-20, 60),
    "thumb_mcp_abd": (-50, 80), "thumb_mcp_flex": (-40, 90), "thumb_mcp_twist": (20, 120), "thumb_ip": (-35, 90),
    "mcp_abd": (-50, 45), "mcp_flex": (-45, 100), "mcp_twist": (-60, 60), "pip": (-10, 120), "dip": (-15, 95),
}  # fmt: skip
LIMITS = np.radians(
    [_LIMITS_DEG[n] if n in _LIMITS_DEG else _LIMITS_DEG[n.split("_", 1)[1]] for n in ANGLES]
)  # (26, 2) rad: lower, upper

# Bone index (in edge.skeleton.EDGES order) of each chain's first edge: thumb 0-2, index 3-6, middle 7-10, ...
_FIRST_EDGE = {"thumb": 0, "index": 3, "middle": 7, "ring": 11, "pinky": 15}


@dataclass(frozen=True)
class HandShape:
    """One person's hand: the 19 bone lengths (m, in edge.skeleton.EDGES order) and the finger roots' offsets from
    the palm joint in the palm's frame (m, index to pinky; the thumb's root swings, so only its length is fixed)."""

    bones: np.ndarray  # (19,)
    roots: np.ndarray  # (4, 3)

    def __post_init__(self) -> None:
        # A finger's metacarpal is its root's offset: the mean of lengths and the length of the mean offset differ
        # by a fraction of a millimetre, and the skeleton must agree with itself.
        bones = np.array(self.bones, dtype=np.float64)
        bones[[_FIRST_EDGE[f] for f in LONG_FINGERS]] = np.linalg.norm(self.roots, axis=-1)
        object.__setattr__(self, "bones", bones)

    def scaled(self, palm: float, fingers: float) -> "HandShape":
        """This hand with its palm (metacarpals and roots) scaled by `palm` and its phalanges by `fingers`."""
        scale = np.full(len(self.bones), fingers)
        scale[[_FIRST_EDGE[f] for f in FINGERS]] = palm
        return HandShape(self.bones * scale, self.roots * palm)


class HandConfig(Config):
    """Who the synthetic operators are."""

    size_spread: float = Field(1.0, ge=0, le=3, description="spread of hand size across people, times the "
                               "measured one (palm sd 2.4 %, finger/palm ratio sd 3 %); 0: everyone has the mean "
                               "hand")  # fmt: skip


def _draw(rng: np.random.Generator, s: Spread, spread: float) -> float:
    # Clipped to the measured range (widened with the spread), so no operator has a hand nobody in the data had.
    half = max(s.max - s.mean, s.mean - s.min) * max(spread, 1.0)
    return float(np.clip(s.mean + rng.normal() * s.std * spread, s.mean - half, s.mean + half))


def person(rng: np.random.Generator, stats: HandStats, config: HandConfig) -> HandShape:
    """One operator's hand: the measured mean hand, its palm and its fingers scaled as people's differ."""
    mean = HandShape(np.array(stats.bones_mm) * 1e-3, np.array(stats.roots_mm) * 1e-3)
    palm = _draw(rng, stats.palm_scale, config.size_spread)
    return mean.scaled(palm, palm * _draw(rng, stats.finger_ratio, config.size_spread))


def clip_angles(angles: np.ndarray) -> np.ndarray:
    """`angles` (..., 26) rad clipped to the anatomical limits."""
    return np.clip(angles, LIMITS[:, 0], LIMITS[:, 1])


def forward(shape: HandShape, angles: np.ndarray, palm_pos: np.ndarray, palm_rot: np.ndarray) -> np.ndarray:
    """(T, 20, 7) float32 frames from angles (T, 26) rad, palm positions (T, 3) m and palm rotations (T, 3, 3)."""
    angles = clip_angles(np.asarray(angles, dtype=np.float64))
    T = len(angles)
    pos = np.zeros((T, NUM_JOINTS, 3))
    mats = np.zeros((T, NUM_JOINTS, 3, 3))
    pos[:, 0], mats[:, 0] = palm_pos, palm_rot
    a = {name: angles[:, i] for i, name in enumerate(ANGLES)}
    zero = np.zeros(T)
    meta = rot.compose(a["thumb_cmc_abd"], a["thumb_cmc_flex"], zero)[..., :, 0]  # (T, 3) in the palm frame
    roots = {"thumb": meta * shape.bones[0]} | {f: np.broadcast_to(r, (T, 3))
                                                for f, r in zip(LONG_FINGERS, shape.roots)}  # fmt: skip
    for finger, chain in FINGERS.items():
        p = "thumb_mcp" if finger == "thumb" else f"{finger}_mcp"
        base = rot.compose(a[f"{p}_abd"], a[f"{p}_flex"], a[f"{p}_twist"])  # (T, 3, 3) relative to the palm
        hinges = ("ip",) if finger == "thumb" else ("pip", "dip")
        m = palm_rot @ base
        x = palm_pos + np.einsum("tij,tj->ti", palm_rot, roots[finger])
        first = _FIRST_EDGE[finger] + 1  # a chain's first edge is its metacarpal, fixed by `roots`
        for k, joint in enumerate(chain):
            pos[:, joint], mats[:, joint] = x, m
            if k < len(chain) - 1:
                x = x + shape.bones[first + k] * m[..., :, 0]
                if k < len(hinges):
                    m = m @ rot.axis_angle(2, -a[f"{finger}_{hinges[k]}"])
    out = np.empty((T, NUM_JOINTS, VALUES_PER_JOINT), dtype=np.float32)
    out[..., :3] = pos
    out[..., 3:] = rot.matrix_to_quat(mats)
    return out


def inverse(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Angles (T, 26) rad, palm positions (T, 3) and palm rotations (T, 3, 3) of real frames (T, 20, 7).

    The inverse of `forward` for frames that obey the model. On the real files `forward` of it puts the joints back
    within about 3 mm: the Leap's palm arches a little with the grip, this model's palm is rigid.
    """
    f = np.asarray(frames, dtype=np.float64)
    pos, mats = f[..., :3], rot.quat_to_matrix(f[..., 3:])
    palm_pos, palm_rot = pos[:, 0], mats[:, 0]
    pt = np.swapaxes(palm_rot, -1, -2)
    out = np.zeros((len(f), NUM_ANGLES))
    meta = np.einsum("tij,tj->ti", pt, pos[:, 1] - palm_pos)  # the thumb's metacarpal in the palm frame
    meta /= np.linalg.norm(meta, axis=-1, keepdims=True)
    out[:, ANGLE_INDEX["thumb_cmc_abd"]] = np.arcsin(np.clip(meta[:, 2], -1.0, 1.0))
    out[:, ANGLE_INDEX["thumb_cmc_flex"]] = np.arctan2(-meta[:, 1], meta[:, 0])
    for finger, chain in FINGERS.items():
        p = "thumb_mcp" if finger == "thumb" else f"{finger}_mcp"
        abd, flex, twist = rot.swing_twist(pt @ mats[:, chain[0]])
        for name, v in (("abd", abd), ("flex", flex), ("twist", twist)):
            out[:, ANGLE_INDEX[f"{p}_{name}"]] = v
        hinges = ("ip",) if finger == "thumb" else ("pip", "dip")
        for k, h in enumerate(hinges):
            rel = np.swapaxes(mats[:, chain[k]], -1, -2) @ mats[:, chain[k + 1]]
            out[:, ANGLE_INDEX[f"{finger}_{h}"]] = np.arctan2(-rel[:, 1, 0], rel[:, 0, 0])  # angle about -z
    return out, palm_pos, palm_rot


def measure_shape(frames: np.ndarray) -> HandShape:
    """The hand of one real sequence: mean bone lengths and finger-root offsets in the palm frame."""
    f = np.asarray(frames, dtype=np.float64)
    pt = np.swapaxes(rot.quat_to_matrix(f[:, 0, 3:]), -1, -2)
    offsets = np.einsum("tij,tkj->tki", pt, f[:, [FINGERS[n][0] for n in LONG_FINGERS], :3] - f[:, :1, :3])
    return HandShape(bone_lengths(f[..., :3]).mean(0), offsets.mean(0))
