"""Force/position controllers: TTCAF and the rows of the paper's comparison.

Every controller here is the same *inner tracking law* (SPEC section 4),

    tau = M (qdd_d + Lambda e_dot) + h + (0.5 Mdot + K) r    [+ J^T f_hat + rho r]

with ``e = q_d - q``, ``r = e_dot + Lambda e``, plus what it does with force
information:

* ``ttcaf`` (the paper): feed-forward ``J^T f_hat`` of an estimator (adaptive
  fuzzy by default) and the ``rho r`` term of Theorem 2.2, saturated
  (Remark 2.3). Force tracking comes from the reference penetration.
* ``no-force`` (paper Fig. 5): the inner law alone.
* ``sensor`` (paper Fig. 6): feed-forward of the measured force.
* ``spr``, ``ttc``, ``ttca`` (SPEC section 5): a position-controlled arm (no
  feed-forward) whose reference is pushed along the surface normal by an
  outer force loop fed by a force signal (sensor by default, any estimator on
  request).
* ``ttcaf-fb`` (beyond the paper): TTCAF plus a TTC outer loop on its own
  estimate ``f_hat``: force feedback without a sensor.

The sampled interface is what a robot loop calls: :meth:`Controller.reset`
once, then :meth:`Controller.step` once per control period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from .estimators import ForceEstimator, TaskHints, make_estimator
from .exceptions import ConfigurationError, UnknownName
from .reference import JointTrajectory, TaskReference
from .robot import Robot

__all__ = [
    "KAPPA_T",
    "LAM_RATIO",
    "Gains",
    "ForceLoop",
    "Controller",
    "TTCAF",
    "NoForce",
    "SensorFeedforward",
    "SPR",
    "TTC",
    "TTCA",
    "TTCAFFeedback",
    "CONTROLLERS",
    "register_controller",
    "make_controller",
    "available_controllers",
]


def _matrix(x, n: int, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.ndim == 1:
        if a.size != n:
            raise ConfigurationError(f"{what} needs {n} diagonal values, got {a.size}")
        a = np.diag(a)
    if a.shape != (n, n) or not np.all(np.isfinite(a)):
        raise ConfigurationError(f"{what} must be a finite {n}x{n} matrix or {n} diagonal values")
    if np.any(np.linalg.eigvalsh(0.5 * (a + a.T)) <= 0):
        raise ConfigurationError(f"{what} must be positive definite")
    return a


def _is_diag(a: np.ndarray) -> bool:
    return bool(np.count_nonzero(a - np.diag(np.diag(a))) == 0)


#: Default ``kappa T`` of :meth:`Gains.default_for` (dimensionless).
KAPPA_T = 0.1
#: Default ``lam / kappa`` of :meth:`Gains.default_for` (dimensionless).
LAM_RATIO = 1.0


@dataclass
class Gains:
    """Gains of the inner tracking law and of the ``rho r`` term.

    Attributes:
        K: (nv x nv) positive definite, N m s/rad.
        Lambda: (nv x nv) positive definite, 1/s.
        K_delta: (3 x 3) weight of ``Delta_f`` in the ``rho`` term, 1/N^2-ish.
        W: Bound ``W >= r^T J^T w`` of Theorem 2.2 (N m rad/s); 0 by default.
        rho: Enable the ``rho r`` term (the paper uses it; off for the ablation).
        rho_max: Saturation of ``||rho r||`` (N m), Remark 2.3.
        rho_bound_force_error: Also bound ``||rho r||`` by ``||J^T (f_d - f_hat)||``,
            the torque of the force error the term is meant to dominate.
        rho_r_min: ``rho r`` is switched off for ``||r|| <`` this (rad/s).
        rho_gain_max: Bound on the scalar ``|rho|`` (N m s/rad); ``inf``: none
            (the paper's). A negative ``rho`` removes damping along ``r``: with
            ``|rho| <= rho_gain_max < lambda_min(K)`` the sum ``K + rho I`` stays
            positive definite, so the term can never turn the inner loop unstable
            (on arms with light wrists ``rho_max`` alone cannot ensure that).
    """

    K: np.ndarray
    Lambda: np.ndarray
    K_delta: np.ndarray
    W: float = 0.0
    rho: bool = True
    rho_max: float = 1.0
    rho_r_min: float = 1e-6
    rho_bound_force_error: bool = True
    rho_gain_max: float = math.inf

    @classmethod
    def paper(cls, **overrides) -> Gains:
        """The paper's gains for the 2-link arm: K = diag(100, 80), Lambda = K_Delta = I."""
        base = dict(K=np.diag([100.0, 80.0]), Lambda=np.eye(2), K_delta=np.eye(3))
        base.update(overrides)
        return cls.make(2, **base)

    @classmethod
    def default_for(
        cls,
        robot: Robot,
        q,
        *,
        kappa: float | None = None,
        lam: float | None = None,
        dt: float = 1e-3,
        **overrides,
    ):
        """Default gains for any arm, scaled by its inertia at ``q`` and by the control period.

        ``K = kappa M(q)`` (``kappa`` 1/s: the rate at which ``r`` decays,
        ``M r' = -K r``, the same in every direction at ``q``; a *diagonal*
        ``kappa diag(M)`` is not enough on arms with strongly coupled light
        wrists, where ``M^-1 K`` then has eigenvalues far above ``kappa`` and the
        1 kHz loop goes unstable), ``Lambda = lam I`` (1/s), ``K_Delta = I``.
        Defaults (``docs/tuning.md``): ``kappa = KAPPA_T / dt`` (``kappa T = 0.1``:
        100 1/s at 1 kHz, a tenth of the sampling rate, far inside the sampled
        inner loop's limit ``kappa T < 2``) and ``lam = LAM_RATIO * kappa`` (``= kappa``:
        ``e`` and ``r`` decay at the same rate). Along the contact normal the inner
        law is a spring ``kappa lam Lambda_c`` (N/m) in parallel with the contact:
        every error of the force estimate moves the contact force by
        ``k / (kappa lam Lambda_c)`` times itself, so a stiff inner loop is what
        makes a sensorless estimate usable on a light arm.
        ``rho_max`` is 1 % of the smallest effort limit (1 N m if unlimited) and
        ``rho_gain_max = lambda_min(K) / 2``: the ``rho r`` term removes at most
        half of the damping ``K`` in any direction (without that bound it spun
        the xarm7's last joint, inertia 1e-4 kg m^2, past 30 rad/s in 0.4 s).
        """
        if not (math.isfinite(dt) and dt > 0):
            raise ConfigurationError(f"control period dt must be > 0 s, got {dt!r}")
        kappa = KAPPA_T / dt if kappa is None else kappa
        lam = LAM_RATIO * kappa if lam is None else lam
        M = robot.compute(q, np.zeros(robot.nv)).M
        eff = robot.effort_limit[np.isfinite(robot.effort_limit)]
        K = kappa * 0.5 * (M + M.T)
        base = dict(
            K=K,
            Lambda=lam * np.eye(robot.nv),
            K_delta=np.eye(3),
            rho_max=0.01 * float(eff.min()) if eff.size else 1.0,
        )
        if "K" not in overrides:
            base["rho_gain_max"] = 0.5 * float(np.linalg.eigvalsh(K).min())
        base.update(overrides)
        return cls.make(robot.nv, **base)

    @classmethod
    def make(cls, nv: int, **kw) -> Gains:
        kw["K"] = _matrix(kw["K"], nv, "gain K")
        kw["Lambda"] = _matrix(kw["Lambda"], nv, "gain Lambda")
        kw["K_delta"] = _matrix(kw.get("K_delta", np.eye(3)), 3, "gain K_delta")
        for k in ("W", "rho_max", "rho_r_min", "rho_gain_max"):
            if k in kw and not (math.isfinite(kw[k]) and kw[k] >= 0):
                raise ConfigurationError(f"gain {k} must be finite and >= 0, got {kw[k]!r}")
        return cls(**kw)


class ForceLoop:
    """Outer force loop in velocity form (SPEC section 5).

    Commands the reference penetration ``delta_c`` through
    ``u = d(delta_c)/dt`` from ``e_f = f_n - f_d`` (N):

    * ``spr``:  ``u = -k_f c0 e_f``
    * ``ttc``:  ``u = c0 fd_dot - k_f c0 e_f``
    * ``ttca``: ``u = c_hat fd_dot - k_f c0 e_f``, ``c_hat' = -gamma fd_dot e_f``,
      ``c_hat`` projected to stay ``>= c_min``.

    ``c0`` is the nominal compliance (m/N), ``1 / k_nominal`` by default.
    Integrated by forward Euler at the control period. ``delta_c(0) = c0 f_d(0)``.
    """

    KINDS = ("spr", "ttc", "ttca")

    def __init__(self, kind: str, c0: float, k_f: float = 20.0, gamma: float = 0.1, c_hat0=None):
        if kind not in self.KINDS:
            raise UnknownName("force loop", kind, self.KINDS)
        for name, val in (("c0", c0), ("k_f", k_f), ("gamma", gamma)):
            if not (math.isfinite(val) and val > 0):
                raise ConfigurationError(f"force loop {name} must be > 0, got {val!r}")
        self.kind, self.c0, self.k_f, self.gamma = kind, float(c0), float(k_f), float(gamma)
        self.c_hat0 = float(c0 if c_hat0 is None else c_hat0)
        self.c_min = 1e-3 * self.c0
        self.reset(0.0)

    def reset(self, f_d0: float) -> None:
        self.c_hat = self.c_hat0
        self.delta_c = (self.c_hat if self.kind == "ttca" else self.c0) * f_d0
        self.u = 0.0

    def update(self, dt: float, f_d: float, fd_dot: float, f_n: float) -> float:
        """Advance by ``dt`` with the current force error; returns ``delta_c`` before the step."""
        e_f = f_n - f_d
        fb = -self.k_f * self.c0 * e_f
        if self.kind == "spr":
            u = fb
        elif self.kind == "ttc":
            u = self.c0 * fd_dot + fb
        else:
            u = self.c_hat * fd_dot + fb
            self.c_hat = max(self.c_min, self.c_hat - dt * self.gamma * fd_dot * e_f)
        delta = self.delta_c
        self.u = u
        self.delta_c += dt * u
        return delta


class Controller:
    """Base of every controller: inner tracking law + what it does with force.

    Args:
        robot: The arm (its :meth:`~Robot.compute` is called once per step).
        task: Task-space reference (surface, path, force profile, belief).
        trajectory: Joint reference sampled at the control period.
        estimator: Force estimator instance or registry name; default per class.
        gains: :class:`Gains`; default :meth:`Gains.default_for`.
        force_loop: Optional :class:`ForceLoop` (outer loop on the estimate).

    After each :meth:`step`, ``f_hat``, ``e``, ``edot``, ``q_d``, ``v_d``,
    ``delta_c`` and ``saturated`` describe that sample.
    """

    name: ClassVar[str] = ""
    default_estimator: ClassVar[str] = "none"
    feedforward: ClassVar[bool] = False  # J^T f_hat in the law
    rho_term: ClassVar[bool] = False
    default_loop: ClassVar[str | None] = None
    default_k_f: ClassVar[float] = 20.0  # 1/s, outer force-loop gain

    def __init__(
        self,
        robot: Robot,
        task: TaskReference,
        trajectory: JointTrajectory,
        estimator: ForceEstimator | str | None = None,
        gains: Gains | None = None,
        force_loop: ForceLoop | None = None,
        *,
        k_f: float | None = None,
        gamma: float = 0.1,
        c0_scale: float = 1.0,
        loop: str | None = None,
    ):
        self.robot = robot
        self.task = task
        self.traj = trajectory
        if estimator is None or isinstance(estimator, str):
            estimator = make_estimator(estimator or self.default_estimator)
        self.estimator = estimator
        if gains is None:
            gains = Gains.default_for(robot, trajectory.q[0], dt=trajectory.dt)
        self.gains = gains
        loop = loop or self.default_loop
        k_f = self.default_k_f if k_f is None else k_f
        if force_loop is None and loop is not None:
            c0 = c0_scale / task.belief.stiffness(task.belief.penetration_for(task.force.max))
            force_loop = ForceLoop(loop, c0=c0, k_f=k_f, gamma=gamma)
        self.force_loop = force_loop
        self.dt = trajectory.dt
        nv = robot.nv
        self.n = task.plane.normal
        self._lam = gains.Lambda
        self._K = gains.K
        self._Kd = gains.K_delta
        self.tau = np.zeros(nv)
        self.tau_prev = np.zeros(nv)
        self.e = np.zeros(nv)
        self.edot = np.zeros(nv)
        self.r = np.zeros(nv)
        self.f_hat = np.zeros(3)
        self.q_d = trajectory.q[0].copy()
        self.v_d = trajectory.v[0].copy()
        self.delta_c = 0.0
        self.saturated = False
        self._dfd_prev = None
        self._limit = robot.effort_limit
        self._finite_limit = bool(np.all(np.isfinite(self._limit)))
        # Hot-path caches: reference arrays, diagonal Lambda as a vector.
        self._Q, self._V, self._A = trajectory.q, trajectory.v, trajectory.a
        self._rate = 1.0 / trajectory.dt
        self._last = len(trajectory) - 1
        self._plain = robot._all_plain
        lam = gains.Lambda
        self._lam_diag = np.diag(lam).copy() if _is_diag(lam) else None
        self._B = np.zeros((nv, nv))
        self._use_rho = self.rho_term and gains.rho
        self._J = None
        self._n_f = tuple(float(x) for x in self.n)
        self._Kd_identity = bool(np.array_equal(gains.K_delta, np.eye(3)))
        self._min_limit = float(np.min(self._limit)) if nv else math.inf

    def params(self) -> dict:
        g = self.gains
        out = {
            "K": (np.diag(g.K) if _is_diag(g.K) else g.K).tolist(),
            "Lambda": (np.diag(g.Lambda) if _is_diag(g.Lambda) else g.Lambda).tolist(),
            "rho": bool(self.rho_term and g.rho),
        }
        if self.rho_term and g.rho:
            out.update(rho_max=g.rho_max, W=g.W)
            if math.isfinite(g.rho_gain_max):
                out.update(rho_gain_max=g.rho_gain_max)
        if self.force_loop is not None:
            fl = self.force_loop
            out.update(loop=fl.kind, k_f=fl.k_f, c0=fl.c0)
            if fl.kind == "ttca":
                out.update(gamma=fl.gamma, c_hat0=fl.c_hat0)
        return out

    def get_state(self) -> np.ndarray:
        """What the controller carries between samples, flattened: the last torque
        (nv), the outer loop's ``(delta_c, c_hat, f_n)`` when there is one, then the
        estimator's :meth:`~ttcaf_pin.estimators.ForceEstimator.get_state`. The
        ``rho r`` term's previous force error is not included (a linearisation
        is done with ``rho`` off: it is a saturated, bounded torque)."""
        parts = [self.tau_prev.copy()]
        if self.force_loop is not None:
            fl = self.force_loop
            f_n = self._loop_f_n
            if f_n is None:  # before the first step the loop takes f_n = f_d
                f_n = self.task.force.value(0.0)
            parts.append(np.array([fl.delta_c, fl.c_hat, f_n]))
        parts.append(self.estimator.get_state())
        return np.concatenate(parts)

    def set_state(self, x) -> None:
        """Restore a state of :meth:`get_state` (after :meth:`reset`)."""
        x = np.asarray(x, dtype=float)
        nv = self.robot.nv
        self.tau_prev = x[:nv].copy()
        i = nv
        if self.force_loop is not None:
            fl = self.force_loop
            fl.delta_c, fl.c_hat = float(x[i]), float(x[i + 1])
            self._loop_f_n = float(x[i + 2])
            i += 3
        self.estimator.set_state(x[i:])

    def tuning(self) -> dict:
        """What the tuning rules used and gave, after :meth:`reset` (for ``metrics.json``)."""
        h = getattr(self, "last_hints", None)
        out = {}
        if h is not None:
            out.update(
                contact_inertia_kg=h.contact_inertia,
                loop_rate_kappa_c=h.loop_rate,
                lam_c=h.lam,
                believed_stiffness=h.stiffness,
                believed_damping=h.damping,
                control_period_s=self.dt,
            )
        out["controller"] = self.params()
        out["estimator"] = self.estimator.tuned()
        return out

    def hints(self, q) -> TaskHints:
        """The task's hints plus what the tuning rules need from the arm and this law.

        At ``q``: ``contact_inertia = Lambda_c = 1 / (n^T J M^-1 J^T n)`` (kg),
        ``loop_rate = kappa_c = n^T J M^-1 K w`` and ``lam = n^T J Lambda w`` with
        ``w = Lambda_c M^-1 J^T n`` (the joint motion of a unit normal force), i.e.
        ``kappa`` and ``lam`` for ``K = kappa M`` and ``Lambda = lam I``; the believed
        stiffness and damping at the deepest reference penetration.
        """
        hints = self.task.hints(len(self.traj) * self.dt)
        robot, n = self.robot, self.task.plane.normal
        M = robot.compute(q, np.zeros(robot.nv)).M
        Jn = robot.terms.J.T @ n
        w = np.linalg.solve(M, Jn)
        den = float(Jn @ w)
        b = self.task.belief
        extra = {
            "stiffness": max(0.0, b.stiffness(hints.delta_max)),
            "damping": max(0.0, b.damping(hints.delta_max)),
        }
        if den > 1e-12:
            w /= den
            extra.update(
                contact_inertia=1.0 / den,
                loop_rate=max(0.0, float(Jn @ np.linalg.solve(M, self._K @ w))),
                lam=max(0.0, float(Jn @ (self._lam @ w))),
            )
        return replace(hints, **extra)

    def reset(self, t0: float, q, v) -> None:
        """Prepare for a run starting at ``t0`` from the measured ``(q, v)``."""
        self.last_hints = self.hints(q)
        self.estimator.reset(self.robot, self.task.plane, self.dt, q, v, self.last_hints)
        self.tau_prev[:] = 0.0
        self._dfd_prev = None
        if self.force_loop is not None:
            self.force_loop.reset(self.task.force.value(t0))
            self._loop_f_n = None

    def step(self, t: float, q: np.ndarray, v: np.ndarray, f_measured=None) -> np.ndarray:
        """One control period: torque (nv) to hold until the next sample.

        ``f_measured`` is the sensed contact force (3, world, N), used by
        estimators that need a measurement (``sensor``). The returned array is a
        fresh one each call (also kept as ``tau`` and ``tau_prev``). Each call
        advances the estimator by one period: calling twice with the same
        ``(t, q, v)`` is two samples, not one.
        """
        robot = self.robot
        k = int(t * self._rate + 0.5)
        k = 0 if k < 0 else (self._last if k > self._last else k)
        terms = robot.compute(q, v)
        q_d, v_d, a_d = self._Q[k], self._V[k], self._A[k]
        if self.force_loop is not None:
            q_d, v_d = self._shifted_reference(t, terms, q_d, v_d)
        self.q_d, self.v_d = q_d, v_d
        e = q_d - q if self._plain else robot.difference(q, q_d)
        edot = v_d - v
        lam = self._lam_diag
        if lam is not None:
            r = edot + lam * e
            u = a_d + lam * edot
        else:
            r = edot + self._lam @ e
            u = a_d + self._lam @ edot
        self.e, self.edot, self.r = e, edot, r
        f_hat = self.estimator.update(t, terms, v, r, self.tau_prev, f_measured)
        self.f_hat = f_hat
        # tau = M (qdd_d + Lambda e_dot) + h + (0.5 Mdot + K) r  [+ J^T f_hat + rho r]
        B = self._B
        np.multiply(terms.Mdot, 0.5, out=B)
        B += self._K
        tau = terms.M @ u
        tau += terms.h
        tau += B @ r
        if self.feedforward:
            tau += f_hat @ terms.J
        if self._use_rho:
            self._J = terms.J
            rho = self._rho_r(t, r, f_hat)
            if rho != 0.0:
                tau += rho * r
        if self.force_loop is not None:
            self._loop_f_n = -float(f_hat @ self.n)
        if self._finite_limit:
            # Fast path: below the smallest limit nothing can saturate.
            peak = float(np.abs(tau).max())
            self.saturated = peak > self._min_limit and bool(np.any(np.abs(tau) > self._limit))
            if self.saturated:
                np.clip(tau, -self._limit, self._limit, out=tau)
        self.tau = tau
        self.tau_prev = tau
        return tau

    # ----------------------------------------------------------- pieces
    def _rho_r(self, t: float, r: np.ndarray, f_hat: np.ndarray) -> float:
        """The scalar ``rho = (Delta_f_dot^T K_Delta Delta_f + W) / ||r||^2`` of ``rho r``.

        ``Delta_f = f_d - f_hat`` (world, N); ``Delta_f_dot`` is its backward
        difference over the control period (at the first sample, ``f_d_dot``:
        ``f_hat`` taken as steady). Saturated so that ``||rho r||`` stays below
        the smaller of ``rho_max`` and ``||J^T Delta_f||`` (Remark 2.3 limits
        the term without saying how; this bound keeps it from outweighing the
        force error it is there to dominate); zero for ``||r|| < rho_r_min``.
        """
        g = self.gains
        n0, n1, n2 = self._n_f
        fd = self.task.force.value(t)
        h0, h1, h2 = f_hat.tolist()
        # 3-vectors in plain floats: cheaper than numpy calls at this size
        d0, d1, d2 = -n0 * fd - h0, -n1 * fd - h1, -n2 * fd - h2  # Delta_f = f_d - f_hat
        prev = self._dfd_prev
        if prev is None:
            rate = self.task.force.rate(t)
            e0, e1, e2 = -n0 * rate, -n1 * rate, -n2 * rate
        else:
            k = self._rate
            e0, e1, e2 = (d0 - prev[0]) * k, (d1 - prev[1]) * k, (d2 - prev[2]) * k
        self._dfd_prev = (d0, d1, d2)
        rr = float(r @ r)
        if rr < g.rho_r_min * g.rho_r_min:
            return 0.0
        if self._Kd_identity:
            num = e0 * d0 + e1 * d1 + e2 * d2 + g.W
        else:
            num = float(np.array([e0, e1, e2]) @ (self._Kd @ np.array([d0, d1, d2]))) + g.W
        mag = abs(num) / math.sqrt(rr)  # ||rho r||
        bound = g.rho_max
        if g.rho_bound_force_error:
            Jd = np.array([d0, d1, d2]) @ self._J  # J^T Delta_f
            bound = min(bound, math.sqrt(float(Jd @ Jd)))
        scale = num / rr
        if mag > bound:
            scale *= bound / mag
        if abs(scale) > g.rho_gain_max:
            scale = math.copysign(g.rho_gain_max, scale)
        return scale

    def _shifted_reference(self, t, terms, q_d, v_d):
        """Shift the planned reference along the normal by ``delta_c - delta_d``.

        The planned trajectory already contains ``delta_d(t)`` of the belief; the
        loop's command differs from it by a small amount (mm), applied to first
        order through the pseudo-inverse of the contact Jacobian at the current
        state (error O(shift^2)).
        """
        loop, task = self.force_loop, self.task
        fd, fd_dot = task.force.value(t), task.force.rate(t)
        f_n = self._loop_f_n if self._loop_f_n is not None else fd
        delta_c = loop.update(self.dt, fd, fd_dot, f_n)
        self.delta_c = delta_c
        d_nom, dd_nom, _ = task.penetration(t)
        col = np.linalg.pinv(terms.J, rcond=1e-8) @ (-self.n)
        q_d = self.robot.integrate(q_d, col * (delta_c - d_nom))
        v_d = v_d + col * (loop.u - dd_nom)
        return q_d, v_d


CONTROLLERS: dict[str, type[Controller]] = {}


def register_controller(cls: type[Controller]) -> type[Controller]:
    """Class decorator: make a controller available by its ``name``."""
    if not cls.name:
        raise ConfigurationError(f"controller class {cls.__name__} has no name")
    CONTROLLERS[cls.name] = cls
    return cls


@register_controller
class TTCAF(Controller):
    """The paper's TTCAF: ``J^T f_hat`` feed-forward of an adaptive fuzzy estimate + ``rho r``."""

    name = "ttcaf"
    default_estimator = "fuzzy"
    feedforward = True
    rho_term = True


@register_controller
class NoForce(Controller):
    """Inner tracking law alone: no force information (paper Fig. 5)."""

    name = "no-force"
    default_estimator = "none"


@register_controller
class SensorFeedforward(Controller):
    """Inner tracking law + ``J^T f`` of a force sensor (paper Fig. 6)."""

    name = "sensor"
    default_estimator = "sensor"
    feedforward = True


@register_controller
class SPR(Controller):
    """Force set-point regulator: integral force feedback on a position-controlled arm."""

    name = "spr"
    default_estimator = "sensor"
    default_loop = "spr"


@register_controller
class TTC(Controller):
    """Force trajectory tracking: ``c0 fd_dot`` feed-forward + integral force feedback."""

    name = "ttc"
    default_estimator = "sensor"
    default_loop = "ttc"


@register_controller
class TTCA(Controller):
    """Adaptive force trajectory tracking: TTC with an adapted compliance ``c_hat``."""

    name = "ttca"
    default_estimator = "sensor"
    default_loop = "ttca"


@register_controller
class TTCAFFeedback(Controller):
    """TTCAF plus a TTC outer loop on its own estimate: sensorless force feedback."""

    name = "ttcaf-fb"
    default_estimator = "fuzzy"
    feedforward = True
    rho_term = True
    default_loop = "ttc"
    # The estimate lags the true force (it is learnt through the tracking
    # error), so the loop on it must be slower than the estimator: on the
    # paper preset k_f = 20 gives 15 % peak error, k_f = 2 gives 0.8 %.
    default_k_f = 2.0


def available_controllers() -> list[str]:
    return list(CONTROLLERS)


def make_controller(name: str, robot, task, trajectory, **kwargs) -> Controller:
    """Build a registered controller by name (``ttcaf``, ``no-force``, ``sensor``, ...)."""
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise UnknownName("controller", name, CONTROLLERS) from None
    return cls(robot, task, trajectory, **kwargs)
