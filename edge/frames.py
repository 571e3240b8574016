"""The one transform from a Leap sensor's frame into the frame the model was trained in (SHREC'21's), for each
tracking mode, an optional extra rotation of the rig, and either hand. Positions and rotations go through it here
and nowhere else (leap_hand_to_joints applies it; the test double and `gesturelink sensor check` use its inverse
and its facts).

LeapC's frame (right-handed, millimetres, origin on the device): desktop mode, x along the device's long edge to
the operator's right, y up away from the sensor, z toward the operator. We call that the *operator frame*; the other
modes are the device turned into other mountings and are rotated into it first (docs/frames.png draws all of it):

    head_mounted  on the front of a headset, looking forward, LED down: device x = operator left, y = forward,
                  z = down (the LED down, as Leap Motion's VR documentation recommends mounting it)
    screentop     hanging from the top of a screen, looking down at the hands, LED toward the operator:
                  device x = operator left, y = down, z = toward the operator (a 180-degree roll of desktop)

The training frame, measured on the 108 SHREC'21 training sequences (`python -m edge.rig.synth.training_frame
--data ...` prints it):
- y is up: palm height about 2.4 m, the thumb points up (+y) during ONE;
- it is a mirror image of LeapC's: in every ONE frame (indexA - palm) x (pinkyA - palm) points away from the curled
  fingertips, the opposite of a physical right hand in LeapC's right-handed frame (it was recorded in Unity's
  left-handed frame, which flips z);
- the operator's right is x turned 16 degrees toward +z: the 48 LEFT and RIGHT swipes, start to end, point along
  heading 16.5 degrees (sd 11.8), LEFT toward -x and RIGHT toward +x.
So a vector in the operator frame maps as v -> M v with M the reflection that keeps y, sends the operator's right
to that heading, and sends "toward the operator" to its mirror. Mirroring across the operator's x (left-right)
instead would send LEFT to +x: the swipes decide that it is z. Translations cancel out of the model's features
(palm-relative, and trajectories relative to the window's last frame); the sensor's origin is put where the
training hands rest, 20 cm below them, only so that recordings read like the training files.

A left hand is first mirrored across the operator's left-right axis into the right hand the model knows; that
swaps the meaning of LEFT and RIGHT (a left hand's swipe to the left mirrors into a right hand's swipe to the
right), which `unmirror_label` maps back. The other classes keep their names: CIRCLE and KNOB have no direction
class in the vocabulary (a left-hander's natural circle mirrors into the right-hander's), and the static and
fine gestures are mirror-symmetric shapes.

Rotations: LeapC's bone and palm quaternions are proper rotations of the basis {normal x direction, -normal,
-direction} (x to the thumb side of a left hand and the little-finger side of a right one, y the back of the hand,
z toward the wrist). SHREC'21's joint quaternions put the bone along local x, the back of the hand on +y and the
thumb side on +z. Both are rebuilt here, so a recording's quaternions follow the layout it claims.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from edge.skeleton import FINGERS, LEAP_MAPPING, NUM_JOINTS, ROOT, VALUES_PER_JOINT
from edge.synth import rotations
from edge.synth import stats as training_stats

TrackingMode = Literal["desktop", "head_mounted", "screentop"]
Hand = Literal["right", "left"]
TRACKING_MODES: tuple[str, ...] = ("desktop", "head_mounted", "screentop")

# Device axes written in the operator frame (columns: where device x, y, z point). Each is a proper rotation.
MOUNTINGS: dict[str, np.ndarray] = {
    "desktop": np.eye(3),
    "head_mounted": np.array([[-1.0, 0, 0], [0, 0, -1], [0, -1, 0]]),
    "screentop": np.diag([-1.0, -1, 1]),
}

TRAINING_RIGHT_HEADING_DEG = 16.5  # heading of the operator's right in the training x-z plane (from +x toward +z)
MM_TO_M = 1e-3
# The mean palm position between gestures, as stats.json measured it (rest.home_mm, written to 0.1 mm).
TRAINING_REST_M = tuple(round(mm * MM_TO_M, 4) for mm in training_stats.load().rest.home_mm)
SENSOR_BELOW_HAND_M = 0.20  # where the sensor's origin is put: this far below the resting hand

# Labels whose meaning a left-to-right mirror swaps; every other class is its own mirror image.
MIRRORED_LABELS = {"LEFT": "RIGHT", "RIGHT": "LEFT"}

# LeapC basis -> SHREC'21 basis (columns: the SHREC local x, y, z written in LeapC's local axes).
_LEAP_TO_SHREC_BASIS = {
    "right": np.array([[0.0, 0, -1], [0, 1, 0], [-1, 0, 0]]),  # x = -z (along the bone), y = y, z = -x (thumb)
    "left": np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]),  # a left hand's LeapC x already points to the thumb
}
_MIRROR_LEFT_RIGHT = np.diag([-1.0, 1, 1])  # across the operator's sagittal plane


def operator_to_training() -> np.ndarray:
    """(3, 3) reflection M: operator-frame vectors (LeapC desktop axes) to training-frame vectors."""
    c, s = math.cos(math.radians(TRAINING_RIGHT_HEADING_DEG)), math.sin(math.radians(TRAINING_RIGHT_HEADING_DEG))
    # columns: operator right -> (c, 0, s); up -> up; toward the operator -> (s, 0, -c), which makes det = -1
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [s, 0.0, -c]])


def rig_rotation(yaw_deg: float, pitch_deg: float, roll_deg: float) -> np.ndarray:
    """(3, 3) extra rotation of a rig, in the operator frame: yaw about up (y), then pitch about the operator's
    right (x), then roll about the axis toward the operator (z), each right-handed, applied to the device's axes."""
    y, p, r = (math.radians(a) for a in (yaw_deg, pitch_deg, roll_deg))
    ry = np.array([[math.cos(y), 0, math.sin(y)], [0, 1, 0], [-math.sin(y), 0, math.cos(y)]])
    rx = np.array([[1, 0, 0], [0, math.cos(p), -math.sin(p)], [0, math.sin(p), math.cos(p)]])
    rz = np.array([[math.cos(r), -math.sin(r), 0], [math.sin(r), math.cos(r), 0], [0, 0, 1]])
    return ry @ rx @ rz


