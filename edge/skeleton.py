"""The hand skeleton: the 20 SHREC'21 joints, their order, parents and edges, the graph adjacencies derived from
them, and where each joint is read from the Leap SDK's hand (edge.frames.leap_hand_to_joints reads it and applies
the transform into the training frame). The one place the layout lives; it imports nothing of the project.

Measured on the SHREC'21 training data (sequence 1): the palm joint is 7-9 cm from the finger roots, so it sits at the
wrist end of the metacarpals (Leap's wrist, `arm.next_joint`), not at Leap's palm centre. Phalanx lengths (index:
3.2, 1.8, 1.4 cm; thumb 2.6, 1.9 cm) match Leap's proximal, intermediate and distal bones, and the thumb's three
joints are its MCP, IP and tip.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

JOINTS: tuple[str, ...] = (
    "palm",
    "thumbA", "thumbB", "thumbEnd",
    "indexA", "indexB", "indexC", "indexEnd",
    "middleA", "middleB", "middleC", "middleEnd",
    "ringA", "ringB", "ringC", "ringEnd",
    "pinkyA", "pinkyB", "pinkyC", "pinkyEnd",
)  # fmt: skip
NUM_JOINTS = len(JOINTS)
VALUES_PER_JOINT = 7  # position x, y, z (m), then orientation quaternion x, y, z, w
ROOT = 0

# The range every reader holds a frame's values to, refusing the file beyond it. Positions: a tracker that lost the
# hand reports it metres away (14.8 m in a public SHREC'21 file), a glitch that edge.glitch drops; past a kilometre
# a value is no tracker's guess, only a corrupt number. Quaternion components of a unit quaternion lie in [-1, 1];
# the slack covers float32 rounding of a normalised value (training set: 0.99991).
POSITION_LIMIT_M = 1000.0
QUATERNION_LIMIT = 1.001


def out_of_range(values: np.ndarray) -> np.ndarray:
    """Boolean mask, same shape as `values` (..., 7 or a flat run of 7s), of values outside the physical range:
    non-finite, a position beyond POSITION_LIMIT_M or a quaternion component beyond QUATERNION_LIMIT."""
    v = np.asarray(values, dtype=np.float64)
    flat = v.reshape(-1, VALUES_PER_JOINT)
    limit = np.array([POSITION_LIMIT_M] * 3 + [QUATERNION_LIMIT] * 4)
    with np.errstate(invalid="ignore"):
        bad = ~(np.abs(flat) <= limit)  # NaN compares False, so it is out of range too
    return bad.reshape(v.shape)


def describe_value(index: int) -> str:
    """'joint 3 (thumbEnd) qx' for the index of a value in a flat frame of NUM_JOINTS x VALUES_PER_JOINT."""
    joint, k = divmod(index, VALUES_PER_JOINT)
    return f"joint {joint} ({JOINTS[joint]}) {'x y z qx qy qz qw'.split()[k]}"

# Each digit is a chain from the palm to its tip (the thumb has three joints, the other fingers four).
FINGERS: dict[str, tuple[int, ...]] = {
    "thumb": (1, 2, 3),
    "index": (4, 5, 6, 7),
    "middle": (8, 9, 10, 11),
    "ring": (12, 13, 14, 15),
    "pinky": (16, 17, 18, 19),
}


def _parents() -> tuple[int, ...]:
    parents = [-1] * NUM_JOINTS
    for chain in FINGERS.values():
        for parent, child in zip((ROOT,) + chain[:-1], chain):
            parents[child] = parent
    return tuple(parents)


PARENTS: tuple[int, ...] = _parents()
EDGES: tuple[tuple[int, int], ...] = tuple((p, c) for c, p in enumerate(PARENTS) if p >= 0)  # (parent, child)
TIPS: tuple[int, ...] = tuple(chain[-1] for chain in FINGERS.values())


def hop_distance(max_hop: int | None = None) -> np.ndarray:
    """(V, V) graph distance in edges between every pair of joints; pairs farther than `max_hop` are `inf`."""
    dist = np.full((NUM_JOINTS, NUM_JOINTS), np.inf)
    np.fill_diagonal(dist, 0)
    for p, c in EDGES:
        dist[p, c] = dist[c, p] = 1
    for k in range(NUM_JOINTS):  # Floyd-Warshall: 20 joints, so cubic is nothing
        dist = np.minimum(dist, dist[:, k : k + 1] + dist[k : k + 1, :])
    if max_hop is not None:
        dist[dist > max_hop] = np.inf
    return dist


def hop_partitions(max_hop: int = 1, normalize: bool = True) -> np.ndarray:
    """(max_hop + 1, V, V) adjacency, one partition per hop distance (0 = self, 1 = neighbours, ...).

    With `normalize`, each partition is divided by the node degree of the graph within `max_hop`
    (A D^-1, as in ST-GCN), so stacking partitions keeps feature magnitudes stable.
    """
    if max_hop < 0:
        raise ValueError(f"max_hop must be >= 0, got {max_hop}")
    dist = hop_distance(max_hop)
    reach = np.isfinite(dist).astype(np.float64)
    degree = reach.sum(axis=0)
    norm = np.diag(1.0 / degree) if normalize else np.eye(NUM_JOINTS)
    parts = [(dist == hop).astype(np.float64) @ norm for hop in range(max_hop + 1)]
    return np.stack(parts).astype(np.float32)


def bone_lengths(positions: np.ndarray) -> np.ndarray:
    """(..., 19) length of every edge in EDGES for positions of shape (..., 20, 3)."""
    parent = np.array([p for p, _ in EDGES])
    child = np.array([c for _, c in EDGES])
    return np.linalg.norm(positions[..., child, :] - positions[..., parent, :], axis=-1)


# ---- Leap SDK hand -> the 20 joints --------------------------------------------------------------------------------


@dataclass(frozen=True)
class LeapJoint:
    """Where one SHREC'21 joint is read from a Leap SDK hand (LeapC Python bindings, `leap` module).

    digit: 0 thumb .. 4 pinky, None for the palm joint; bone: 0 metacarpal, 1 proximal, 2 intermediate, 3 distal;
    end: "prev" or "next" joint of that bone. The orientation is that bone's rotation (the palm joint: the palm's).
    """

    joint: str
    digit: int | None
    bone: int
    end: str
    why: str


LEAP_MAPPING: tuple[LeapJoint, ...] = (
    LeapJoint("palm", None, 0, "wrist", "arm.next_joint (the wrist): 7-9 cm from the finger roots, as in SHREC'21"),
    # Leap's thumb has a zero-length metacarpal; its 'proximal' bone is the anatomical metacarpal.
    LeapJoint("thumbA", 0, 2, "prev", "thumb MCP: start of Leap's intermediate bone (6.9 cm from the wrist)"),
    LeapJoint("thumbB", 0, 3, "prev", "thumb IP: start of the distal bone (2.6 cm from thumbA)"),
    LeapJoint("thumbEnd", 0, 3, "next", "thumb tip: end of the distal bone"),
) + tuple(
    LeapJoint(f"{finger}{suffix}", digit, bone, end, why)
    for digit, finger in enumerate(("index", "middle", "ring", "pinky"), start=1)
    for suffix, bone, end, why in (
        ("A", 1, "prev", "MCP knuckle: start of the proximal bone"),
        ("B", 2, "prev", "PIP: start of the intermediate bone"),
        ("C", 3, "prev", "DIP: start of the distal bone"),
        ("End", 3, "next", "tip: end of the distal bone"),
    )
)
assert tuple(j.joint for j in LEAP_MAPPING) == JOINTS
