"""Force/position controllers: TTCAF and the rows of the paper's comparison.

Every controller here is the same *inner tracking law* (docs/theory.md),

    tau = M (qdd_d + Lambda e_dot) + h + (0.5 Mdot + K) r    [+ J^T f_hat + rho r]

with ``e = q_d - q``, ``r = e_dot + Lambda e``, plus what it does with force
information:

* ``ttcaf`` (the paper): feed-forward ``J^T f_hat`` of an estimator (adaptive
  fuzzy by default) and the ``rho r`` term of Theorem 2.2, saturated
  (Remark 2.3). Force tracking comes from the reference penetration.
* ``no-force`` (paper Fig. 5): the inner law alone.
* ``sensor`` (paper Fig. 6): feed-forward of the measured force.
* ``spr``, ``ttc``, ``ttca`` (docs/theory.md, *Baselines*): a position-controlled arm (no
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
from typing import Any, ClassVar, TypeVar

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .estimators import ForceEstimator, TaskHints, make_estimator
from .exceptions import (
    ConfigurationError,
    InvalidSample,
    NotReady,
    ReferenceEnded,
    UnknownName,
)
from .identification import ContactIdentifier, make_identifier
from .protocol import BaseController
from .reference import JointTrajectory, TaskReference
from .registry import Registry
from .robot import Robot

__all__ = [
    "KAPPA_T",
    "LAM_RATIO",
    "LAM_T_MAX",
    "Gains",
    "ForceLoop",
    "NormalForceGains",
    "normal_axis",
    "force_law_gains",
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
    "default_estimator_of",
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
#: Largest ``lam T`` :meth:`Gains.default_for` raises ``lam`` to on a stiff contact.
LAM_T_MAX = 0.5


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
        stiffness: float | None = None,
        normal=None,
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
        makes a sensorless estimate usable on a light arm. Hence, given the
        believed contact ``stiffness`` (N/m) and the surface ``normal``, ``lam``
        (when not given) is raised to ``k / (kappa Lambda_c)`` where that is larger
        (the inner law at least as stiff as the contact along the normal), at most
        ``LAM_T_MAX / dt`` (``lam T = 0.5``).
        ``rho_max`` is 1 % of the smallest effort limit (1 N m if unlimited) and
        ``rho_gain_max = lambda_min(K) / 2``: the ``rho r`` term removes at most
        half of the damping ``K`` in any direction (without that bound it spun
        the xarm7's last joint, inertia 1e-4 kg m^2, past 30 rad/s in 0.4 s).
        """
        if not (math.isfinite(dt) and dt > 0):
            raise ConfigurationError(f"control period dt must be > 0 s, got {dt!r}")
        kappa = KAPPA_T / dt if kappa is None else kappa
        M = robot.compute(q, np.zeros(robot.nv)).M
        if lam is None:
            lam = LAM_RATIO * kappa
            if stiffness is not None and normal is not None and stiffness > 0 and kappa > 0:
                Jn = robot.frame_jacobian(q).T @ np.asarray(normal, dtype=float)
                w = float(Jn @ np.linalg.solve(0.5 * (M + M.T), Jn))  # 1 / Lambda_c
                if w > 1e-12:
                    lam = min(max(lam, stiffness * w / kappa), max(lam, LAM_T_MAX / dt))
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
    """Outer force loop in velocity form (docs/theory.md, *Baselines*).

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


class Controller(BaseController):
    """The built-in laws: inner tracking law + what it does with force.

    Args:
        robot: The arm (its :meth:`~Robot.compute` is called once per step).
        task: Task-space reference (surface, path, force profile, belief).
        trajectory: Joint reference sampled at the control period.
        estimator: Force estimator instance or registry name; default per class.
        gains: :class:`Gains`; default :meth:`Gains.default_for`.
        force_loop: Optional :class:`ForceLoop` (outer loop on the estimate).
        joint_friction: Optional model of the joint friction (an object with
            ``torque(v) -> (nv,)``, e.g. an identified
            :class:`~ttcaf_pin.plant_model.JointFriction`): its torque at the
            measured ``v`` is added to the law, and the estimator is given the
            torque that reaches the rigid body, ``tau - tau_f(v)``.

    After each :meth:`step`, :attr:`last` (a :class:`~ttcaf_pin.protocol.StepRecord`)
    describes that sample; ``f_hat``, ``e``, ``edot``, ``q_d``, ``v_d``, ``delta_c``,
    ``saturated`` and ``tau`` read the same fields. ``f_hat`` may be the
    estimator's own buffer, rewritten by the next step: copy it to keep it.
    The torque :meth:`step` returns is a new array each time. For the built-in
    laws and estimators :meth:`step` runs compiled, with the same results per step
    (:attr:`step_backend`, :mod:`ttcaf_pin.native_step`).
    """

    name: ClassVar[str] = ""
    default_estimator: ClassVar[str] = "none"
    feedforward: ClassVar[bool] = False  # J^T f_hat in the law
    rho_term: ClassVar[bool] = False
    default_loop: ClassVar[str | None] = None
    default_k_f: ClassVar[float] = 20.0  # 1/s, outer force-loop gain
    #: Which path :meth:`step` takes, read at :meth:`reset`: ``"auto"`` the compiled
    #: step when it covers this controller (:mod:`ttcaf_pin.native_step`), ``"native"``
    #: that or an error at ``reset``, ``"python"`` always the Python reference (which
    #: also takes effect at once, between two steps).
    step_backend: str = "auto"
    #: Why :meth:`step` runs in Python (``None`` when compiled), set by :meth:`reset`.
    step_backend_reason: str | None = None
    _native: Any = None  # the compiled step (native_step), or None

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
        joint_friction: Any = None,
        identifier: ContactIdentifier | str | None = None,
    ):
        BaseController.__init__(self, robot, task, trajectory)
        self.joint_friction = joint_friction
        if estimator is None or isinstance(estimator, str):
            estimator = make_estimator(estimator or self.default_estimator)
        self.estimator = estimator
        if gains is None and identifier is not None:  # its stiff-contact law sizes its gains
            gains = Gains.default_for(robot, trajectory.q[0], dt=trajectory.dt)
        elif gains is None:
            k_b = task.belief.stiffness(task.belief.penetration_for(task.force.max))
            gains = Gains.default_for(robot, trajectory.q[0], dt=trajectory.dt, stiffness=k_b,
                                      normal=task.plane.normal)  # fmt: skip
        self.gains = gains
        loop = loop or self.default_loop
        k_f = self.default_k_f if k_f is None else k_f
        if force_loop is None and loop is not None:
            c0 = c0_scale / task.belief.stiffness(task.belief.penetration_for(task.force.max))
            force_loop = ForceLoop(loop, c0=c0, k_f=k_f, gamma=gamma)
        self.force_loop = force_loop
        nv = robot.nv
        self.n = task.plane.normal
        self._lam = gains.Lambda
        self._K = gains.K
        self._Kd = gains.K_delta
        self.tau_prev = np.zeros(nv)
        self.r = np.zeros(nv)
        self.last.v_d = np.array(trajectory.v[0], dtype=float)
        self._nq, self._nv = robot.nq, nv
        self._ready = False
        self._dfd_prev = None
        self._limit = robot.effort_limit
        self._finite_limit = bool(np.all(np.isfinite(self._limit)))
        # Hot-path caches: reference arrays, diagonal Lambda as a vector.
        self._Q, self._V, self._A = trajectory.q, trajectory.v, trajectory.a
        self._rate = 1.0 / trajectory.dt
        self._last = len(trajectory) - 1
        # A streaming reference is solved per sample: one call gives (q_d, v_d, a_d).
        self._sample_ref = None if isinstance(trajectory, JointTrajectory) else trajectory.sample
        self._plain = robot.all_plain
        lam = gains.Lambda
        self._lam_diag = np.diag(lam).copy() if _is_diag(lam) else None
        self._B = np.zeros((nv, nv))
        self._use_rho = self.rho_term and gains.rho
        self._J = None
        self._n_f = tuple(float(x) for x in self.n)
        self._Kd_identity = bool(np.array_equal(gains.K_delta, np.eye(3)))
        self._min_limit = float(np.min(self._limit)) if nv else math.inf
        # A phased task (approach.ApproachReference) hands out the joint
        # reference itself and switches phase on the estimated normal force.
        self._phase = getattr(task, "joint_reference", None)
        self._f_n_hat = 0.0
        # On a curved surface the force acts along the local normal at t (issue 23).
        self._normal_of = task.normal if getattr(task, "curved", False) else None
        # Online contact identification (None: the controller of the paper, untouched).
        if isinstance(identifier, str):
            identifier = make_identifier(identifier)
        self.identifier = identifier
        self._law = (
            _IdentifiedLaw(self, identifier)
            if identifier is not None and identifier.active
            else None
        )
        # With an approach (a phased task) the identifier observes from the start (it
        # takes samples in contact only) and shapes the reference from tracking on.
        self._law_tracking = False

    def __getstate__(self) -> dict:
        """A copy or a pickle rebuilds the compiled step at its first step (from the
        copied Python state, which owns it)."""
        state = self.__dict__.copy()
        if state.get("_native") is not None:
            from .native_step import prepare

            state["_native"] = prepare(self)
        return state

    # ------------------------------------------- the record, by its old names
    def _field(name: str, doc: str):  # noqa: N805 - a class-body helper
        def get(self):
            return getattr(self.last, name)

        def put(self, value):
            setattr(self.last, name, value)

        return property(get, put, doc=doc)

    tau = _field("tau", "Torque of the last step (nv, N m): ``last.tau``.")
    f_hat = _field("f_hat", "Force estimate of the last step (3, world, N): ``last.f_hat``.")
    e = _field("e", "Joint error of the last step (nv): ``last.e``.")
    edot = _field("edot", "Velocity error of the last step (nv): ``last.edot``.")
    q_d = _field("q_d", "Joint reference of the last step (nq): ``last.q_d``.")
    v_d = _field("v_d", "Velocity reference of the last step (nv): ``last.v_d``.")
    delta_c = _field("delta_c", "Outer loop's penetration command (m): ``last.delta_c``.")
    saturated = _field("saturated", "The last torque was clipped: ``last.saturated``.")
    del _field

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
        if self.joint_friction is not None and hasattr(self.joint_friction, "params"):
            out["joint_friction"] = self.joint_friction.params()
        if self._law is not None:
            out["identification"] = self._law.params()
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

    def reset(self, t0: float, q: ArrayLike, v: ArrayLike) -> None:
        """Prepare for a run starting at ``t0`` (s) from the measured ``(q, v)``.

        Call it once before the first :meth:`step` (and again to restart).

        Raises:
            InvalidSample: ``q`` or ``v`` has the wrong size or a non-finite entry.
        """
        q, v = self._sample(q, v)
        rec = self.last
        rec.saturated = rec.held = False
        rec.reason = ""
        rec.delta_c = 0.0
        self.last_hints = self.hints(q)
        self.estimator.reset(self.robot, self.task.plane, self.dt, q, v, self.last_hints)
        self.tau_prev = np.zeros(self._nv)  # (not the array returned to the caller)
        self._dfd_prev = None
        if self._phase is not None:
            self.task.reset()
            self._f_n_hat = 0.0
        if self.force_loop is not None:
            # with an approach the loop starts with tracking, at the track's f_d(0)
            self.force_loop.reset(getattr(self.task, "track", self.task).force.value(t0))
            self._loop_f_n = None
        self._ready = True
        if self._law is not None:
            self._law.reset(t0, q, v)
            self._law_tracking = False
        from .native_step import prepare  # (lazy: native_step imports this module)

        self._native = prepare(self)

    def _sample(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """``(q, v)`` as float arrays of the right size and finite, or :class:`InvalidSample`."""
        if type(q) is not np.ndarray or q.dtype != np.float64:
            q = self._as_vector(q, "q")
        if type(v) is not np.ndarray or v.dtype != np.float64:
            v = self._as_vector(v, "v")
        nq, nv = self._nq, self._nv
        if q.shape != (nq,) or v.shape != (nv,):
            raise InvalidSample(
                f"expected q of size {nq} and v of size {nv} for {self.robot.name}, "
                f"got shapes {q.shape} and {v.shape}"
            )
        if not math.isfinite(float(q @ q) + float(v @ v)):  # NaN and inf both propagate
            bad = "q" if not np.all(np.isfinite(q)) else "v"
            raise InvalidSample(
                f"non-finite {bad} sample: {np.array2string(q if bad == 'q' else v)}; "
                "the controller state is unchanged"
            )
        return q, v

    @staticmethod
    def _as_vector(x, what: str) -> np.ndarray:
        try:
            return np.asarray(x, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise InvalidSample(f"{what} must be a sequence of numbers, got {x!r}") from None

    def step(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        f_measured: np.ndarray | None = None,
        *,
        dt: float | None = None,
        tau_measured: np.ndarray | None = None,
    ) -> np.ndarray:
        """One control period: torque (nv, N m) to hold until the next sample.

        Args:
            t: Time of the sample (s), on the clock of :meth:`reset`'s ``t0``.
            q: Measured configuration (nq; a list is accepted).
            v: Measured velocity (nv, rad/s or m/s).
            f_measured: Sensed contact force (3, world, N), for estimators
                that need a measurement (``sensor``).
            dt: Time since the previous sample (s), if the loop measures it.
                The law is discretised at the control period fixed when the
                controller was built; a ``dt`` more than 10 % away from it
                raises :class:`InvalidSample` (nothing is advanced).
            tau_measured: The torque the joints actually applied over the last
                period (nv, N m: after clipping, or measured). The momentum
                observer uses it instead of the torque this controller
                commanded last.

        Returns:
            A new array (the caller may keep it). Each call advances the
            estimator and the force loop by one period: calling twice with
            the same sample advances them twice.

        Raises:
            NotReady: :meth:`reset` was not called.
            InvalidSample: ``q``/``v``/``tau_measured`` of the wrong size or not
                finite, or ``dt`` off the period. The controller state is left
                as it was: the next valid sample continues the run.
        """
        if not self._ready:
            raise NotReady(f"{type(self).__name__}.step called before reset(t0, q, v)")
        nat = self._native
        if nat is not None and self.step_backend != "python":  # the compiled step
            return nat(self, t, q, v, f_measured, dt, tau_measured)
        q, v, tau_in = self._checked(q, v, dt, tau_measured)
        robot = self.robot
        rec = self.last
        terms = robot.compute(q, v)
        if self._phase is None:
            x = t * self._rate + 0.5  # the nearest sample (JointTrajectory.index)
            k = int(x)
            if k > self._last or x < 0.0:
                self._past_end(t, k)
            if self._sample_ref is None:
                q_d, v_d, a_d = self._Q[k], self._V[k], self._A[k]
            else:
                q_d, v_d, a_d = self._sample_ref(k)
        else:
            q_d, v_d, a_d = self._phase(t, self._f_n_hat)
        law = self._law
        if law is not None:
            law.observe(t, terms, v, tau_in, rec.f_hat, f_measured)
            if self.force_loop is None:
                if self._phase is None:
                    q_d, v_d, a_d = law.reference(t, k, terms)
                elif self.task.tracking:  # after the approach
                    q_d, v_d, a_d = self._law_after_approach(t, terms)
            elif law.ident.trusted:
                self.force_loop.c0 = 1.0 / law.ident.slope(self.force_loop.delta_c)
        if self.force_loop is not None and (self._phase is None or self.task.tracking):
            q_d, v_d = self._shifted_reference(t, terms, q_d, v_d)
        rec.q_d, rec.v_d = q_d, v_d
        e = q_d - q if self._plain else robot.difference(q, q_d)
        edot = v_d - v
        lam = self._lam_diag
        if lam is not None:
            r = edot + lam * e
            u = a_d + lam * edot
        else:
            r = edot + self._lam @ e
            u = a_d + self._lam @ edot
        rec.e, rec.edot, self.r = e, edot, r
        f_hat = self.estimator.update(t, terms, v, r, tau_in, f_measured)
        rec.f_hat = f_hat
        if self._normal_of is not None:
            self.n = n_t = self._normal_of(t)
            self._n_f = (float(n_t[0]), float(n_t[1]), float(n_t[2]))
        if self._phase is not None:
            self._f_n_hat = -float(f_hat @ self.n)
        # tau = M (qdd_d + Lambda e_dot) + h + (0.5 Mdot + K) r  [+ J^T f_hat + rho r]
        B = self._B
        np.multiply(terms.Mdot, 0.5, out=B)
        B += self._K
        tau = terms.M @ u
        tau += terms.h
        tau += B @ r
        if self.feedforward:
            ff_law = law is not None and (self._phase is None or self._law_tracking)
            f_ff = law.feedforward(t, f_hat) if ff_law else f_hat
            tau += f_ff @ terms.J
        if self._use_rho and (law is None or not law.replaces_rho):
            self._J = terms.J
            rho = self._rho_r(t, r, f_hat)
            if rho != 0.0:
                tau += rho * r
        if self.force_loop is not None:
            self._loop_f_n = -float(f_hat @ self.n)
        mt = getattr(self.estimator, "model_torque", None)
        if mt is not None:  # an estimator that fits the robot's model error
            tau += mt
        tau_f = None
        if self.joint_friction is not None:
            tau_f = self.joint_friction.torque(v)
            tau += tau_f
        if self._finite_limit:
            # Fast path: below the smallest limit nothing can saturate.
            peak = float(np.abs(tau).max())
            sat = peak > self._min_limit and bool(np.any(np.abs(tau) > self._limit))
            if sat:
                np.clip(tau, -self._limit, self._limit, out=tau)
            rec.saturated = sat
        rec.tau = tau
        self.tau_prev = tau if tau_f is None else tau - tau_f
        return tau

    # ----------------------------------------------------------- pieces
    def _checked(self, q, v, dt, tau_measured) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, v, tau_in)`` of a valid sample (both paths), or :class:`InvalidSample`."""
        q, v = self._sample(q, v)
        tau_in = self.tau_prev
        if tau_measured is not None:
            tau_in = self._as_vector(tau_measured, "tau_measured")
            if tau_in.shape != (self._nv,) or not np.all(np.isfinite(tau_in)):
                raise InvalidSample(
                    f"tau_measured must be {self._nv} finite numbers, got {tau_measured!r}"
                )
        if dt is not None and not abs(dt - self.dt) <= 0.1 * self.dt:
            raise InvalidSample(
                f"dt = {dt!r} s is off the control period {self.dt:g} s by more than 10 %; "
                "build the controller for this rate"
            )
        return q, v, tau_in

    def _law_after_approach(self, t: float, terms):
        """The identified law's reference once an approach has handed over to tracking:
        the tracking plan's sample and time (``t - t_track``), the law's penetration
        command started where the ramp ended (no jump)."""
        task, law = self.task, self._law
        t_rel = t - task.t_track
        k = min(max(int(t_rel * self._rate + 0.5), 0), self._last)
        if not self._law_tracking:
            law.start_tracking(t)
            self._law_tracking = True
        return law.reference(t, k, terms, t_rel)

    def _past_end(self, t: float, k: int) -> None:
        """Refuse a sample outside the joint reference (it used to be clamped silently)."""
        end = self._last * self.dt
        raise ReferenceEnded(
            f"t = {t:.6g} s is outside the joint reference, which covers [0, {end:.6g}] s "
            f"(sample {k} of 0..{self._last}): plan or stream a longer reference, or hold "
            "the robot (a Watchdog holds the gravity torque)"
        )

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
        self.last.delta_c = delta_c
        d_nom, dd_nom, _ = task.penetration(t)
        col = np.linalg.pinv(terms.J, rcond=1e-8) @ (-self.n)
        q_d = self.robot.integrate(q_d, col * (delta_c - d_nom))
        v_d = v_d + col * (loop.u - dd_nom)
        return q_d, v_d