@dataclass(frozen=True)
class SensorFrame:
    """Device millimetres and LeapC quaternions -> training metres and SHREC'21 quaternions, for one hand.

    position_m = linear @ position_mm * 1e-3 + origin_m;  R_shrec = linear @ R_leap @ basis.
    """

    linear: np.ndarray  # (3, 3) device vector -> training vector (det -1 for a right hand, +1 for a mirrored left)
    basis: np.ndarray  # (3, 3) LeapC local axes -> SHREC'21 local axes
    origin_m: np.ndarray  # (3,) where the device's origin sits in the training frame
    mirrored: bool  # a left hand, mirrored into a right one: LEFT and RIGHT swap meaning

    def positions(self, mm: np.ndarray) -> np.ndarray:
        """(..., 3) training metres from (..., 3) device millimetres."""
        return np.asarray(mm, dtype=np.float64) @ self.linear.T * MM_TO_M + self.origin_m

    def positions_to_device(self, m: np.ndarray) -> np.ndarray:
        """The inverse of `positions`: (..., 3) device millimetres from training metres."""
        return (np.asarray(m, dtype=np.float64) - self.origin_m) @ np.linalg.inv(self.linear).T / MM_TO_M

    def rotations(self, leap: np.ndarray) -> np.ndarray:
        """(..., 3, 3) SHREC'21 joint rotations from LeapC bone rotations (both as matrices)."""
        return self.linear @ np.asarray(leap, dtype=np.float64) @ self.basis

    def rotations_to_device(self, shrec: np.ndarray) -> np.ndarray:
        """The inverse of `rotations`."""
        return np.linalg.inv(self.linear) @ np.asarray(shrec, dtype=np.float64) @ np.linalg.inv(self.basis)

    def quaternions(self, leap_xyzw: np.ndarray) -> np.ndarray:
        """(..., 4) SHREC'21 quaternions (x, y, z, w; w >= 0) from LeapC ones."""
        return rotations.matrix_to_quat(self.rotations(rotations.quat_to_matrix(leap_xyzw)))


