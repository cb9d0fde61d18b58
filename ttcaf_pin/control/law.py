"""The built-in law: :class:`Controller`, the inner tracking law plus what it does with force.

Every built-in controller is the same *inner tracking law* (docs/theory.md),

    tau = M (qdd_d + Lambda e_dot) + h + (0.5 Mdot + K) r    [+ J^T f_hat + rho r]

with ``e = q_d - q``, ``r = e_dot + Lambda e`` (torques N m, forces N), built from the terms
of :mod:`~.terms` (each with its parameters, record fields and compiled export), an
estimator, an optional outer force loop (:mod:`~.force_loop`) and an optional identified law
(:mod:`~.identified`). The registered presets (``ttcaf``, ``no-force``, ...) are in
:mod:`~.presets`.

The sampled interface is what a robot loop calls: :meth:`Controller.reset`
once, then :meth:`Controller.step` once per control period.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..estimation.base import ForceEstimator, TaskHints, make_estimator
from ..estimation.identification import ContactIdentifier, make_identifier
from ..exceptions import ConfigurationError, InvalidSample, NotReady, ReferenceEnded
from ..protocol import BaseController
from ..robot import Robot
from ..task.spec import TaskReference
from ..task.trajectory import JointTrajectory
from .force_loop import ForceLoop
from .gains import Gains, is_diagonal
from .identified import IdentifiedLaw
from .native_estimators import estimator_spec, estimator_support, estimator_write_back
from .native_spec import task_spec, task_support
from .native_step import prepare
from .terms import (
    EffortLimit,
    EstimatorFeedforward,
    JointFrictionTerm,
    LoopShift,
    ModelTorque,
    RhoTerm,
    TrackingLaw,
    overridden,
)

__all__ = ["Controller"]

_ZERO3 = np.zeros(3)


class Controller(BaseController):
    """The built-in laws: inner tracking law + what it does with force.

    Args:
        robot: The arm (its :meth:`~Robot.compute` is called once per step).
        task: Task-space reference (surface, path, force profile, belief).
        trajectory: Joint reference sampled at the control period.
        estimator: Force estimator instance or registry name; default per class.
        gains: :class:`~.gains.Gains`; default :meth:`default_gains` (the gain rule).
        force_loop: Optional :class:`~.force_loop.ForceLoop` (outer loop on the estimate).
        joint_friction: Optional model of the joint friction (an object with
            ``torque(v) -> (nv,)``, e.g. an identified
            :class:`~ttcaf_pin.plant_model.JointFriction`): its torque at the
            measured ``v`` is added to the law, and the estimator is given the
            torque that reaches the rigid body, ``tau - tau_f(v)``.

    The law's terms (:mod:`~.terms`): :attr:`inner_law` (:class:`~.terms.TrackingLaw`),
    :attr:`feedforward_term`, :attr:`rho_r_term`, :attr:`loop_shift` (with a force loop),
    :attr:`friction_term` (with ``joint_friction``), :attr:`model_torque_term` (an
    estimator with a model torque, set at :meth:`reset`), :attr:`effort_limit`; and
    :attr:`identified_law` (with an active identifier).

    After each :meth:`step`, :attr:`last` (a :class:`~ttcaf_pin.protocol.StepRecord`)
    describes that sample; ``f_hat``, ``e``, ``edot``, ``q_d``, ``v_d``, ``delta_c``,
    ``saturated`` and ``tau`` read the same fields. ``f_hat`` may be the
    estimator's own buffer, rewritten by the next step: copy it to keep it.
    The torque :meth:`step` returns is a new array each time. For the built-in
    laws and estimators :meth:`step` runs compiled, with the same results per step
    (:attr:`step_backend`, :mod:`ttcaf_pin.control.native_step`). A subclass keeps the
    compiled path unless it overrides the math (:data:`COMPILED_METHODS`, a term's or
    the estimator's ``update``): a new gain rule (:meth:`default_gains`), force-loop rule
    (:meth:`default_force_loop`), tuning hints or class flags run compiled.
    """

    name: ClassVar[str] = ""
    default_estimator: ClassVar[str] = "none"
    feedforward: ClassVar[bool] = False  # J^T f_hat in the law
    rho_term: ClassVar[bool] = False
    default_loop: ClassVar[str | None] = None
    default_k_f: ClassVar[float] = 20.0  # 1/s, outer force-loop gain
    #: The methods whose math the compiled step reproduces: a subclass that overrides one
    #: of them runs in Python (``step_backend_reason`` names them).
    COMPILED_METHODS: ClassVar[tuple[str, ...]] = (
        "step",
        "_checked",
        "_sample",
    )
    #: Which path :meth:`step` takes, read at :meth:`reset`: ``"auto"`` the compiled
    #: step when it covers this controller (:mod:`ttcaf_pin.control.native_step`),
    #: ``"native"`` that or an error at ``reset``, ``"python"`` always the Python
    #: reference (which also takes effect at once, between two steps).
    step_backend: str = "auto"
    #: Why :meth:`step` runs in Python (``None`` when compiled), set by :meth:`reset`.
    step_backend_reason: str | None = None
    #: The compiled step (:mod:`~.native_step`, built at the first step after :meth:`reset`),
    #: or ``None``: :meth:`step` runs the Python path.
    compiled_step: Any = None
    model_torque_term: ModelTorque | None = None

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
        if gains is None:
            gains = self.default_gains(robot, task, trajectory, identifier)
        self.gains = gains
        loop = loop or self.default_loop
        k_f = self.default_k_f if k_f is None else k_f
        if force_loop is None and loop is not None:
            force_loop = self.default_force_loop(task, loop, k_f, gamma, c0_scale)
        self.force_loop = force_loop
        nv = robot.nv
        self.n = task.plane.normal
        self.tau_prev = np.zeros(nv)
        self.r = np.zeros(nv)
        self.last.v_d = np.array(trajectory.v[0], dtype=float)
        self._nq, self._nv = robot.nq, nv
        self._ready = False
        # Hot-path caches: reference arrays.
        self._Q, self._V, self._A = trajectory.q, trajectory.v, trajectory.a
        self._rate = 1.0 / trajectory.dt
        self._last = len(trajectory) - 1
        # A streaming reference is solved per sample: one call gives (q_d, v_d, a_d).
        self._sample_ref = None if isinstance(trajectory, JointTrajectory) else trajectory.sample
        # The terms of the law.
        self.inner_law = TrackingLaw(gains, robot)
        self.feedforward_term = EstimatorFeedforward(self.feedforward)
        self.rho_r_term = RhoTerm(gains, self.rho_term and gains.rho, self._rate)
        self.loop_shift = None if force_loop is None else LoopShift(force_loop)
        self.friction_term = None if joint_friction is None else JointFrictionTerm(joint_friction)
        self.effort_limit = EffortLimit(robot.effort_limit)
        self._n_f = tuple(float(x) for x in self.n)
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
        self.identified_law = (
            IdentifiedLaw(identifier, robot, task, trajectory, self.dt, force_loop is not None)
            if identifier is not None and identifier.active
            else None
        )
        # With an approach (a phased task) the identifier observes from the start (it
        # takes samples in contact only) and shapes the reference from tracking on.
        self._law_tracking = False

    # ------------------------------------------------------------- the rules
    def default_gains(
        self, robot: Robot, task: TaskReference, trajectory: JointTrajectory, identifier: Any
    ) -> Gains:
        """The gain rule when no ``gains`` are given: :meth:`Gains.default_for
        <ttcaf_pin.control.gains.Gains.default_for>` at the start of the reference, stiff
        enough for the believed contact (not with an identifier: its stiff-contact law sizes
        its gains). Override it for another rule (the law still runs compiled)."""
        if identifier is not None:
            return Gains.default_for(robot, trajectory.q[0], dt=trajectory.dt)
        k_b = task.belief.stiffness(task.belief.penetration_for(task.force.max))
        return Gains.default_for(robot, trajectory.q[0], dt=trajectory.dt, stiffness=k_b,
                                 normal=task.plane.normal)  # fmt: skip

    def default_force_loop(
        self, task: TaskReference, kind: str, k_f: float, gamma: float, c0_scale: float
    ) -> ForceLoop:
        """The outer loop of kind ``kind`` when none is given: compliance
        ``c0 = c0_scale / k_belief`` (m/N) at the largest desired force."""
        c0 = c0_scale / task.belief.stiffness(task.belief.penetration_for(task.force.max))
        return ForceLoop(kind, c0=c0, k_f=k_f, gamma=gamma)

    def __getstate__(self) -> dict:
        """A copy or a pickle rebuilds the compiled step at its first step (from the
        copied Python state, which owns it)."""
        state = self.__dict__.copy()
        if state.get("compiled_step") is not None:
            state["compiled_step"] = prepare(self)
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

    @property
    def _law(self) -> IdentifiedLaw | None:
        """Old name of :attr:`identified_law`."""
        return self.identified_law

    @property
    def _finite_limit(self) -> bool:
        """Old name of ``effort_limit.active`` (the law clips its torque)."""
        return self.effort_limit.active

    @_finite_limit.setter
    def _finite_limit(self, value: bool) -> None:
        self.effort_limit.active = bool(value)

    # --------------------------------------------------------------- reports
    def params(self) -> dict:
        g = self.gains
        out = {
            "K": (np.diag(g.K) if is_diagonal(g.K) else g.K).tolist(),
            "Lambda": (np.diag(g.Lambda) if is_diagonal(g.Lambda) else g.Lambda).tolist(),
            "rho": bool(self.rho_term and g.rho),
        }
        if self.rho_term and g.rho:
            out.update(rho_max=g.rho_max, W=g.W)
            if math.isfinite(g.rho_gain_max):
                out.update(rho_gain_max=g.rho_gain_max)
        if self.force_loop is not None:
            out.update(self.force_loop.params())
        if self.joint_friction is not None and hasattr(self.joint_friction, "params"):
            out["joint_friction"] = self.joint_friction.params()
        if self.identified_law is not None:
            out["identification"] = self.identified_law.params()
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
            f_n = self.loop_shift.f_n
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
            self.loop_shift.f_n = float(x[i + 2])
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
            law = self.inner_law
            extra.update(
                contact_inertia=1.0 / den,
                loop_rate=max(0.0, float(Jn @ np.linalg.solve(M, law.K @ w))),
                lam=max(0.0, float(Jn @ (law.Lambda @ w))),
            )
        return replace(hints, **extra)

    # ------------------------------------------------------------ protocol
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
        est = self.estimator
        est.reset(self.robot, self.task.plane, self.dt, q, v, self.last_hints)
        self.tau_prev = np.zeros(self._nv)  # (not the array returned to the caller)
        self.rho_r_term.reset()
        if self._phase is not None:
            self.task.reset()
            self._f_n_hat = 0.0
        if self.loop_shift is not None:
            # with an approach the loop starts with tracking, at the track's f_d(0)
            self.loop_shift.reset(getattr(self.task, "track", self.task).force.value(t0))
        self.model_torque_term = ModelTorque(est) if hasattr(est, "model_torque") else None
        self._ready = True
        law = self.identified_law
        if law is not None:
            law.reset(t0, q, v, gains=self.gains, estimator=est, loop=self.force_loop is not None)
            self._law_tracking = False
        self.compiled_step = prepare(self)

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
        nat = self.compiled_step
        if nat is not None and self.step_backend != "python":  # the compiled step
            return nat(self, t, q, v, f_measured, dt, tau_measured)
        q, v, tau_in = self._checked(q, v, dt, tau_measured)
        robot = self.robot
        rec = self.last
        terms = robot.compute(q, v)
        # the joint reference of the sample
        if self._phase is None:
            x = t * self._rate + 0.5  # the nearest sample (JointTrajectory.index)
            k = int(x)
            if k > self._last or x < 0.0:
                self.reference_ended(t, k)
            if self._sample_ref is None:
                q_d, v_d, a_d = self._Q[k], self._V[k], self._A[k]
            else:
                q_d, v_d, a_d = self._sample_ref(k)
        else:
            q_d, v_d, a_d = self._phase(t, self._f_n_hat)
        # the identified law's reference, or the outer loop's shift of it
        law, shift = self.identified_law, self.loop_shift
        if law is not None:
            law.observe(t, terms, v, tau_in, rec.f_hat, f_measured)
            if shift is None:
                if self._phase is None:
                    q_d, v_d, a_d = law.reference(t, k, terms)
                    rec.delta_c = law.delta_ref
                elif self.task.tracking:  # after the approach
                    q_d, v_d, a_d = self._law_after_approach(t, terms)
                    rec.delta_c = law.delta_ref
            elif law.ident.trusted:
                self.force_loop.c0 = law.loop_compliance(self.force_loop.delta_c)
        if shift is not None and (self._phase is None or self.task.tracking):
            q_d, v_d = shift.shift(t, self.dt, self.task, robot, terms, self.n, q_d, v_d, rec)
        rec.q_d, rec.v_d = q_d, v_d
        # the inner law's errors, the estimate, the torque
        inner = self.inner_law
        e, edot, r, u = inner.errors(q, v, q_d, v_d, a_d)
        rec.e, rec.edot, self.r = e, edot, r
        f_hat = self.estimator.update(t, terms, v, r, tau_in, f_measured)
        rec.f_hat = f_hat
        if self._normal_of is not None:
            self.n = n_t = self._normal_of(t)
            self._n_f = (float(n_t[0]), float(n_t[1]), float(n_t[2]))
        if self._phase is not None:
            self._f_n_hat = -float(f_hat @ self.n)
        # tau = M (qdd_d + Lambda e_dot) + h + (0.5 Mdot + K) r  [+ J^T f_hat + rho r]
        tau = inner.torque(terms, u, r)
        ff = self.feedforward_term
        if ff.enabled:
            ff_law = law is not None and (self._phase is None or self._law_tracking)
            ff.add(tau, law.feedforward(t, f_hat) if ff_law else f_hat, terms.J)
        rho = self.rho_r_term
        if rho.enabled and (law is None or not law.replaces_rho):
            rho.add(tau, t, r, f_hat, terms.J, self._n_f, self.task.force)
        if shift is not None:
            shift.observe(f_hat, self.n)
        if self.model_torque_term is not None:  # an estimator that fits the model error
            self.model_torque_term.add(tau)
        tau_f = None
        if self.friction_term is not None:
            tau_f = self.friction_term.add(tau, v)
        self.effort_limit.clip(tau, rec)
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
        task, law = self.task, self.identified_law
        t_rel = t - task.t_track
        k = min(max(int(t_rel * self._rate + 0.5), 0), self._last)
        if not self._law_tracking:
            law.start_tracking(t)
            self._law_tracking = True
        return law.reference(t, k, terms, t_rel)

    def reference_ended(self, t: float, k: int) -> None:
        """Refuse a sample outside the joint reference (it used to be clamped silently).

        Raises:
            ReferenceEnded: Always (``t`` in s, ``k`` the nearest sample).
        """
        end = self._last * self.dt
        raise ReferenceEnded(
            f"t = {t:.6g} s is outside the joint reference, which covers [0, {end:.6g}] s "
            f"(sample {k} of 0..{self._last}): plan or stream a longer reference, or hold "
            "the robot (a Watchdog holds the gravity torque)"
        )

    _past_end = reference_ended  # (its old name)

    # ------------------------------------------------------------ compiled form
    def native_support(self, per_step: bool = False) -> str | None:
        """``None`` when the compiled law computes this controller (after :meth:`reset`),
        else why not: what it names (this class when it overrides the math of
        :data:`COMPILED_METHODS`, a term, the estimator, the task).

        ``per_step``: for the robot loop's compiled step (:mod:`~.native_step`).
        """
        bad = overridden(self, Controller, self.COMPILED_METHODS)
        if bad:
            return (
                f"controller {type(self).__name__} is not a built-in law "
                f"(it overrides {', '.join(bad)})"
            )
        if self.friction_term is not None:
            why = self.friction_term.native_support()
            if why is not None:
                return why
        law = self.identified_law
        if law is not None:
            why = law.native_support(per_step)
            if why is not None:
                return why
        why = task_support(self.task, self.traj, per_step, loop=self.loop_shift is not None,
                           identified=law is not None)  # fmt: skip
        if why is not None:
            return why
        why = estimator_support(self.estimator, per_step)
        if why is not None:
            return why
        for term in (
            self.inner_law,
            self.feedforward_term,
            self.rho_r_term,
            self.loop_shift,
            self.effort_limit,
        ):
            why = None if term is None else term.native_support()
            if why is not None:
                return why
        return None

    def native_spec(self, n_samples: int | None) -> dict:
        """What the compiled law and estimator read from this controller after :meth:`reset`.

        ``n_samples``: the number of control samples of a ``simulate`` run (the force
        loop's reference penetration, a tabulated force profile, a curved surface's normal
        are tabulated per sample), or ``None`` for the robot loop's per-step object
        (:mod:`~.native_step`), which is given them per step.

        Raises:
            ConfigurationError: Not covered (:meth:`native_support` says why).
        """
        why = self.native_support(per_step=n_samples is None)
        if why is not None:
            raise ConfigurationError(f"the compiled law does not cover {why}")
        robot = self.robot
        cfg: dict[str, Any] = {"frame_id": int(robot.frame_id), "plain": bool(robot.all_plain)}
        cfg.update(self.inner_law.native_spec())
        cfg.update(self.rho_r_term.native_spec())
        cfg.update(self.feedforward_term.native_spec())
        cfg.update(task_spec(self.task, self.traj, self.dt, n_samples))
        if self._phase is not None:  # the phase switch's input: the last normal estimate
            cfg["approach"]["f_n_hat"] = self._f_n_hat
        cfg.update(self.effort_limit.native_spec())
        if self.friction_term is not None:
            cfg.update(self.friction_term.native_spec())
        if self.loop_shift is None:
            cfg["loop"] = -1
        else:
            cfg.update(self.loop_shift.native_spec(self.task, self.dt, n_samples))
        cfg.update(estimator_spec(self.estimator, n_samples))
        if self.identified_law is not None:
            cfg.update(self.identified_law.native_spec(self.last.f_hat, n_samples))
            if "id_law" in cfg:  # with an approach: shaping the reference already?
                cfg["id_law"]["tracking"] = bool(self._law_tracking)
        return cfg

    def native_write_back(self, state: dict) -> None:
        """Leave the controller as the Python loop would after its last sample
        (``state``: the compiled loop's outputs and carried state, ``Sim.state()``)."""
        s = state
        self.tau_prev, self.tau = s["tau_prev"], s.get("tau", s["tau_prev"]).copy()
        self.e, self.edot, self.r = s["e"], s["edot"], s["r"]
        self.q_d, self.v_d = s["q_d"], s["v_d"]
        self.saturated, self.delta_c = bool(s["saturated"]), float(s["delta_c"])
        estimator_write_back(self.estimator, s)
        self.f_hat = self.estimator.f_hat
        if self.force_loop is not None:
            self.force_loop.native_write_back(s)
        if self.identified_law is not None:
            self.identified_law.native_write_back(s)
            self._law_tracking = bool(s.get("id_law", {}).get("tracking", False))
        if self._phase is not None:  # the approach's state machine
            self.task.native_write_back(s["approach"])
            self._f_n_hat = float(s["approach"]["f_n_hat"])

    def native_checked_step(self, t, q, v, f_measured, dt, tau_measured) -> np.ndarray:
        """The compiled step of a sample the extension's entry does not take as it is: the
        Python path's checks and errors (and conversions: a list, a strided array), then the
        compiled step. (The extension calls it as ``type(ctrl).native_checked_step(ctrl,
        ...)``.)"""
        q, v, tau_in = self._checked(q, v, dt, tau_measured)
        x = t * self._rate + 0.5  # the nearest sample, as the Python path
        k = int(x)
        if k > self._last or x < 0.0:
            self.reference_ended(t, k)
        if f_measured is None:
            if getattr(self.estimator, "needs_measurement", False):  # the Python path's error
                self.estimator.update(t, None, v, None, tau_in, None)
            f_measured = _ZERO3
        f = np.asarray(f_measured, dtype=float).reshape(3)
        d = dd = 0.0
        if self.loop_shift is not None:
            d, dd, _ = self.task.penetration(t)
        own = self.compiled_step.__self__
        return own.step(self, float(t), q, v, f, np.asarray(tau_in, dtype=float), d, dd)
