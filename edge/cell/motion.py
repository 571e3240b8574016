"""Motion planning for the Panda: inverse kinematics in a private physics client, and speed-limited timed paths.

IK is solved in its own DIRECT client holding a copy of the arm, where joints may be set freely to refine the
solution: the simulated arm itself only ever receives motor set-points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p
import pybullet_data

from edge.cell.scene import ARM_BASE

EE_LINK = 11  # panda_grasptarget: the point between the finger tips
FINGER_OPEN_M = 0.04  # per finger: 8 cm between the pads
IK_TOLERANCE_M = 0.002  # a pose solved worse than this is unreachable: refuse rather than move somewhere else
# smoothstep s = 3u^2 - 2u^3 peaks at 1.5x the mean speed: the path is stretched so the peak stays in the limit
PEAK_OVER_MEAN = 1.5


def down(yaw: float) -> tuple[float, float, float, float]:
    """Gripper pointing straight down, fingers closing along the world axis rotated by `yaw` from +y."""
    return p.getQuaternionFromEuler([math.pi, 0.0, yaw])


class Unreachable(RuntimeError):
    pass


class IkSolver:
    """IK in its own DIRECT client: a null-space solve near home, then a few plain refinements from that seed."""

    def __init__(self, home: tuple[float, ...]):
        self.client = p.connect(p.DIRECT)
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.client)
        self.body = p.loadURDF("franka_panda/panda.urdf", ARM_BASE, useFixedBase=True, physicsClientId=self.client)
        self.dofs = [j for j in range(p.getNumJoints(self.body, physicsClientId=self.client))
                     if p.getJointInfo(self.body, j, physicsClientId=self.client)[2] != p.JOINT_FIXED]
        info = [p.getJointInfo(self.body, j, physicsClientId=self.client) for j in self.dofs]
        self.lower = [i[8] for i in info]
        self.upper = [i[9] for i in info]
        self.rest = list(home) + [FINGER_OPEN_M, FINGER_OPEN_M]

    def solve(self, pos, orn) -> np.ndarray:
        """Joint angles (7) putting the grasp point at `pos` with orientation `orn`, within the joint limits."""
        ranges = [u - lo for u, lo in zip(self.upper, self.lower)]
        self._set(self.rest)
        # the null-space pass keeps the elbow near the home posture instead of any solution at all
        q = p.calculateInverseKinematics(self.body, EE_LINK, pos, orn, lowerLimits=self.lower, upperLimits=self.upper,
                                         jointRanges=ranges, restPoses=self.rest, maxNumIterations=100,
                                         residualThreshold=1e-6, physicsClientId=self.client)
        err = self._error(q, pos)
        for _ in range(8):
            if err < 1e-4:
                break
            q = p.calculateInverseKinematics(self.body, EE_LINK, pos, orn, maxNumIterations=100,
                                             residualThreshold=1e-6, physicsClientId=self.client)
            err = self._error(q, pos)
        q7 = np.clip(np.array(q[:7]), self.lower[:7], self.upper[:7])
        err = self._error(list(q7) + list(q[7:]), pos)
        if err > IK_TOLERANCE_M:
            where = ", ".join(f"{v:.3f}" for v in pos)
            raise Unreachable(f"pose ({where}) unreachable: IK error {err * 1e3:.1f} mm")
        return q7

    def forward(self, q7) -> tuple[np.ndarray, float]:
        """Grasp point position and gripper yaw for joint angles q7."""
        self._set(list(q7) + [FINGER_OPEN_M, FINGER_OPEN_M])
        pos, orn = p.getLinkState(self.body, EE_LINK, computeForwardKinematics=True, physicsClientId=self.client)[4:6]
        m = p.getMatrixFromQuaternion(orn)  # row-major 3x3; down(yaw) = Rz(yaw) Rx(pi) keeps x_hand in the plane
        return np.array(pos), math.atan2(m[3], m[0])

    def _set(self, q) -> None:
        for j, v in zip(self.dofs, q):
            p.resetJointState(self.body, j, v, physicsClientId=self.client)

    def _error(self, q, pos) -> float:
        self._set(q)
        got = p.getLinkState(self.body, EE_LINK, computeForwardKinematics=True, physicsClientId=self.client)[4]
        return float(np.linalg.norm(np.subtract(got, pos)))

    def close(self) -> None:
        p.disconnect(self.client)


@dataclass
class Segment:
    """A path through joint-space `waypoints` (K, 7), timed by one smoothstep over its whole cost.

    Each piece's cost is the time it takes at the speed limits (the slower of its largest joint change at the joint
    limit and its grasp-point travel at the tool limit). The smoothstep peaks at PEAK_OVER_MEAN x its mean rate, so
    stretching the total to PEAK_OVER_MEAN x the summed cost keeps every piece within both limits.
    """

    waypoints: np.ndarray  # (K, 7), K >= 2, rad
    costs: np.ndarray  # (K-1,), s at full speed
    elapsed_s: float = 0.0

    def __post_init__(self) -> None:
        self._cum = np.concatenate([[0.0], np.cumsum(self.costs)])  # (K,)
        self.duration_s = PEAK_OVER_MEAN * float(self._cum[-1])

    def at(self, t: float) -> np.ndarray:
        u = min(1.0, t / self.duration_s) if self.duration_s > 0 else 1.0
        s = self._cum[-1] * (3 * u * u - 2 * u ** 3)
        i = int(np.clip(np.searchsorted(self._cum, s, side="right") - 1, 0, len(self._cum) - 2))
        span = self._cum[i + 1] - self._cum[i]
        f = (s - self._cum[i]) / span if span > 0 else 1.0
        return self.waypoints[i] + (self.waypoints[i + 1] - self.waypoints[i]) * f

    @property
    def finished(self) -> bool:
        return self.elapsed_s >= self.duration_s