# ------------------------------------------------------- identified contact law
@dataclass
class NormalForceGains:
    """The arm and contact along the surface normal, and the stiff-contact PI gains.

    Attributes:
        mass: Operational-space inertia along ``n``, ``Lambda_c = 1 / (n^T J M^-1 J^T n)`` (kg).
        damping: Damping of the inner law along ``n``, ``1 / (n^T J K^-1 J^T n)`` (N s/m).
        position_stiffness: Stiffness of the inner law along ``n``,
            ``1 / (n^T J (K Lambda)^-1 J^T n)`` (N/m).
        stiffness: Contact stiffness the gains are sized for (N/m).
        contact_damping: Contact damping (N s/m).
        observer_gain: Bandwidth of the force signal (1/s).
        k_p: Proportional gain on the force error (dimensionless).
        k_i: Integral gain on the force error (1/s).
        spectral_radius: Largest closed-loop eigenvalue modulus of the sampled normal loop.
    """

    mass: float
    damping: float
    position_stiffness: float
    stiffness: float
    contact_damping: float
    observer_gain: float
    k_p: float
    k_i: float
    spectral_radius: float


def _expm(A: np.ndarray) -> np.ndarray:
    """Matrix exponential (scaling and squaring, Taylor to 18 terms): small matrices."""
    nrm = float(np.abs(A).sum(axis=1).max())
    s = max(0, int(math.ceil(math.log2(nrm))) + 1) if nrm > 0.5 else 0
    X = A / (2.0**s)
    E = np.eye(A.shape[0])
    term = np.eye(A.shape[0])
    for i in range(1, 19):
        term = term @ X / i
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


