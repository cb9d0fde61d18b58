"""The joint reference planner: inverse kinematics along the task reference, sample by sample.

:func:`plan_joint_reference` solves the inverse kinematics along the reference
contact point of a :class:`~ttcaf_pin.task.spec.TaskReference` at constant
orientation of the contact frame (6-D task when the arm has 6 or more joints,
position only otherwise), redundancy resolved by a null-space posture term,
and returns ``q_d, qdot_d, qddot_d`` (rad, rad/s, rad/s^2) sampled at the
control rate (:class:`~ttcaf_pin.task.trajectory.JointTrajectory`).
:class:`ReferenceSolver` is the one sample loop, run in Python or by the
compiled planner (``_ttcaf_pin_native.ReferencePlanner``, reached through
:mod:`ttcaf_pin.compiled`); the streaming mode (:mod:`ttcaf_pin.task.streaming`)
runs it too.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .. import compiled
from ..exceptions import ConfigurationError, UnreachablePath
from ..paths import projected as proj
from ..robot import Robot
from .ik import ik_unreachable_message, inverse_kinematics, task_jacobian
from .spec import TaskReference
from .trajectory import JointTrajectory

__all__ = [
    "plan_joint_reference",
    "ReferenceSolver",
    "sample_grid",
    "use_compiled",
    "compiled_planner",
]


class ReferenceSolver:
    """The joint reference, one sample after the other (both modes run this).

    Sample ``k`` (``t = k dt``): Newton inverse kinematics of ``task.point(t)``
    seeded by the previous solution advanced by its velocity and acceleration,
    ``qdot_d = J^+ xdot`` (+ ``N k0 (q_start - q)`` on a redundant arm) and
    ``qddot_d = J^+ (xddot - Jdot qdot_d)``, on a Pinocchio ``Data`` of its own.
    """

    def __init__(self, robot, task, dt, n, q_start, posture_gain, R_target, check_limits):
        self.robot, self.task, self.dt, self.n = robot, task, dt, n
        self.model, self.fid = robot.model, robot.frame_id
        self.data = robot.model.createData()
        m, d, fid = self.model, self.data, self.fid
        self.q0 = np.asarray(q_start, dtype=float).copy()
        self.dim = dim = 6 if robot.nv >= 6 else 3
        pin.framesForwardKinematics(m, d, self.q0)
        if dim == 6:
            self.R = d.oMf[fid].rotation.copy() if R_target is None else np.asarray(R_target)
        else:
            self.R = None
        J0 = task_jacobian(robot, self.q0, dim, d)
        rank = np.linalg.matrix_rank(J0, tol=1e-8)
        self.redundant = robot.nv > rank
        self.posture_gain = posture_gain
        self.check_limits = check_limits
        axis = getattr(task, "follow_normal", None)
        self._follow = None if (dim != 6 or axis is None) else (self.R.copy(), axis)
        self._xdot = np.zeros(dim)
        self._xddot = np.zeros(dim)
        self._zero = np.zeros(robot.nv)
        self._eye = np.eye(robot.nv)
        self.restart()

    #: The compiled planner (``_ttcaf_pin_native.ReferencePlanner``) :meth:`next` runs
    #: when set (:func:`compiled_planner`), else ``None``: the Python steps below.
    compiled = None

    def restart(self) -> None:
        """Back to before sample 0."""
        self.k = -1
        self.q = self.q0
        self.v = np.zeros(self.robot.nv)
        self.a_seed = self.v
        self.v_prev = None
        if self.compiled is not None:
            self.compiled.restart()

    def next(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Solve the next sample: ``(q, v, a, p)`` (new arrays; ``a`` before any
        central difference)."""
        if self.compiled is not None:
            return self._next_compiled()
        robot, m, d, fid, dim, dt = self.robot, self.model, self.data, self.fid, self.dim, self.dt
        k = self.k + 1
        t = k * dt
        p, pd, pdd = self.task.point(t)
        q, v = self.q, self.v
        seed = q if k == 0 else robot.integrate(q, v * dt + 0.5 * self.a_seed * dt * dt)
        R, w, alpha = self.R, None, None
        if self._follow is not None:  # the rotation follows the local normal
            R, w, alpha = proj.rotation(self.task, t, *self._follow)
        try:
            q = inverse_kinematics(robot, p, R, seed, tol=1e-11, max_iter=30, wrap=False, data=d)
        except UnreachablePath as exc:
            raise UnreachablePath(f"path unreachable at t = {t:.3f} s: {exc}") from None
        J = task_jacobian(robot, q, dim, d)
        Jp = np.linalg.pinv(J, rcond=1e-10)
        xdot, xddot = self._xdot, self._xddot
        xdot[:3] = pd
        if w is not None:
            xdot[3:] = w
        v = Jp @ xdot
        if self.redundant:
            v += (self._eye - Jp @ J) @ (self.posture_gain * robot.difference(q, self.q0))
        pin.forwardKinematics(m, d, q, v, self._zero)
        acc = pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
        xddot[:3] = pdd - acc.linear
        if dim == 6:
            xddot[3:] = -acc.angular if alpha is None else alpha - acc.angular
        a = Jp @ xddot
        # A redundant arm's null-space motion is fixed by the seed alone (Newton
        # corrects in the row space of J): extrapolate with the full acceleration
        # (backward difference of qdot_d, null-space part included), so that
        # q_d is consistent with qdot_d to O(dt^2), not O(dt).
        self.a_seed = (v - self.v_prev) / dt if (self.redundant and k > 0) else a
        self.v_prev = v
        self.k, self.q, self.v = k, q, v
        if self.check_limits:
            self._check(k, q, p)
        return q, v, a, p

    def _next_compiled(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`next` by the compiled planner (the same steps, the same order)."""
        k = self.k + 1
        k0, block = getattr(self, "_block", (-1, None))
        if block is None or not k0 <= k < k0 + len(block[0]):  # task samples, 256 at a time
            k0 = k
            block = self.task.point_samples(np.arange(k, min(k + 256, self.n)) * self.dt)
            self._block = (k0, block)
        i = k - k0
        P, Pd, Pdd = (x[i : i + 1] for x in block)
        Q, V, A, done, residual = self.compiled.solve(P, Pd, Pdd)
        if done == 0:
            raise UnreachablePath(
                f"path unreachable at t = {k * self.dt:.3f} s: "
                f"{ik_unreachable_message(self.robot, P[0], residual)}"
            )
        self.k, self.q, self.v = k, Q[0], V[0]
        if self.check_limits:
            self._check(k, Q[0], P[0])
        return Q[0], V[0], A[0], P[0]

    def _check(self, k: int, q: np.ndarray, p: np.ndarray) -> None:
        robot = self.robot
        ang = q if robot.all_plain else robot.angles_from_q(q)
        lo, hi = robot.lower, robot.upper
        bad = (ang < lo - 1e-9) | (ang > hi + 1e-9)
        if bad.any():
            _limit_error(robot, k * self.dt, int(np.argmax(bad)), ang, p)


def _limit_error(robot: Robot, t: float, j: int, ang: np.ndarray, p: np.ndarray):
    lo, hi = robot.lower, robot.upper
    raise UnreachablePath(
        f"path leaves the joint limits at t = {t:.3f} s: joint "
        f"{robot.joint_names[j]!r} = {ang[j]:.4f} outside [{lo[j]:.4f}, {hi[j]:.4f}] "
        f"(reference point {np.round(p, 4).tolist()})"
    )


def sample_grid(duration: float, rate: float) -> tuple[float, int]:
    """``(dt, n)``: the sample period (s) and the number of samples of ``duration`` (s)
    at ``rate`` (Hz), both ends included."""
    if not (rate > 0 and math.isfinite(rate)):
        raise ConfigurationError(f"control_rate must be > 0 Hz, got {rate!r}")
    if not (duration >= 0 and math.isfinite(duration)):
        raise ConfigurationError(f"reference duration must be >= 0 s, got {duration!r}")
    return 1.0 / rate, int(round(duration * rate)) + 1


def compiled_planner(sol: ReferenceSolver):
    """The compiled planner for ``sol``'s problem, or ``None`` (no extension)."""
    mod = compiled.load()
    if mod is None or not hasattr(mod, "ReferencePlanner"):
        return None
    if sol._follow is not None:  # a rotation that follows a curved surface: Python steps
        return None
    R = np.zeros((0, 0)) if sol.R is None else np.asarray(sol.R, dtype=float)
    return mod.ReferencePlanner(
        sol.model, int(sol.fid), sol.q0, R, bool(sol.redundant), float(sol.posture_gain),
        float(sol.dt),
    )  # fmt: skip


def use_compiled(sol: ReferenceSolver, backend: str) -> None:
    """Give ``sol`` the compiled planner under ``backend`` (``"auto"``: when available)."""
    if backend not in ("auto", "native", "python"):
        raise ConfigurationError(
            f"unknown planner backend {backend!r}; valid: auto, native, python"
        )
    sol.compiled = compiled_planner(sol) if backend != "python" else None
    if sol.compiled is None and backend == "native":
        raise ConfigurationError(
            f'planner backend "native" but {compiled.unavailable_reason() or "no ReferencePlanner"}'
        )


def _plan_compiled(planner, sol: ReferenceSolver, progress, chunk: int = 1000):
    """``(Q, V, A, P)`` of all ``sol.n`` samples from the compiled planner (``A`` before
    any central difference), ``progress`` after every ``chunk`` samples."""
    n, dt = sol.n, sol.dt
    P, Pd, Pdd = sol.task.point_samples(np.arange(n) * dt)
    parts = []
    step = n if progress is None else chunk
    for k0 in range(0, n, step):
        k1 = min(k0 + step, n)
        Q, V, A, done, residual = planner.solve(P[k0:k1], Pd[k0:k1], Pdd[k0:k1])
        parts.append((Q, V, A))
        if done < k1 - k0:
            k = k0 + done
            raise UnreachablePath(
                f"path unreachable at t = {k * dt:.3f} s: "
                f"{ik_unreachable_message(sol.robot, P[k], residual)}"
            )
        if progress is not None and k1 < n:
            progress(k1, n)
    Q, V, A = (np.concatenate([p[i] for p in parts]) for i in range(3))
    return Q, V, A, P


def plan_joint_reference(
    robot: Robot,
    task: TaskReference,
    duration: float,
    rate: float,
    q_start: ArrayLike,
    *,
    posture_gain: float = 1.0,
    check_limits: bool = True,
    R_target=None,
    progress=None,
    backend: str = "auto",
) -> JointTrajectory:
    """Solve the inverse kinematics along the task reference at the control rate.

    The contact frame holds ``R_target`` (default: its orientation at
    ``q_start``; 6-D task) when the arm has 6 or more joints; a smaller arm
    follows the position only. At each
    sample the previous solution, advanced by its velocity, seeds Newton steps
    that converge to 1e-11 m. ``qdot_d = J^+ xdot + N k0 (q_start - q)`` (the
    null-space term only for redundant arms) and
    ``qddot_d = J^+ (xddot - Jdot qdot_d)``; for a redundant arm ``qddot_d`` is
    the central difference of ``qdot_d`` instead (so that it includes the
    null-space motion; second-order one-sided differences at the two ends).
    :class:`StreamingTrajectory` computes the same samples one by one.

    ``progress(k, n)``, when given, is called every 1000 samples and at the end.

    ``backend``: ``"auto"`` (default) runs the sample loop compiled
    (``_ttcaf_pin_native.ReferencePlanner``, the same operations in the same
    order, on :meth:`TaskReference.point_samples`) when the extension is
    available, else in Python; ``"native"`` requires the extension;
    ``"python"`` always runs in Python. The two agree to rounding (tests:
    ``q_d`` to 1e-12 rad, ``qdot_d`` to 1e-11 rad/s, ``qddot_d`` to 1e-9 rad/s^2
    on the paper's arm, a 6- and a 7-joint arm).

    Raises:
        UnreachablePath: A sample cannot be reached, or leaves the joint limits
            (the message gives the time, the point and the joint).
    """
    dt, n = sample_grid(duration, rate)
    sol = ReferenceSolver(robot, task, dt, n, q_start, posture_gain, R_target, False)
    use_compiled(sol, backend)
    if sol.compiled is not None:
        Q, V, A, P = _plan_compiled(sol.compiled, sol, progress)
    else:
        Q = np.zeros((n, robot.nq))
        V = np.zeros((n, robot.nv))
        A = np.zeros((n, robot.nv))
        P = np.zeros((n, 3))
        for k in range(n):
            Q[k], V[k], A[k], P[k] = sol.next()
            if progress is not None and k % 1000 == 999:
                progress(k + 1, n)
    if progress is not None:
        progress(n, n)
    if sol.redundant and n > 2:
        A = np.gradient(V, dt, axis=0, edge_order=2)
    if check_limits:
        ang = np.array([robot.angles_from_q(x) for x in Q]) if not robot.all_plain else Q
        lo, hi = robot.lower, robot.upper
        bad = (ang < lo - 1e-9) | (ang > hi + 1e-9)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            _limit_error(robot, k * dt, int(j), ang[k], P[k])
    return JointTrajectory(dt=dt, q=Q, v=V, a=A, p=P)
