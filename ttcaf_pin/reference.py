"""From a surface path and a desired force profile to the joint reference.

The chain (docs/theory.md, *The paper's scenario*):

1. :class:`CosinePath` gives the point on the surface, ``path(t)``;
2. :class:`ForceProfile` gives the desired normal force ``f_d(t) >= 0``;
3. :class:`TaskReference` turns ``f_d`` into the reference penetration
   ``delta_d(t)`` by inverting the *believed* contact law (``k_nominal`` for a
   spring) and places the reference contact point at
   ``path(t) - n delta_d(t)``, i.e. slightly inside the surface: in TTCAF, force
   tracking comes from this reference, the estimator only cancels the force;
4. :func:`plan_joint_reference` solves the inverse kinematics along it, at
   constant orientation of the contact frame (6-D task when the arm has 6 or
   more joints, position only otherwise), redundancy resolved by a null-space
   posture term, and returns ``q_d, qdot_d, qddot_d`` sampled at the control
   rate (:class:`JointTrajectory`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from . import compiled
from .contact import ContactModel, Plane
from .estimators import TaskHints
from .exceptions import ConfigurationError, ReferenceEnded, UnreachablePath
from .paths import PATHS
from .paths import projected as _proj
from .paths.base import Path
from .robot import Robot
from .surfaces.base import Surface

__all__ = [
    "CosinePath",
    "ForceProfile",
    "TaskReference",
    "JointTrajectory",
    "inverse_kinematics",
    "plan_joint_reference",
    "StreamingTrajectory",
    "joint_reference",
    "REFERENCE_MODES",
    "AUTO_PLANNED_SAMPLES",
    "ORIENTATIONS",
    "normal_rotation",
    "target_rotation",
    "ik_seeds",
    "start_configuration",
]


def _vec3(x, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.size != 3 or not np.all(np.isfinite(a)):
        raise ConfigurationError(f"{what} must be 3 finite numbers, got {x!r}")
    return a


@dataclass(frozen=True)
class CosinePath(Path):
    """Back-and-forth path ``p(t) = start + (end - start)(1 - cos(2 pi t / period)) / 2`` (m).

    With the paper's ``start = (1.2, 0, 1)``, ``end = (1.2, 0, 0)``, ``period = 20 s``
    this is ``z = 0.5 cos(pi t / 10) + 0.5``. Registered as path ``"line"``.
    """

    name: ClassVar[str] = "line"
    start: np.ndarray
    end: np.ndarray
    period: float

    def __post_init__(self):
        object.__setattr__(self, "start", _vec3(self.start, "path start"))
        object.__setattr__(self, "end", _vec3(self.end, "path end"))
        if not (math.isfinite(self.period) and self.period > 0):
            raise ConfigurationError(f"path period must be > 0 s, got {self.period!r}")

    def position(self, t: float) -> np.ndarray:
        w = 2.0 * math.pi / self.period
        return self.start + (self.end - self.start) * (1.0 - math.cos(w * t)) / 2.0

    def velocity(self, t: float) -> np.ndarray:
        w = 2.0 * math.pi / self.period
        return (self.end - self.start) * (w * math.sin(w * t) / 2.0)

    def acceleration(self, t: float) -> np.ndarray:
        w = 2.0 * math.pi / self.period
        return (self.end - self.start) * (w * w * math.cos(w * t) / 2.0)

    def positions(self, ts: ArrayLike) -> np.ndarray:
        """:meth:`position` at every time of ``ts`` (s), as an ``(len(ts), 3)`` array (m)."""
        w = 2.0 * math.pi / self.period
        c = (1.0 - np.cos(w * np.asarray(ts, dtype=float)))[:, None]
        return self.start + (self.end - self.start) * c / 2.0

    def params(self) -> dict:
        return {"start": self.start.tolist(), "end": self.end.tolist(), "period": self.period}


PATHS.register(CosinePath)


@dataclass(frozen=True)
class ForceProfile:
    """Desired normal force ``f_d(t) = offset + amplitude sin(2 pi frequency t)`` (N).

    The paper's comparison uses ``0.3 + 0.2 sin(2 pi t)``: ``frequency = 1`` Hz
    (the paper also prints ``sin(pi t)``, i.e. 0.5 Hz; one option away).
    """

    offset: float
    amplitude: float = 0.0
    frequency: float = 0.0

    def __post_init__(self):
        for k in ("offset", "amplitude", "frequency"):
            if not math.isfinite(getattr(self, k)):
                raise ConfigurationError(f"force {k} must be finite, got {getattr(self, k)!r}")
        if self.frequency < 0:
            raise ConfigurationError(f"force frequency must be >= 0 Hz, got {self.frequency}")
        if self.offset - abs(self.amplitude) < 0:
            raise ConfigurationError(
                f"desired force must stay >= 0 N (a contact cannot pull): offset {self.offset} "
                f"< |amplitude| {abs(self.amplitude)}"
            )

    @property
    def max(self) -> float:
        return self.offset + abs(self.amplitude)

    def value(self, t: float) -> float:
        return self.offset + self.amplitude * math.sin(2.0 * math.pi * self.frequency * t)

    def rate(self, t: float) -> float:
        w = 2.0 * math.pi * self.frequency
        return self.amplitude * w * math.cos(w * t)

    def accel(self, t: float) -> float:
        w = 2.0 * math.pi * self.frequency
        return -self.amplitude * w * w * math.sin(w * t)

    def values(self, ts: ArrayLike) -> np.ndarray:
        """:meth:`value` at every time of ``ts`` (s) (N)."""
        ts = np.asarray(ts, dtype=float)
        return self.offset + self.amplitude * np.sin(2.0 * math.pi * self.frequency * ts)


@dataclass
class TaskReference:
    """Reference contact point and force in task space.

    Args:
        plane: The contact surface (believed geometry).
        path: Point on the surface over time.
        force: Desired normal force.
        belief: The contact law the controller believes (``k_nominal``): the
            reference penetration is ``delta_d = belief.penetration_for(f_d)``.
        surface: A curved believed surface (:class:`~ttcaf_pin.surfaces.Surface`),
            or ``None`` for the plane. With one, the path is projected onto it
            and the force acts along its local normal (:mod:`ttcaf_pin.paths.projected`);
            ``plane`` is then its nominal tangent plane (what tuning reads).
        follow_normal: The tool axis (3,) when the contact frame's rotation follows
            the local normal along the path (``orientation = "normal"`` on a curved
            surface), else ``None``.
    """

    plane: Plane
    path: Path
    force: ForceProfile
    belief: ContactModel
    surface: Surface | None = None
    follow_normal: np.ndarray | None = None

    def __post_init__(self):
        if self.surface is not None and isinstance(self.surface, Plane):
            self.plane, self.surface = self.surface, None  # a plane is the plane case

    @property
    def curved(self) -> bool:
        """The surface is not a plane (the reference projects onto it)."""
        return self.surface is not None

    def normal(self, t: float) -> np.ndarray:
        """The (believed) outward normal the force acts along at ``t`` (3,)."""
        return self.plane.normal if self.surface is None else _proj.normal(self, t)

    def normals(self, ts: ArrayLike) -> np.ndarray:
        """:meth:`normal` at every time of ``ts`` (s), ``(len(ts), 3)``."""
        if self.surface is None:
            return np.tile(self.plane.normal, (len(np.asarray(ts).reshape(-1)), 1))
        return _proj.normals(self, ts)

    def penetration(self, t: float) -> tuple[float, float, float]:
        """``(delta_d, delta_d_dot, delta_d_ddot)`` at ``t`` (m, m/s, m/s^2).

        Derivatives by the implicit function theorem on ``F(delta) = f_d``:
        ``delta' = f_d' / F'(delta)``, ``delta'' = (f_d'' - F''(delta) delta'^2) / F'(delta)``
        (``F''`` by a central difference of the believed stiffness).
        """
        f, fd, fdd = self.force.value(t), self.force.rate(t), self.force.accel(t)
        if f <= 0.0:
            return 0.0, 0.0, 0.0
        d = self.belief.penetration_for(f)
        k = self.belief.stiffness(d)
        if not (k > 0 and math.isfinite(k)):
            return d, 0.0, 0.0
        dd = fd / k
        h = max(1e-9, 1e-4 * d)
        k2 = (self.belief.stiffness(d + h) - self.belief.stiffness(max(d - h, 0.0))) / (
            d + h - max(d - h, 0.0)
        )
        ddd = (fdd - k2 * dd * dd) / k
        return d, dd, ddd

    def point(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference contact point ``path(t) - n delta_d(t)`` and its two derivatives."""
        if self.surface is not None:
            return _proj.point(self, t)
        n = self.plane.normal
        d, dd, ddd = self.penetration(t)
        return (
            self.path.position(t) - n * d,
            self.path.velocity(t) - n * dd,
            self.path.acceleration(t) - n * ddd,
        )

    def penetration_samples(self, ts: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`penetration` at every time of ``ts`` (s): three arrays (m, m/s, m/s^2).

        One array pass for the built-in sine force profile and a constant-stiffness
        belief (spring, Kelvin-Voigt), equal to :meth:`penetration` to rounding
        (tested); any other profile or belief calls :meth:`penetration` per time.
        """
        ts = np.asarray(ts, dtype=float).reshape(-1)
        from .contact import KelvinVoigt, Spring

        if (
            type(self).penetration is not TaskReference.penetration
            or type(self.force) is not ForceProfile
            or type(self.belief) not in (Spring, KelvinVoigt)
        ):
            rows = np.array([self.penetration(float(t)) for t in ts]).reshape(-1, 3)
            return rows[:, 0].copy(), rows[:, 1].copy(), rows[:, 2].copy()
        force, k = self.force, self.belief.k
        wf = 2.0 * math.pi * force.frequency
        s = np.sin(wf * ts)
        on = force.offset + force.amplitude * s > 0.0  # no force, no penetration
        d = np.where(on, force.offset + force.amplitude * s, 0.0) / k
        dd = np.where(on, force.amplitude * wf * np.cos(wf * ts), 0.0) / k
        ddd = np.where(on, -force.amplitude * wf * wf * s, 0.0) / k  # constant k: F'' = 0
        return d, dd, ddd

    def point_samples(self, ts: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`point` at every time of ``ts`` (s): three ``(len(ts), 3)`` arrays
        (m, m/s, m/s^2), what the compiled planner takes.

        One array pass for the built-in plane and cosine path (with
        :meth:`penetration_samples`), equal to :meth:`point` to rounding (tested);
        a subclass, another surface or path calls :meth:`point` once per time.
        """
        ts = np.asarray(ts, dtype=float).reshape(-1)
        if not (
            type(self) is TaskReference
            and type(self.path) is CosinePath
            and type(self.plane) is Plane
        ):
            rows = [self.point(float(t)) for t in ts]
            P, Pd, Pdd = (np.array([r[i] for r in rows]).reshape(-1, 3) for i in range(3))
            return P, Pd, Pdd
        n, path = self.plane.normal, self.path
        d, dd, ddd = self.penetration_samples(ts)
        w = 2.0 * math.pi / path.period
        dp = path.end - path.start
        wt = w * ts
        P = path.start + dp * ((1.0 - np.cos(wt)) / 2.0)[:, None] - n * d[:, None]
        Pd = dp * (w * np.sin(wt) / 2.0)[:, None] - n * dd[:, None]
        Pdd = dp * (w * w * np.cos(wt) / 2.0)[:, None] - n * ddd[:, None]
        return P, Pd, Pdd

    def desired_force(self, t: float) -> np.ndarray:
        """Desired force vector (N, world): the robot pushes along ``-n``."""
        return -self.normal(t) * self.force.value(t)

    def points(self, ts: ArrayLike) -> np.ndarray:
        """The reference contact points of :meth:`point` at every time of ``ts`` (s),
        ``(len(ts), 3)`` (m): one array pass for a logged run."""
        if self.surface is not None:
            return _proj.points(self, ts)
        f = self.force.values(ts)
        d = self.belief.penetrations_for(np.where(f > 0.0, f, 0.0))
        return self.path.positions(ts) - d[:, None] * self.plane.normal

    def desired_forces(self, ts: ArrayLike) -> np.ndarray:
        """:meth:`desired_force` at every time of ``ts`` (s), ``(len(ts), 3)`` (N)."""
        if self.surface is not None:
            return -self.force.values(ts)[:, None] * _proj.normals(self, ts)
        return -self.force.values(ts)[:, None] * self.plane.normal

    def hints(self, duration: float, samples: int = 2001) -> TaskHints:
        """Magnitudes an estimator may size itself with (largest f_d, delta_d, |delta_d_dot|)."""
        ts = np.linspace(0.0, duration, samples)
        d, dd, _ = self.penetration_samples(ts)
        f = (
            self.force.values(ts)
            if type(self.force) is ForceProfile
            else np.array([self.force.value(t) for t in ts])
        )
        return TaskHints(
            f_max=float(f.max()), delta_max=float(d.max()), delta_dot_max=float(np.abs(dd).max())
        )


@dataclass
class JointTrajectory:
    """Joint reference sampled at the control period.

    Attributes:
        dt: Sample period (s). Sample ``k`` is at ``t = k dt``.
        q: (N, nq) Pinocchio configurations.
        v: (N, nv) joint velocities.
        a: (N, nv) joint accelerations.
        p: (N, 3) reference contact points (world, m).
    """

    dt: float
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    p: np.ndarray

    def __len__(self) -> int:
        return self.q.shape[0]

    def index(self, t: float) -> int:
        """Index of the sample a controller uses at time ``t`` (s): the nearest one.

        Raises:
            ReferenceEnded: ``t`` is outside the reference (nothing is clamped).
        """
        x = t * (1.0 / self.dt) + 0.5
        k = int(x)
        if x < 0 or k >= len(self):
            raise ReferenceEnded(
                f"t = {t:.6g} s is outside the joint reference, which covers "
                f"[0, {(len(self) - 1) * self.dt:.6g}] s"
            )
        return k


def _task_error(robot: Robot, q, p_target, R_target, out: np.ndarray, data=None) -> np.ndarray:
    d = robot.data if data is None else data
    pin.framesForwardKinematics(robot.model, d, q)
    oMf = d.oMf[robot.frame_id]
    out[:3] = p_target - oMf.translation
    if out.size == 6:
        out[3:] = pin.log3(R_target @ oMf.rotation.T)  # world-axes rotation error
    return out


def _task_jacobian(robot: Robot, q, dim: int, data=None) -> np.ndarray:
    J = pin.computeFrameJacobian(
        robot.model, robot.data if data is None else data, q, robot.frame_id,
        pin.LOCAL_WORLD_ALIGNED,
    )  # fmt: skip
    return J[:dim]


def _ik_unreachable_message(robot: Robot, p_target, residual: float) -> str:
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
        J = _task_jacobian(robot, q, dim, data)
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
        raise UnreachablePath(_ik_unreachable_message(robot, p_target, norm))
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


def normal_rotation(R_hint, tool_axis, normal) -> np.ndarray:
    """The contact frame's rotation with its approach axis pointing into the surface.

    ``R`` (world from frame) such that ``R tool_axis = -normal`` (the outward
    normal points to the free side, the tool points the other way), chosen
    nearest ``R_hint``: ``R = R_a R_hint`` with ``R_a`` the smallest rotation
    taking ``R_hint tool_axis`` onto ``-normal`` (about their cross product).
    That leaves the spin about the axis to the hint (the posture). Opposite
    vectors (the hint points the tool straight out of the surface) turn by pi
    about the hint's frame axis most orthogonal to the tool axis.
    """
    R_hint = np.asarray(R_hint, dtype=float)
    a = R_hint @ (np.asarray(tool_axis, dtype=float) / np.linalg.norm(tool_axis))
    b = -np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    c = float(a @ b)
    axis = np.cross(a, b)
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        if c > 0:
            return R_hint.copy()
        cols = R_hint.T @ a  # tool axis in the hint frame
        k = int(np.argmin(np.abs(cols)))
        axis = R_hint[:, k] - a * float(R_hint[:, k] @ a)
        axis /= np.linalg.norm(axis)
        return pin.AngleAxis(math.pi, axis).matrix() @ R_hint
    return pin.AngleAxis(math.atan2(s, c), axis / s).matrix() @ R_hint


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


class _ReferenceSolver:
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
        J0 = _task_jacobian(robot, self.q0, dim, d)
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
    #: when set (:func:`_compiled_planner`), else ``None``: the Python steps below.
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
            R, w, alpha = _proj.rotation(self.task, t, *self._follow)
        try:
            q = inverse_kinematics(robot, p, R, seed, tol=1e-11, max_iter=30, wrap=False, data=d)
        except UnreachablePath as exc:
            raise UnreachablePath(f"path unreachable at t = {t:.3f} s: {exc}") from None
        J = _task_jacobian(robot, q, dim, d)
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
                f"{_ik_unreachable_message(self.robot, P[0], residual)}"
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


def _samples(duration: float, rate: float) -> tuple[float, int]:
    if not (rate > 0 and math.isfinite(rate)):
        raise ConfigurationError(f"control_rate must be > 0 Hz, got {rate!r}")
    if not (duration >= 0 and math.isfinite(duration)):
        raise ConfigurationError(f"reference duration must be >= 0 s, got {duration!r}")
    return 1.0 / rate, int(round(duration * rate)) + 1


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


def _compiled_planner(sol: _ReferenceSolver):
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


def _use_compiled(sol: _ReferenceSolver, backend: str) -> None:
    """Give ``sol`` the compiled planner under ``backend`` (``"auto"``: when available)."""
    if backend not in ("auto", "native", "python"):
        raise ConfigurationError(
            f"unknown planner backend {backend!r}; valid: auto, native, python"
        )
    sol.compiled = _compiled_planner(sol) if backend != "python" else None
    if sol.compiled is None and backend == "native":
        raise ConfigurationError(
            f'planner backend "native" but {compiled.unavailable_reason() or "no ReferencePlanner"}'
        )


def _plan_compiled(planner, sol: _ReferenceSolver, progress, chunk: int = 1000):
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
                f"{_ik_unreachable_message(sol.robot, P[k], residual)}"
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
    dt, n = _samples(duration, rate)
    sol = _ReferenceSolver(robot, task, dt, n, q_start, posture_gain, R_target, False)
    _use_compiled(sol, backend)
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


class _Column:
    """``traj.q``, ``traj.v``, ``traj.a``, ``traj.p`` of a :class:`StreamingTrajectory`:
    integer indexing only (``traj.q[k]``), solved on demand."""

    __slots__ = ("_traj", "_i")

    def __init__(self, traj: StreamingTrajectory, i: int):
        self._traj, self._i = traj, i

    def __getitem__(self, k):
        if isinstance(k, slice) or not isinstance(k, int | np.integer):
            raise TypeError(
                "a streaming reference is looked up one sample at a time (traj.q[k], k an "
                "integer); plan it (plan_joint_reference) for arrays"
            )
        return self._traj._row(int(k))[self._i]

    def __len__(self) -> int:
        return len(self._traj)


class StreamingTrajectory:
    """The joint reference of :func:`plan_joint_reference`, solved one sample at a time.

    Nothing is planned ahead: a run or a robot loop of any length starts at
    once and keeps only a few samples in memory. Sample ``k`` is solved when it
    is first asked for, from sample ``k - 1`` (the same warm-started Newton
    steps, velocity and acceleration as the planned mode, in the same order:
    the samples are equal to the planned ones to rounding; a redundant arm's
    central difference of ``qdot_d`` solves one sample ahead). Looking up
    forward is cheap (the samples in between are solved); looking up a sample
    older than the last three restarts the solver from sample 0 (the results
    are the same, the cost is that of the samples solved again).

    Past the end (``k >= len(traj)``) or before 0 is an
    :class:`~ttcaf_pin.exceptions.ReferenceEnded` error, never a clamp; a joint
    limit is checked per sample, when it is solved (:class:`UnreachablePath`
    mid-run, not before the first step as with the planned mode).

    Args: as :func:`plan_joint_reference` (``duration`` in s may be very long:
    memory does not depend on it). With ``backend="auto"`` each sample is solved
    by the compiled planner when the extension is available (the planned
    mode's numbers, one sample per call, about 10x faster per sample than the
    Python steps).

    Attributes:
        dt: Sample period (s).
        q, v, a, p: Integer-indexed columns (``traj.q[k]``: nq, ...), like
            :class:`JointTrajectory`'s arrays. The rows returned are the
            solver's buffers, valid until three more samples are solved: copy
            to keep them.
    """

    _WINDOW = 4  # samples kept: k - 1, k, k + 1 (central difference) and one spare

    def __init__(
        self,
        robot: Robot,
        task: TaskReference,
        duration: float,
        rate: float,
        q_start: ArrayLike,
        *,
        posture_gain: float = 1.0,
        check_limits: bool = True,
        R_target=None,
        backend: str = "auto",
    ):
        self.dt, self._n = _samples(duration, rate)
        self.duration = float(duration)
        self._sol = _ReferenceSolver(
            robot, task, self.dt, self._n, q_start, posture_gain, R_target, check_limits
        )
        _use_compiled(self._sol, backend)
        W = self._WINDOW
        self._Q = np.zeros((W, robot.nq))
        self._V = np.zeros((W, robot.nv))
        self._A = np.zeros((W, robot.nv))  # the solver's a (before any difference)
        self._P = np.zeros((W, 3))
        self._out = np.zeros((W, robot.nv))  # the acceleration handed out
        self._hi = -1  # the newest sample solved
        self._diff = self._sol.redundant and self._n > 2
        self.q, self.v, self.a, self.p = (_Column(self, i) for i in range(4))
        # sample 0 is kept for good (controllers and tools read traj.q[0])
        self._first = tuple(np.array(x, dtype=float) for x in self._row(0))

    def __len__(self) -> int:
        return self._n

    def sample(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q_d, v_d, a_d)`` of sample ``k`` (``t = k dt``): the controller's lookup.

        Raises:
            ReferenceEnded: ``k`` outside ``0 .. len(self) - 1``.
            UnreachablePath: The sample cannot be reached or leaves the joint limits.
        """
        row = self._row(k)
        return row[0], row[1], row[2]

    def _row(self, k: int):
        if not 0 <= k < self._n:
            raise ReferenceEnded(
                f"sample {k} (t = {k * self.dt:.6g} s) is outside the streaming reference, "
                f"which covers [0, {(self._n - 1) * self.dt:.6g}] s"
            )
        first = getattr(self, "_first", None)
        if k == 0 and first is not None:
            return first
        last = self._n - 1
        if self._diff:  # the difference needs the neighbours (two on one side at the ends)
            need = min(k + (2 if k == 0 else 1), last)
            low = max(k - (2 if k == last else 1), 0)
        else:
            need = low = k
        if low < self._hi - (self._WINDOW - 1):  # fallen out of the window: solve again
            self._sol.restart()
            self._hi = -1
        W = self._WINDOW
        while self._hi < need:
            q, v, a, p = self._sol.next()
            self._hi += 1
            i = self._hi % W
            self._Q[i], self._V[i], self._A[i], self._P[i] = q, v, a, p
        i = k % W
        if not self._diff:
            return self._Q[i], self._V[i], self._A[i], self._P[i]
        # np.gradient(V, dt, edge_order=2), one sample at a time
        V, out, dt = self._V, self._out[i], self.dt
        if k == 0:
            out[:] = (-1.5 / dt) * V[0] + (2.0 / dt) * V[1 % W] + (-0.5 / dt) * V[2 % W]
        elif k == self._n - 1:
            out[:] = (0.5 / dt) * V[(k - 2) % W] + (-2.0 / dt) * V[(k - 1) % W] + (1.5 / dt) * V[i]
        else:
            np.subtract(V[(k + 1) % W], V[(k - 1) % W], out=out)
            out /= 2.0 * dt
        return self._Q[i], self._V[i], out, self._P[i]


#: Values of a scenario's ``task.reference`` (:func:`joint_reference`).
REFERENCE_MODES = ("auto", "planned", "streaming")
#: ``"auto"`` plans a reference of at most this many samples and streams a longer one.
AUTO_PLANNED_SAMPLES = 60_001


def joint_reference(
    robot: Robot,
    task: TaskReference,
    duration: float,
    rate: float,
    q_start: ArrayLike,
    *,
    mode: str = "auto",
    **kwargs,
) -> JointTrajectory | StreamingTrajectory:
    """The joint reference in ``mode``: ``"planned"`` (:func:`plan_joint_reference`),
    ``"streaming"`` (:class:`StreamingTrajectory`) or ``"auto"``: planned up to
    :data:`AUTO_PLANNED_SAMPLES` samples (60 s at 1 kHz), streaming beyond.

    ``kwargs``: those of :func:`plan_joint_reference` (``progress`` only for planned).
    """
    if mode not in REFERENCE_MODES:
        raise ConfigurationError(
            f"unknown reference mode {mode!r}; valid: {', '.join(REFERENCE_MODES)}"
        )
    _, n = _samples(duration, rate)
    if mode == "auto":
        mode = "planned" if n <= AUTO_PLANNED_SAMPLES else "streaming"
    if mode == "planned":
        return plan_joint_reference(robot, task, duration, rate, q_start, **kwargs)
    kwargs.pop("progress", None)
    return StreamingTrajectory(robot, task, duration, rate, q_start, **kwargs)