def normal_axis(robot: Robot, q, normal, K: np.ndarray, Lambda: np.ndarray) -> tuple:
    """``(Lambda_c, damping, position_stiffness)`` of the inner law along ``normal`` at ``q``.

    ``Lambda_c = 1 / (n^T J M^-1 J^T n)`` (kg); the inner law
    ``(0.5 Mdot + K)(e_dot + Lambda e)`` seen along ``n`` is a damper
    ``1 / (n^T J K^-1 J^T n)`` (N s/m) and a spring ``1 / (n^T J (K Lambda)^-1 J^T n)``
    (N/m).
    """
    t = robot.compute(q, np.zeros(robot.nv))
    n = np.asarray(normal, dtype=float)
    Jn = t.J.T @ n
    mass = 1.0 / float(Jn @ np.linalg.solve(t.M, Jn))
    damp = 1.0 / float(Jn @ np.linalg.solve(K, Jn))
    KL = K @ Lambda
    stiff = 1.0 / float(Jn @ np.linalg.solve(0.5 * (KL + KL.T), Jn))
    return mass, damp, stiff


def _normal_loop_matrix(g: NormalForceGains, dt: float, position: bool = True) -> np.ndarray:
    """Closed-loop matrix of the sampled normal axis under the stiff-contact force law.

    States ``[x, x_dot, f_hat, I]``: the arm along ``n`` (mass ``Lambda_c``) on the
    contact ``k x + b x_dot``, driven over each period by the held
    ``u_k = f_d + k_p (f_d - f_hat_k) + I_k - c x_dot_k - s x_k`` (the inner law's
    sampled damper ``c`` and spring ``s``); the force signal
    ``f_hat_k = a f_hat_{k-1} + (1 - a) f_k`` (``a = 1 - K_O T``); the integrator
    ``I_{k+1} = I_k + T k_i (f_d - f_hat_k)``. Exact ZOH discretisation of the
    mechanics; ``f_d = 0`` (the matrix of the error dynamics).
    """
    m, k, b = g.mass, g.stiffness, g.contact_damping
    Ac = np.array([[0.0, 1.0], [-k / m, -b / m]])
    aug = np.zeros((3, 3))
    aug[:2, :2] = Ac * dt
    aug[1, 2] = dt / m
    E = _expm(aug)
    Phi, Gam = E[:2, :2], E[:2, 2]
    a = max(0.0, 1.0 - g.observer_gain * dt)
    s = g.position_stiffness if position else 0.0
    # f_hat_k depends on x_k (current) -> write the update for z_k = [x, xd, fh_{k-1}, I]
    # fh_k = a fh_{k-1} + (1-a)(k x_k + b xd_k)
    fh = np.array([(1 - a) * k, (1 - a) * b, a, 0.0])
    u = -g.k_p * fh + np.array([-s, -g.damping, 0.0, 1.0])
    M = np.zeros((4, 4))
    M[:2, :2] = Phi
    M[:2, :] += np.outer(Gam, u)
    M[2] = fh
    M[3] = np.array([0.0, 0.0, 0.0, 1.0]) - dt * g.k_i * fh
    return M


