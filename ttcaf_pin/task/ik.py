"""Inverse kinematics of the contact frame: Newton solves, the tool's rotation, start seeds.

Positions in m, rotations world from frame, angles in rad. The planner
(:mod:`ttcaf_pin.task.planner`) runs :func:`inverse_kinematics` at every
sample; :func:`start_configuration` finds the configuration at the path start
from the seeds of :func:`ik_seeds`, holding the rotation of
:func:`target_rotation` (``task.orientation``).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..exceptions import ConfigurationError, UnreachablePath
from ..paths.projected import normal_rotation
from ..robot import Robot

__all__ = [
    "inverse_kinematics",
    "task_jacobian",
    "ik_unreachable_message",
    "ORIENTATIONS",
    "normal_rotation",
    "target_rotation",
    "N_RANDOM_SEEDS",
    "ik_seeds",
    "start_configuration",
]


def _task_error(robot: Robot, q, p_target, R_target, out: np.ndarray, data=None) -> np.ndarray:
    d = robot.data if data is None else data
    pin.framesForwardKinematics(robot.model, d, q)
    oMf = d.oMf[robot.frame_id]
    out[:3] = p_target - oMf.translation
    if out.size == 6:
        out[3:] = pin.log3(R_target @ oMf.rotation.T)  # world-axes rotation error
    return out


def task_jacobian(robot: Robot, q, dim: int, data=None) -> np.ndarray:
    """The first ``dim`` rows (3: linear, 6: and angular) of the contact frame's Jacobian
    at ``q``, world-aligned axes (m/rad, rad/rad)."""
    J = pin.computeFrameJacobian(
        robot.model, robot.data if data is None else data, q, robot.frame_id,
        pin.LOCAL_WORLD_ALIGNED,
    )  # fmt: skip
    return J[:dim]


def ik_unreachable_message(robot: Robot, p_target, residual: float) -> str:
    """Why :func:`inverse_kinematics` fails: the frame, the target (m), the residual."""
    return (
        f"inverse kinematics of frame {robot.frame!r} does not reach "
        f"{np.round(p_target, 4).tolist()} (residual {residual:.3g})"
    )


def inverse_kinematics(
    robot: Robot,
    p_target: ArrayLike,
    R_target: ArrayLike | None = None,
    q_seed: ArrayLike | None = None,
    *,
    tol: float = 1e-11,
    max_iter: int = 100,
    posture: ArrayLike | None = None,
    posture_gain: float = 0.0,
    wrap: bool = True,
    data: pin.Data | None = None,
) -> np.ndarray:
    """Newton inverse kinematics of the contact frame (Pinocchio ``q``).

    Position only when ``R_target`` is ``None``; position and orientation
    (world-axes ``log3`` error) otherwise. Steps are damped least squares
    (Levenberg-Marquardt: the damping grows when a step does not reduce the
    error, so singular seeds do not diverge); with ``posture_gain > 0``
    a null-space pull towards ``posture`` is added. With ``wrap`` (default)
    a revolute angle that ends outside its limits is moved by whole turns
    into them (:meth:`Robot.wrap_angles`, nearest the seed): the pose is the
    same, the number is one the joint can take. Raises
    :class:`UnreachablePath` when it does not converge to ``tol`` (m / rad).
    ``data``: a Pinocchio ``Data`` to work in (default the robot's own).
    """
    dim = 3 if R_target is None else 6
    q = (robot.posture if q_seed is None else np.asarray(q_seed, dtype=float)).copy()
    err = np.zeros(dim)
    p_target = np.asarray(p_target, dtype=float)
    _task_error(robot, q, p_target, R_target, err, data)
    norm = float(np.linalg.norm(err))
    damping = 1e-9  # Levenberg-Marquardt: grows when a step fails, shrinks when it works
    eye = np.eye(dim)
    for _ in range(max_iter):
        if norm < tol and posture_gain == 0.0:
            break
        J = task_jacobian(robot, q, dim, data)
        JJt = J @ J.T
        accepted = False
        for _ in range(16):
            dq = J.T @ np.linalg.solve(JJt + damping * eye, err)
            if posture_gain > 0.0 and posture is not None:
                Jp = np.linalg.pinv(J, rcond=1e-10)
                dq += (np.eye(robot.nv) - Jp @ J) @ (posture_gain * robot.difference(q, posture))
            qn = robot.integrate(q, dq)
            e2 = _task_error(robot, qn, p_target, R_target, np.zeros(dim), data)
            n2 = float(np.linalg.norm(e2))
            if n2 < norm or n2 < tol:
                accepted = True
                damping = max(damping * 0.1, 1e-12)
                break
            damping *= 10.0
        if not accepted:
            break
        q, err = qn, e2
        if posture_gain > 0.0 and n2 < tol and float(np.linalg.norm(dq)) < tol:
            norm = n2
            break
        norm = n2
    if norm > max(tol * 1e3, 1e-8):
        raise UnreachablePath(ik_unreachable_message(robot, p_target, norm))
    if wrap:
        seed_angles = robot.angles_from_q(robot.posture if q_seed is None else q_seed)
        a = robot.angles_from_q(q)
        w = robot.wrap_angles(a, seed_angles)
        if np.any(w != a):
            q = robot.q_from_angles(w)
    return q


# ------------------------------------------------------------ tool orientation
#: Values of a scenario's ``task.orientation`` besides an explicit rotation.
ORIENTATIONS = ("normal", "keep")


def target_rotation(robot: Robot, orientation, normal, q_hint) -> np.ndarray | None:
    """Rotation the contact frame holds along the path, or ``None`` (position only).

    ``orientation``: ``"keep"`` (the frame's rotation at ``q_hint``),
    ``"normal"`` (:func:`normal_rotation` of the robot's :attr:`~Robot.tool_axis`,
    spin from ``q_hint``), or an explicit world-from-frame rotation: a 3 x 3
    matrix (rows) or ``[roll, pitch, yaw]`` in rad (``R = Rz(yaw) Ry(pitch)
    Rx(roll)``, Pinocchio's ``rpyToMatrix``). Arms with fewer than 6 joints
    follow the position only, whatever ``orientation`` says.
    """
    if robot.nv < 6:
        return None
    R_hint = robot.frame_pose(q_hint).rotation
    if isinstance(orientation, str):
        if orientation == "keep":
            return R_hint
        if orientation == "normal":
            return normal_rotation(R_hint, robot.tool_axis, normal)
        raise ConfigurationError(
            f"unknown orientation {orientation!r}; valid: {', '.join(ORIENTATIONS)}, "
            "a 3x3 rotation matrix or [roll, pitch, yaw] (rad)"
        )
    R = np.asarray(orientation, dtype=float)
    if R.shape == (3,) and np.all(np.isfinite(R)):
        return pin.rpy.rpyToMatrix(*R)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise ConfigurationError(
            f"orientation must be 'normal', 'keep', a 3x3 rotation matrix or [roll, pitch, yaw], "
            f"got {orientation!r}"
        )
    if np.abs(R @ R.T - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
        raise ConfigurationError("orientation matrix is not a rotation (R R^T != I or det < 0)")
    return R


# ---------------------------------------------------------------- IK seeds
#: Quasi-random seeds tried after the structured ones (fixed generator: deterministic).
N_RANDOM_SEEDS = 8


def _yaw_about_first_joint(robot: Robot, q, p_target) -> np.ndarray | None:
    """``q`` with the first revolute joint turned so the contact point faces ``p_target``
    (same azimuth about that joint's axis): the seed for targets behind the arm."""
    m, d = robot.model, robot.data
    for j in range(1, m.njoints):
        if m.nvs[j] == 1:
            break
    else:
        return None
    iv = m.idx_vs[j]
    if not robot.revolute[iv]:
        return None
    pin.forwardKinematics(m, d, q)
    pin.updateFramePlacement(m, d, robot.frame_id)
    S = np.asarray(d.joints[j].S, dtype=float).reshape(6, -1)[:, 0]
    axis = d.oMi[j].rotation @ S[3:]
    o = d.oMi[j].translation
    u = d.oMf[robot.frame_id].translation - o
    w = np.asarray(p_target, dtype=float) - o
    u -= axis * float(u @ axis)
    w -= axis * float(w @ axis)
    if np.linalg.norm(u) < 1e-6 or np.linalg.norm(w) < 1e-6:
        return None
    ang = math.atan2(float(np.cross(u, w) @ axis), float(u @ w))
    if abs(ang) < 1e-3:
        return None
    dv = np.zeros(robot.nv)
    dv[iv] = ang
    return robot.integrate(q, dv)


def ik_seeds(robot: Robot, p_target, seed=None, n_random: int = N_RANDOM_SEEDS) -> list[np.ndarray]:
    """Seeds (Pinocchio ``q``) for the start inverse kinematics, in the order tried.

    ``seed`` (default the robot's posture), then the posture, each with its
    first joint also turned to face ``p_target``, then the middle of the joint
    ranges, then ``n_random`` points drawn uniformly inside the limits (+-pi
    for continuous joints) by a generator with a fixed seed: the list, hence
    the solution, is the same on every run.
    """
    first = robot.posture if seed is None else np.asarray(seed, dtype=float)
    base = [first] if seed is None else [first, robot.posture]
    out: list[np.ndarray] = []
    for q in base:
        out.append(q.copy())
        yawed = _yaw_about_first_joint(robot, q, p_target)
        if yawed is not None:
            out.append(yawed)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
    out.append(robot.q_from_angles(0.5 * (lo + hi)))
    rng = np.random.default_rng(12345)
    for _ in range(n_random):
        out.append(robot.q_from_angles(rng.uniform(lo, hi)))
    return out


def start_configuration(
    robot: Robot,
    p_target,
    orientation="keep",
    normal=None,
    seed=None,
    *,
    n_random: int = N_RANDOM_SEEDS,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Configuration at the path start, and the rotation to hold along the path.

    Tries the seeds of :func:`ik_seeds` in order; for each, the target
    rotation comes from :func:`target_rotation` with that seed as the hint
    (so ``"keep"`` from the first seed is today's rule: the posture's
    orientation), and the first solution that converges with every joint
    inside its limits (revolute angles wrapped) is returned.

    Raises:
        UnreachablePath: No seed reaches the point inside the joint limits
            (the message gives the best residual).
    """
    p_target = np.asarray(p_target, dtype=float)
    errors = []
    for k, q_seed in enumerate(ik_seeds(robot, p_target, seed, n_random)):
        R = target_rotation(robot, orientation, normal, q_seed)
        try:
            q = inverse_kinematics(robot, p_target, R, q_seed)
        except UnreachablePath as exc:
            errors.append(str(exc))
            continue
        if robot.within_limits(robot.angles_from_q(q)):
            return q, R
        errors.append(f"seed {k}: solution outside the joint limits")
    what = "" if robot.nv < 6 else f" with orientation {orientation!r}"
    if robot.nv >= 6 and orientation != "keep" and _position_reachable(robot, p_target, seed):
        # the point is in reach: the rotation asked for is not (no silent fallback)
        axis = np.round(robot.tool_axis, 3).tolist()
        what += (
            f" (the point is in reach, but not with that tool rotation"
            f"{f' (tool axis {axis} along the normal)' if orientation == 'normal' else ''}: "
            'set task.orientation = "keep" or another rotation, or move the surface '
            "nearer the arm)"
        )
    raise UnreachablePath(
        f"inverse kinematics of frame {robot.frame!r} finds no configuration inside the "
        f"joint limits that reaches {np.round(p_target, 4).tolist()}{what} "
        f"({len(errors)} seeds tried; first: {errors[0] if errors else '-'})"
    )


def _position_reachable(robot: Robot, p_target, seed=None) -> bool:
    """Whether some seed of :func:`ik_seeds` reaches ``p_target`` (position only)
    inside the joint limits."""
    for q_seed in ik_seeds(robot, p_target, seed):
        try:
            q = inverse_kinematics(robot, p_target, None, q_seed)
        except UnreachablePath:
            continue
        if robot.within_limits(robot.angles_from_q(q)):
            return True
    return False
