"""The Panda's motion layer: speed-limited paths tracked through the joint motors, the gripper, grasp constraints.

The arm is always driven through its joint motors (position control with velocity feed-forward) towards a set-point
that moves along a timed path (edge.cell.motion) within both the joint and the tool speed limits; joints are never
reset while the simulation runs.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pybullet as p

from edge.cell.config import SimCellConfig
from edge.cell.motion import EE_LINK, FINGER_OPEN_M, IkSolver, Segment, Unreachable, down
from edge.cell.scene import Scene

log = logging.getLogger(__name__)

ARM_JOINTS = (0, 1, 2, 3, 4, 5, 6)
FINGERS = (9, 10)
ARM_EFFORT_N_M = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)  # URDF effort limits
# pybullet's position-control gain (a fraction of the error corrected per step): 0.3 with feed-forward tracks the
# set-point to about a millimetre at the grasp point; the default 0.1 lags by several under a tool's weight
POSITION_GAIN = 0.3
LINE_STEP_M = 0.02  # Cartesian lines are solved every 2 cm: straight to within a millimetre at these speeds
JOINT_STEP_RAD = 0.05  # joint-space moves are cut into pieces this long, to measure the grasp point's speed on them
MAX_WAYPOINT_JUMP_RAD = 0.5  # more than this between neighbouring waypoints is an IK branch flip, not a line

class Arm:
    def __init__(self, scene: Scene, cfg: SimCellConfig):
        self.scene, self.cfg, self.c, self.body = scene, cfg, scene.client, scene.arm
        self.ik = IkSolver(cfg.home_joints_rad)
        self.q_cmd = np.array(cfg.home_joints_rad, dtype=float)
        self.qd_cmd = np.zeros(len(ARM_JOINTS))
        self.finger_cmd = FINGER_OPEN_M
        self.constraint: int | None = None
        for j, v in zip(ARM_JOINTS, self.q_cmd):
            # the arm is powered up standing at home: placing it there once is not a motion
            p.resetJointState(self.body, j, v, physicsClientId=self.c)
        for j in FINGERS:
            p.resetJointState(self.body, j, FINGER_OPEN_M, physicsClientId=self.c)
            p.changeDynamics(self.body, j, lateralFriction=1.0, physicsClientId=self.c)
        self.command()

    # ---- motion ----------------------------------------------------------------------------------------------------

    def plan(self, q_target: np.ndarray) -> Segment:
        """A straight joint-space move from the current set-point to q_target."""
        n = max(1, int(np.ceil(np.max(np.abs(q_target - self.q_cmd)) / JOINT_STEP_RAD)))
        return self._timed(self.q_cmd + np.outer(np.linspace(0, 1, n + 1), q_target - self.q_cmd))

    def plan_line(self, goal, yaw: float) -> Segment:
        """A straight Cartesian line of the grasp point from where it is to `goal`, gripper pointing down: IK every
        LINE_STEP_M along it, so a tool goes up and down vertically and travels level, never dipping in between."""
        start, yaw0 = self.ik.forward(self.q_cmd)
        turn = (yaw - yaw0 + math.pi) % (2 * math.pi) - math.pi  # the shorter way round
        n = max(1, int(np.ceil(max(np.linalg.norm(np.subtract(goal, start)) / LINE_STEP_M, abs(turn) / 0.2))))
        qs = [self.q_cmd]
        for k in range(1, n + 1):
            q = self.ik.solve(start + (np.asarray(goal) - start) * (k / n), down(yaw0 + turn * k / n))
            if np.max(np.abs(q - qs[-1])) > MAX_WAYPOINT_JUMP_RAD:
                raise Unreachable(f"IK branch jump of {np.max(np.abs(q - qs[-1])):.2f} rad on the way to "
                                  f"({goal[0]:.2f}, {goal[1]:.2f}, {goal[2]:.2f})")
            qs.append(q)
        return self._timed(np.stack(qs))

    def _timed(self, waypoints: np.ndarray) -> Segment:
        """Cost each piece by the slower of its joint and its grasp-point travel at their limits."""
        joints = np.max(np.abs(np.diff(waypoints, axis=0)), axis=1) / self.cfg.joint_speed_limit_rad_s  # (K-1,)
        points = np.stack([self.ik.forward(q)[0] for q in waypoints])  # (K, 3)
        tool = np.linalg.norm(np.diff(points, axis=0), axis=1) / self.cfg.tool_speed_limit_m_s  # (K-1,)
        return Segment(waypoints, np.maximum(joints, tool))

    def ik_position(self, q: np.ndarray) -> np.ndarray:
        """Where the grasp point is for set-point q (forward kinematics in the solver's copy of the arm)."""
        return self.ik.forward(q)[0]

    def track(self, seg: Segment, dt: float) -> bool:
        """Advance the set-point along `seg` by dt and command it; True once the segment is complete."""
        seg.elapsed_s = min(seg.duration_s, seg.elapsed_s + dt)
        q = seg.at(seg.elapsed_s)
        self.qd_cmd, self.q_cmd = (q - self.q_cmd) / dt, q
        self.command()
        return seg.finished

    def freeze(self) -> None:
        """Protective stop: the set-point jumps to where the joints are now, so they stop where they stand."""
        self.q_cmd, self.qd_cmd = self.joints(), np.zeros(len(ARM_JOINTS))
        self.finger_cmd = self.fingers()
        self.command()

    def command(self) -> None:
        vmax = self.cfg.joint_speed_limit_rad_s
        for j, q, qd, effort in zip(ARM_JOINTS, self.q_cmd, self.qd_cmd, ARM_EFFORT_N_M):
            # the set-point's own velocity as feed-forward keeps the lag behind it to a fraction of a degree;
            # maxVelocity is the motor-level cap: even a bad set-point cannot drive a joint past the limit
            p.setJointMotorControl2(self.body, j, p.POSITION_CONTROL, targetPosition=float(q), targetVelocity=float(qd),
                                    force=effort, positionGain=POSITION_GAIN, velocityGain=1.0, maxVelocity=vmax,
                                    physicsClientId=self.c)
        for j in FINGERS:
            p.setJointMotorControl2(self.body, j, p.POSITION_CONTROL, targetPosition=self.finger_cmd,
                                    force=self.cfg.grip_force_n, maxVelocity=self.cfg.finger_speed_m_s,
                                    physicsClientId=self.c)

    def move_fingers(self, target: float, dt: float) -> bool:
        """Move the finger set-point towards `target` at the finger speed; True once there."""
        step = self.cfg.finger_speed_m_s * dt
        self.finger_cmd += max(-step, min(step, target - self.finger_cmd))
        self.command()
        return abs(self.finger_cmd - target) < 1e-9

    # ---- sensing ---------------------------------------------------------------------------------------------------

    def joints(self) -> np.ndarray:
        states = p.getJointStates(self.body, ARM_JOINTS, physicsClientId=self.c)
        return np.array([s[0] for s in states])

    def joint_speeds(self) -> np.ndarray:
        return np.array([s[1] for s in p.getJointStates(self.body, ARM_JOINTS, physicsClientId=self.c)])

    def fingers(self) -> float:
        return float(np.mean([s[0] for s in p.getJointStates(self.body, FINGERS, physicsClientId=self.c)]))

    def ee_speed(self) -> float:
        """Grasp point speed, m/s (measured)."""
        state = p.getLinkState(self.body, EE_LINK, computeLinkVelocity=1, physicsClientId=self.c)
        return float(np.linalg.norm(state[6]))

    def ee_position(self) -> np.ndarray:
        return np.array(p.getLinkState(self.body, EE_LINK, computeForwardKinematics=True, physicsClientId=self.c)[4])

    def touching(self, tool: int) -> bool:
        """Both finger pads in contact with the tool."""
        body = self.scene.tools[tool]
        return all(p.getContactPoints(self.body, body, linkIndexA=f, physicsClientId=self.c) for f in FINGERS)

    # ---- grasp -----------------------------------------------------------------------------------------------------

    def attach(self, tool: int) -> None:
        """Fix the tool to the grasp point where it is now (held by friction alone it would slip on fast moves)."""
        ee_pos, ee_orn = p.getLinkState(self.body, EE_LINK, computeForwardKinematics=True, physicsClientId=self.c)[:2]
        t_pos, t_orn = self.scene.tool_pose(tool)
        inv_pos, inv_orn = p.invertTransform(ee_pos, ee_orn)
        rel_pos, rel_orn = p.multiplyTransforms(inv_pos, inv_orn, t_pos, t_orn)
        self.constraint = p.createConstraint(self.body, EE_LINK, self.scene.tools[tool], -1, p.JOINT_FIXED, [0, 0, 0],
                                             rel_pos, [0, 0, 0], rel_orn, [0, 0, 0, 1], physicsClientId=self.c)
        p.changeConstraint(self.constraint, maxForce=200, physicsClientId=self.c)
        log.debug("tool %d attached (constraint %d)", tool, self.constraint)

    def detach(self) -> None:
        if self.constraint is not None:
            p.removeConstraint(self.constraint, physicsClientId=self.c)
            log.debug("constraint %d removed", self.constraint)
            self.constraint = None

    def close(self) -> None:
        self.ik.close()