def force_law_gains(
    robot: Robot,
    q,
    normal,
    gains: Gains,
    stiffness: float,
    contact_damping: float,
    observer_gain: float,
    dt: float,
) -> NormalForceGains:
    """PI gains of the stiff-contact force law, checked on the sampled loop.

    The contact along ``n`` is a mass-spring-damper: ``omega_n = sqrt(k / Lambda_c)``,
    ``zeta = (b + c) / (2 sqrt(k Lambda_c))`` (``c`` the inner law's damping along
    ``n``). The integral gain on the force error is
    ``k_i = min(K_O, 2 zeta omega_n) / 4`` (a crossover a quarter of the slower of
    the force signal's bandwidth and the contact's resonance half-width, so the
    resonance peak ``1 / (2 zeta)`` stays below one), ``k_p = 0``; it is halved
    until the closed-loop matrix of the sampled normal axis
    (:func:`_normal_loop_matrix`) has a spectral radius below 0.999.

    Raises:
        ConfigurationError: The loop is unstable even without the integral (the
            sampled damping of the inner law on this contact: stiffness too high
            for the control period, ``omega_n T`` of order one).
    """
    m, c, s = normal_axis(robot, q, normal, gains.K, gains.Lambda)
    k, b = float(stiffness), float(contact_damping)
    wn = math.sqrt(k / m)
    zeta = (b + c) / (2.0 * math.sqrt(k * m))
    k_i = min(observer_gain, 2.0 * zeta * wn) / 4.0
    g = NormalForceGains(m, c, s, k, b, observer_gain, 0.0, k_i, 0.0)
    for _ in range(30):
        rad = float(np.max(np.abs(np.linalg.eigvals(_normal_loop_matrix(g, dt)))))
        g.spectral_radius = rad
        if rad < 0.999:
            return g
        g.k_i *= 0.5
    g.k_i = 0.0
    rad = float(np.max(np.abs(np.linalg.eigvals(_normal_loop_matrix(g, dt)))))
    g.spectral_radius = rad
    if rad >= 1.0:
        raise ConfigurationError(
            f"stiff-contact force law: the sampled normal loop is unstable on a {k:.3g} N/m "
            f"contact (Lambda_c = {m:.3g} kg, omega_n T = {wn * dt:.3g}, spectral radius "
            f"{rad:.4f}): raise control_rate or lower the gains K"
        )
    return g


