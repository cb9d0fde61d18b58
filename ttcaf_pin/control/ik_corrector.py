"""The Newton IK corrector: the planned joint reference moved exactly along the surface normal.

Used by the identified law (:mod:`ttcaf_pin.control.identified`): the reference contact point
becomes ``path(t) - n depth`` (m) for any commanded depth.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..robot import Robot
from ..task.trajectory import JointTrajectory

__all__ = ["NormalCorrection"]


class NormalCorrection:
    """Exact correction of the planned joint reference along the believed normal.

    The reference contact point becomes ``path(t) - n depth`` for any depth (the
    plan's orientation kept for arms with 6 or more joints): Newton steps with
    the pseudo-inverse of the task Jacobian from the last corrected
    configuration, carried along the plan, on a Pinocchio ``Data`` of its own;
    velocity and acceleration are corrected at the corrected configuration.
    """

    def __init__(self, robot: Robot, traj: JointTrajectory, normal: np.ndarray, path):
        self.robot, self.traj, self.path = robot, traj, path
        self.model = robot.model
        self.data = robot.model.createData()
        self.fid = robot.frame_id
        self.n = np.asarray(normal, dtype=float)
        self.dim = 6 if robot.nv >= 6 else 3
        self.dq = np.zeros(robot.nv)
        self._err = np.zeros(self.dim)
        self._xd = np.zeros(self.dim)
        self._xdd = np.zeros(self.dim)
        self._bias = np.zeros(self.dim)
        self._zero = np.zeros(robot.nv)

    def reset(self) -> None:
        self.dq[:] = 0.0

    def _pinv_apply(self, J: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Minimum-norm least-squares solution of ``J dq = x`` (lightly damped)."""
        if J.shape[1] <= J.shape[0]:
            A = J.T @ J
            A.flat[:: A.shape[0] + 1] += 1e-12
            return np.linalg.solve(A, J.T @ x)
        A = J @ J.T
        A.flat[:: A.shape[0] + 1] += 1e-12
        return J.T @ np.linalg.solve(A, x)

    def solve(self, k: int, t: float, depth: float, rate: float, acc: float, iterations=2):
        """Reference ``(q, v, a)`` of sample ``k`` (time ``t``) with the contact point at
        ``path(t) - n depth`` (m; ``rate`` m/s and ``acc`` m/s^2 its derivatives).

        ``q``: Newton on the task error, warm-started from the last correction;
        ``v = V_k + J^+ (xdot - J V_k)`` and ``a = A_k + J^+ (xddot - Jdot v - J A_k)``
        at the corrected ``q`` (so that a redundant arm keeps its planned
        null-space motion), with ``xdot``, ``xddot`` the path's plus the shift's
        (and the plan's angular motion for 6-D tasks).
        """
        robot, m, d, fid, dim = self.robot, self.model, self.data, self.fid, self.dim
        traj, path, n = self.traj, self.path, self.n
        Q, V, A = traj.q[k], traj.v[k], traj.a[k]
        xd, xdd = self._xd, self._xdd
        R_ref = None
        if dim == 6:
            pin.forwardKinematics(m, d, Q, V, A)
            pin.updateFramePlacement(m, d, fid)
            R_ref = d.oMf[fid].rotation.copy()
            xd[3:] = pin.getFrameVelocity(m, d, fid, pin.LOCAL_WORLD_ALIGNED).angular
            xdd[3:] = pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED).angular
        target = path.position(t) - n * depth
        q = robot.integrate(Q, self.dq)
        err = self._err
        for _ in range(iterations):
            pin.framesForwardKinematics(m, d, q)
            oMf = d.oMf[fid]
            err[:3] = target - oMf.translation
            if R_ref is not None:
                err[3:] = pin.log3(R_ref @ oMf.rotation.T)
            if float(err @ err) < 1e-26:
                break
            J = pin.computeFrameJacobian(m, d, q, fid, pin.LOCAL_WORLD_ALIGNED)[:dim]
            q = robot.integrate(q, self._pinv_apply(J, err))
        J = pin.computeFrameJacobian(m, d, q, fid, pin.LOCAL_WORLD_ALIGNED)[:dim]
        xd[:3] = path.velocity(t) - n * rate
        xdd[:3] = path.acceleration(t) - n * acc
        v = V + self._pinv_apply(J, xd - J @ V)
        pin.forwardKinematics(m, d, q, v, self._zero)
        bias = pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
        self._bias[:3] = bias.linear
        if dim == 6:
            self._bias[3:] = bias.angular
        a = A + self._pinv_apply(J, xdd - self._bias - J @ A)
        self.dq[:] = robot.difference(Q, q)
        return q, v, a