def sensor_frame(tracking_mode: str = "desktop", hand: str = "right",
                 rotation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> SensorFrame:
    """The transform for a sensor in `tracking_mode`, turned by `rotation_deg` (yaw, pitch, roll) on its mount,
    seeing a `hand` ("right" or "left") hand."""
    if tracking_mode not in MOUNTINGS:
        raise ValueError(f"tracking mode {tracking_mode!r}: choose one of {', '.join(TRACKING_MODES)}")
    if hand not in _LEAP_TO_SHREC_BASIS:
        raise ValueError(f"hand {hand!r}: 'right' or 'left'")
    to_operator = rig_rotation(*rotation_deg) @ MOUNTINGS[tracking_mode]
    mirror = _MIRROR_LEFT_RIGHT if hand == "left" else np.eye(3)
    m = operator_to_training()
    origin = np.asarray(TRAINING_REST_M) - m @ np.array([0.0, SENSOR_BELOW_HAND_M, 0.0])
    return SensorFrame(m @ mirror @ to_operator, _LEAP_TO_SHREC_BASIS[hand], origin, hand == "left")


def unmirror_label(label: str, mirrored: bool) -> str:
    """The class a mirrored (left) hand meant by what the model recognised in its mirror image."""
    return MIRRORED_LABELS.get(label, label) if mirrored else label


# ---- Leap SDK hand -> the 20 joints in the training frame (edge.skeleton.LEAP_MAPPING) -------------------------


def _xyz(v: Any) -> tuple[float, float, float]:
    return (v.x, v.y, v.z)


def _xyzw(q: Any) -> tuple[float, float, float, float]:
    return (q.x, q.y, q.z, q.w)


def leap_hand_to_joints(hand: Any, frame: SensorFrame | None = None) -> np.ndarray:
    """(20, 7) float32 frame in the training frame from a Leap SDK hand: positions in metres (Leap gives mm),
    quaternions x, y, z, w in SHREC'21's bone convention, both through `frame` (the tracking mode, the rig's
    rotation and the hand; default a right hand over a desktop sensor).

    `hand` is duck-typed on the LeapC bindings: `hand.arm.next_joint`, `hand.palm.orientation`,
    `hand.digits[d].bones[b].prev_joint / next_joint / rotation`, each vector with .x .y .z (and .w).
    """
    frame = frame or sensor_frame()
    pos = np.empty((NUM_JOINTS, 3))
    quats = np.empty((NUM_JOINTS, 4))
    for i, m in enumerate(LEAP_MAPPING):
        if m.digit is None:
            p, rot = hand.arm.next_joint, hand.palm.orientation
        else:
            bone = hand.digits[m.digit].bones[m.bone]
            p, rot = (bone.prev_joint if m.end == "prev" else bone.next_joint), bone.rotation
        pos[i], quats[i] = _xyz(p), _xyzw(rot)
    out = np.empty((NUM_JOINTS, VALUES_PER_JOINT), dtype=np.float32)
    out[:, :3] = frame.positions(pos)
    out[:, 3:] = frame.quaternions(quats)
    return out


# ---- facts of the training frame, measured from the positions alone (the inverse checks use them) ---------------

def back_of_hand(positions: np.ndarray) -> np.ndarray:
    """(T, 3) unit (indexA - palm) x (pinkyA - palm) of (T, 20, >=3) positions (m): out of the back of the hand for
    the training hands' handedness (out of the palm for a physical right hand in LeapC's right-handed frame)."""
    p = np.asarray(positions, dtype=np.float64)[..., :3]
    index_a, pinky_a = FINGERS["index"][0], FINGERS["pinky"][0]
    normal = np.cross(p[:, index_a] - p[:, ROOT], p[:, pinky_a] - p[:, ROOT])
    return normal / np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-12)


def chirality(positions: np.ndarray, min_mm: float = 5.0) -> np.ndarray:
    """(T,) +1 / -1 / 0 per frame of (T, 20, >=3) positions (m): the sign of (indexA - palm) x (pinkyA - palm)
    along the curl of the four fingers (their tips minus their roots), 0 where the hand is too flat to tell.

    The training hands give -1 in 94 % of their frames, +1 in 5 % (fingers bent backwards) and 0 in 2 %; a
    physical right hand in LeapC's right-handed frame gives +1.
    """
    p = np.asarray(positions, dtype=np.float64)[..., :3]
    curl = sum(p[:, chain[-1]] - p[:, chain[0]] for name, chain in FINGERS.items() if name != "thumb")
    v = np.einsum("ij,ij->i", back_of_hand(p), curl)
    return np.where(np.abs(v) * 1e3 > min_mm, np.sign(v), 0.0)