class _NormalCorrection:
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


class _IdentifiedLaw:
    """What a controller does with a :class:`~ttcaf_pin.identification.ContactIdentifier`.

    *Position law* (soft contacts). Before trust: the belief's reference, moved
    into the surface at ``search_rate`` while no force is seen. After trust: the
    reference penetration ``delta_c`` follows ``F^-1(f_d(t))`` of the identified
    law (first order, ``time_constant``, with the target's rate fed forward), plus
    the integral ``delta_I' = k_i (f_d - F(d_meas, v_meas)) / F'(d_meas)``; the
    normal feed-forward blends over ``time_constant`` from the estimator to the
    identified law at the measured penetration and rate (a force signal without
    the estimator's lag); ``rho r`` is off. The joint reference is shifted by
    ``delta_c + delta_I - delta_d`` along the normal exactly
    (:class:`_NormalCorrection`).

    *Force law* (stiff contacts): the same reference (without ``delta_I``), and
    along the normal the feed-forward ``f_d + k_i integral(f_d - f_hat)`` instead
    of ``f_hat``, with :func:`force_law_gains`. A position-based reference alone
    cannot hold a stiff contact: its penetration (micrometres) is below the
    tracking error, and cancelling a stiff contact by its estimate removes the
    stiffness that keeps the loop stable.
    """

    def __init__(self, ctrl: Controller, ident: ContactIdentifier):
        self.ctrl = ctrl
        self.ident = ident
        self.task = ctrl.task
        self.n = ctrl.task.plane.normal
        self.corr = _NormalCorrection(ctrl.robot, ctrl.traj, self.n, ctrl.task.path)
        # the law is chosen at reset (it needs the start state); "loop" for TTC/TTCA/SPR
        self.mode = "loop" if ctrl.force_loop is not None else ident.law
        self.force_gains: NormalForceGains | None = None
        self.replaces_rho = False
        self._fh = np.zeros(3)

    def params(self) -> dict:
        out = {"model": self.ident.name, **self.ident.params(), "law": self.mode}
        if self.force_gains is not None:
            g = self.force_gains
            out.update(
                force_k_i=g.k_i,
                force_k_p=g.k_p,
                Lambda_c=g.mass,
                spectral_radius=g.spectral_radius,
            )
        return out

    def reset(self, t0: float, q, v) -> None:
        ctrl, ident, task = self.ctrl, self.ident, self.task
        T = len(ctrl.traj) * ctrl.dt
        hints = task.hints(T)
        ident.reset(ctrl.robot, task.plane, task.belief, ctrl.dt, hints)
        self.corr.reset()
        d0, dd0, _ = task.penetration(t0)
        self.delta_c, self.delta_c_dot = d0, dd0
        self.delta_i = 0.0
        self.w = 0.0
        self.i_f = 0.0
        self.search = 0.0
        self._moved = 0.0
        self._lost_limit = max(1, int(round(0.15 / ctrl.dt)))
        self._bound = 2.0 * max(hints.delta_max, 1e-6)
        d_op = task.belief.penetration_for(0.5 * max(hints.f_max, 1e-9))
        k_b = task.belief.stiffness(d_op)
        mode = ident.law
        est = ctrl.estimator
        self._obs_gain = getattr(est, "gain", None) if est.name == "momentum" else None
        if est.name == "sensor":
            self._obs_gain = 0.5 / ctrl.dt
        if ctrl.force_loop is not None:
            mode = "loop"  # TTC / TTCA / SPR: the identified law sets c0 only
        elif mode == "auto":
            _, _, s = normal_axis(ctrl.robot, q, self.n, ctrl.gains.K, ctrl.gains.Lambda)
            mode = "force" if k_b > 10.0 * s else "position"
        self.mode = mode
        if mode == "force":
            K_O = self._obs_gain if self._obs_gain is not None else ident.gain
            self.force_gains = force_law_gains(
                ctrl.robot, q, self.n, ctrl.gains, k_b, task.belief.damping(d_op), K_O, ctrl.dt
            )
        self.replaces_rho = mode == "force"

    def observe(self, t, terms, v, tau_prev, f_hat, f_measured) -> None:
        self.ident.update(t, terms, v, tau_prev, f_hat, f_measured)
        if self.ident.trusted and not self.replaces_rho:
            self.replaces_rho = True

    def start_tracking(self, t: float) -> None:
        """Tracking begins at ``t`` after an approach: the penetration command starts at
        the task's (the ramp's end), the integral and the correction from zero."""
        d, dd, _ = self.task.penetration(t)
        self.delta_c, self.delta_c_dot = d, dd
        self.delta_i = 0.0
        self.corr.reset()

    def reference(self, t: float, k: int, terms, t_path: float | None = None):
        """``(q_d, v_d, a_d)`` of sample ``k`` at ``t`` (``t_path``: the path's time, when
        it is not ``t``: after an approach)."""
        ctrl, ident, task = self.ctrl, self.ident, self.task
        dt = ctrl.dt
        fo = task.force
        fd, fd_dot, fd_dd = fo.value(t), fo.rate(t), fo.accel(t)
        d_nom, dd_nom, ddd_nom = task.penetration(t)
        tc = ident.time_constant
        if ident.trusted:
            # F(target) = f_d: target' = f_d' / F', target'' = (f_d'' - F'' target'^2) / F'
            target = ident.inverse(fd, self.delta_c, self.delta_c_dot)
            kt = ident.slope(target)
            h = 1e-3 * abs(target) + 1e-9
            k2 = (ident.slope(target + h) - ident.slope(target - h)) / (2.0 * h)
            rate_t = fd_dot / kt
            acc_t = (fd_dd - k2 * rate_t * rate_t) / kt
            rate_t += ident.surface_rate  # a tracked moving surface (ttcaf_pin.tracking)
            acc_t += ident.surface_accel
        else:
            if (
                ident.search_rate > 0.0
                and not ident.contact
                and ident.lost_samples > self._lost_limit
                and fd > 0.0
            ):
                self.search += dt * ident.search_rate
            elif ident.contact and self.search != self._moved:
                ident.move_prior(self.search)
                self._moved = self.search
            target = d_nom + self.search
            rate_t, acc_t = dd_nom, ddd_nom
        self.delta_c_dot = rate_t + (target - self.delta_c) / tc
        di_dot = 0.0
        if ident.trusted and self.mode == "position" and ident.k_i > 0.0 and ident.contact:
            dm = ident.d_meas
            e_f = fd - ident.force(dm, ident.v_meas)
            di_dot = ident.k_i * e_f / ident.slope(dm)
            nd = self.delta_i + dt * di_dot
            if abs(nd) > self._bound:
                di_dot = 0.0
        delta_ref = self.delta_c + self.delta_i
        rate = self.delta_c_dot + di_dot
        ctrl.last.delta_c = delta_ref
        self.delta_c += dt * self.delta_c_dot
        self.delta_i += dt * di_dot
        return self.corr.solve(k, t if t_path is None else t_path, delta_ref, rate, acc_t)

    def feedforward(self, t: float, f_hat: np.ndarray) -> np.ndarray:
        ident, n, out = self.ident, self.n, self._fh
        f_hat_n = -float(f_hat @ n)
        if self.mode == "force":
            fd = self.task.force.value(t)
            g = self.force_gains
            sig = f_hat_n if self._obs_gain is not None else ident.y
            if ident.trusted and ident.feedforward == "model":
                # the identified law at the measured penetration: no observer lag
                self.w += self.ctrl.dt / ident.time_constant * (1.0 - self.w)
                f_model = max(ident.force(ident.d_meas, ident.v_meas), 0.0)
                sig = self.w * f_model + (1.0 - self.w) * sig
            e = fd - sig
            f_n = fd + g.k_p * e + self.i_f
            self.i_f += self.ctrl.dt * g.k_i * e
            # tangential part of the estimate, normal part from the law
            np.multiply(n, f_hat_n - f_n, out=out)
            out += f_hat
            return out
        if not ident.trusted or ident.feedforward == "estimator" or self.mode == "loop":
            return f_hat
        self.w += self.ctrl.dt / ident.time_constant * (1.0 - self.w)
        f_model = max(ident.force(ident.d_meas, ident.v_meas), 0.0)
        f_n = self.w * f_model + (1.0 - self.w) * f_hat_n
        np.multiply(n, f_hat_n - f_n, out=out)
        out += f_hat
        return out


#: Controllers by registry name (a :class:`~ttcaf_pin.registry.Registry`).
CONTROLLERS: Registry[BaseController] = Registry("controller", BaseController)

_K = TypeVar("_K", bound=type)


def register_controller(cls: _K | None = None, *, replace: bool = False) -> Any:
    """Class decorator: make a controller class available by its ``name``.

    ``@register_controller`` or ``@register_controller(replace=True)`` (to
    replace a name registered by another class, e.g. ``"ttcaf"``, on purpose).
    Extra constructor parameters of the class (keyword arguments after
    ``robot, task, trajectory``) can be set from a scenario's ``[controller]``
    table.

    Raises:
        ConfigurationError: Not a concrete :class:`~ttcaf_pin.protocol.BaseController`
            subclass (a :class:`Controller` or your own), no ``name``, or
            the name is taken by another class and ``replace`` is False.
    """
    return CONTROLLERS.register(cls, replace=replace)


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


def default_estimator_of(controller: str) -> str | None:
    """The registry name of a registered controller's default estimator (``None``:
    no controller of that name)."""
    cls = CONTROLLERS.get(controller)
    return None if cls is None else cls.default_estimator


def available_controllers() -> list[str]:
    """Registered controller names."""
    return list(CONTROLLERS)


def make_controller(
    name: str,
    robot: Robot,
    task: TaskReference,
    trajectory: JointTrajectory,
    **kwargs: Any,
) -> Controller:
    """Build a controller by registry name (``ttcaf``, ``no-force``, ``sensor``, ...)
    or import path (``"package.module:Class"``).

    Raises:
        UnknownName: Unknown name (lists the registered ones).
        ConfigurationError: A keyword the class does not take (lists the valid ones).
    """
    return CONTROLLERS.build(name, robot, task, trajectory, **kwargs)
