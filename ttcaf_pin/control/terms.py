"""The terms the built-in law is built from, each with its parameters, record fields and export.

``tau = M (qdd_d + Lambda e_dot) + h + (0.5 Mdot + K) r  [+ J^T f_hat] [+ rho r]``, plus an
outer loop's reference shift, the estimator's model torque, a joint friction model and the
effort clipping. Every term is a small object: its parameters, the
:class:`~ttcaf_pin.protocol.StepRecord` fields it fills (``RECORD_FIELDS``), what it computes
per sample, and its compiled form: ``native_support()`` (``None``, or why the compiled loop
cannot compute it: a subclass that overrides the math) and ``native_spec()`` (the entries of
the compiled loop's configuration it owns). Torques in N m, forces in N (world), time in s.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .force_loop import ForceLoop
from .gains import Gains, is_diagonal

__all__ = [
    "TrackingLaw",
    "EstimatorFeedforward",
    "RhoTerm",
    "LoopShift",
    "ModelTorque",
    "JointFrictionTerm",
    "EffortLimit",
    "overridden",
]


def overridden(obj: Any, base: type, methods: tuple[str, ...]) -> list[str]:
    """The names of ``methods`` that ``type(obj)`` does not take from ``base`` (the math a
    subclass changes: the compiled form is ``base``'s)."""
    cls = type(obj)
    return [m for m in methods if getattr(cls, m, None) is not getattr(base, m)]


def _support(obj: Any, base: type, methods: tuple[str, ...], what: str) -> str | None:
    if not isinstance(obj, base):
        return f"{what} {type(obj).__name__} is not a {base.__name__}"
    bad = overridden(obj, base, methods)
    if bad:
        return f"{what} {type(obj).__name__} overrides {', '.join(bad)}"
    return None


class TrackingLaw:
    """The inner tracking law: ``e = q_d - q`` (a Lie difference on continuous joints),
    ``e_dot = v_d - v``, ``r = e_dot + Lambda e`` and the torque
    ``M (a_d + Lambda e_dot) + h + (0.5 Mdot + K) r``.

    Args:
        gains: ``K`` (N m s/rad) and ``Lambda`` (1/s) are read from it.
        robot: The arm (its ``difference`` for continuous joints).
    """

    RECORD_FIELDS = ("e", "edot")
    MATH = ("errors", "torque")

    def __init__(self, gains: Gains, robot: Any):
        self.K, self.Lambda = gains.K, gains.Lambda
        self.robot = robot
        self.plain = bool(robot.all_plain)
        lam = gains.Lambda
        self.lam_diag = np.diag(lam).copy() if is_diagonal(lam) else None
        self._B = np.zeros((robot.nv, robot.nv))

    def errors(self, q, v, q_d, v_d, a_d):
        """``(e, e_dot, r, u)`` with ``u = a_d + Lambda e_dot`` (new arrays)."""
        e = q_d - q if self.plain else self.robot.difference(q, q_d)
        edot = v_d - v
        lam = self.lam_diag
        if lam is not None:
            r = edot + lam * e
            u = a_d + lam * edot
        else:
            r = edot + self.Lambda @ e
            u = a_d + self.Lambda @ edot
        return e, edot, r, u

    def torque(self, terms, u, r) -> np.ndarray:
        """``M u + h + (0.5 Mdot + K) r`` (a new array) from the robot terms at ``(q, v)``."""
        B = self._B
        np.multiply(terms.Mdot, 0.5, out=B)
        B += self.K
        tau = terms.M @ u
        tau += terms.h
        tau += B @ r
        return tau

    def native_support(self) -> str | None:
        return _support(self, TrackingLaw, self.MATH, "tracking law")

    def native_spec(self) -> dict:
        return {
            "K": np.asarray(self.K, dtype=float),
            "Lambda": np.asarray(self.Lambda, dtype=float),
            "lambda_diag": self.lam_diag is not None,
        }


class EstimatorFeedforward:
    """``J^T f`` of the force estimate (or what the identified law feeds forward instead).

    Args:
        enabled: The law feeds the estimate forward (``TTCAF``, ``sensor``).
    """

    RECORD_FIELDS = ("f_hat",)
    MATH = ("add",)

    def __init__(self, enabled: bool):
        self.enabled = bool(enabled)

    def add(self, tau: np.ndarray, f: np.ndarray, J: np.ndarray) -> None:
        """``tau += J^T f`` in place (``J``: the contact point's 3 x nv Jacobian)."""
        tau += f @ J

    def native_support(self) -> str | None:
        return _support(self, EstimatorFeedforward, self.MATH, "feed-forward")

    def native_spec(self) -> dict:
        return {"feedforward": self.enabled}


class RhoTerm:
    """The ``rho r`` term of Theorem 2.2, saturated (Remark 2.3).

    ``rho = (Delta_f_dot^T K_Delta Delta_f + W) / ||r||^2`` with ``Delta_f = f_d - f_hat``
    (world, N) and ``Delta_f_dot`` its backward difference over the control period (at the
    first sample, ``f_d_dot``: ``f_hat`` taken as steady). Saturated so that ``||rho r||``
    stays below the smaller of ``rho_max`` and ``||J^T Delta_f||`` (Remark 2.3 limits
    the term without saying how; this bound keeps it from outweighing the force error it
    is there to dominate); zero for ``||r|| < rho_r_min``; ``|rho| <= rho_gain_max``.

    Args:
        gains: ``K_delta``, ``W``, ``rho_max``, ``rho_r_min``, ``rho_bound_force_error``,
            ``rho_gain_max`` are read from it (at each sample).
        enabled: The law has the term (``rho_term`` and ``gains.rho``).
        rate: The control rate ``1 / dt`` (1/s).

    Attributes:
        dfd_prev: ``Delta_f`` of the previous sample (3 floats), ``None`` at the first.
    """

    RECORD_FIELDS: tuple[str, ...] = ()
    MATH = ("scale", "add")

    def __init__(self, gains: Gains, enabled: bool, rate: float):
        self.gains = gains
        self.enabled = bool(enabled)
        self.rate = float(rate)
        self.K_delta_identity = bool(np.array_equal(gains.K_delta, np.eye(3)))
        self.dfd_prev: tuple[float, float, float] | None = None

    def reset(self) -> None:
        self.dfd_prev = None

    def scale(self, t: float, r: np.ndarray, f_hat: np.ndarray, J: np.ndarray, n_f, force):
        """The scalar ``rho`` at ``t`` (``n_f``: the normal as 3 floats; ``force``: the
        task's force profile, N)."""
        g = self.gains
        n0, n1, n2 = n_f
        fd = force.value(t)
        h0, h1, h2 = f_hat.tolist()
        # 3-vectors in plain floats: cheaper than numpy calls at this size
        d0, d1, d2 = -n0 * fd - h0, -n1 * fd - h1, -n2 * fd - h2  # Delta_f = f_d - f_hat
        prev = self.dfd_prev
        if prev is None:
            rate = force.rate(t)
            e0, e1, e2 = -n0 * rate, -n1 * rate, -n2 * rate
        else:
            k = self.rate
            e0, e1, e2 = (d0 - prev[0]) * k, (d1 - prev[1]) * k, (d2 - prev[2]) * k
        self.dfd_prev = (d0, d1, d2)
        rr = float(r @ r)
        if rr < g.rho_r_min * g.rho_r_min:
            return 0.0
        if self.K_delta_identity:
            num = e0 * d0 + e1 * d1 + e2 * d2 + g.W
        else:
            num = float(np.array([e0, e1, e2]) @ (g.K_delta @ np.array([d0, d1, d2]))) + g.W
        mag = abs(num) / math.sqrt(rr)  # ||rho r||
        bound = g.rho_max
        if g.rho_bound_force_error:
            Jd = np.array([d0, d1, d2]) @ J  # J^T Delta_f
            bound = min(bound, math.sqrt(float(Jd @ Jd)))
        scale = num / rr
        if mag > bound:
            scale *= bound / mag
        if abs(scale) > g.rho_gain_max:
            scale = math.copysign(g.rho_gain_max, scale)
        return scale

    def add(self, tau, t, r, f_hat, J, n_f, force) -> None:
        """``tau += rho r`` in place."""
        rho = self.scale(t, r, f_hat, J, n_f, force)
        if rho != 0.0:
            tau += rho * r

    def native_support(self) -> str | None:
        return _support(self, RhoTerm, self.MATH, "rho term")

    def native_spec(self) -> dict:
        g = self.gains
        return {
            "use_rho": self.enabled,
            "K_delta": np.asarray(g.K_delta, dtype=float),
            "K_delta_identity": bool(np.array_equal(g.K_delta, np.eye(3))),
            "W": float(g.W),
            "rho_max": float(g.rho_max),
            "rho_r_min": float(g.rho_r_min),
            "rho_gain_max": float(g.rho_gain_max),
            "rho_bound_force_error": bool(g.rho_bound_force_error),
        }


class LoopShift:
    """An outer force loop's reference shift along the normal by ``delta_c - delta_d``.

    The planned trajectory already contains ``delta_d(t)`` of the belief; the loop's
    command (:class:`~.force_loop.ForceLoop`, m) differs from it by a small amount (mm),
    applied to first order through the pseudo-inverse of the contact Jacobian at the
    current state (error O(shift^2)). The loop is driven by the normal force estimate of
    the previous sample (``f_d`` at the first).

    Attributes:
        loop: The :class:`~.force_loop.ForceLoop`.
        f_n: The normal force the loop integrates at the next sample (N), ``None`` before
            the first sample.
    """

    RECORD_FIELDS = ("delta_c",)
    MATH = ("shift", "observe")

    def __init__(self, loop: ForceLoop):
        self.loop = loop
        self.f_n: float | None = None

    def reset(self, f_d0: float) -> None:
        self.loop.reset(f_d0)
        self.f_n = None

    def shift(self, t, dt, task, robot, terms, n, q_d, v_d, rec):
        """``(q_d, v_d)`` shifted at ``t``; writes ``rec.delta_c`` (the loop's command)."""
        loop = self.loop
        fd, fd_dot = task.force.value(t), task.force.rate(t)
        f_n = self.f_n if self.f_n is not None else fd
        delta_c = loop.update(dt, fd, fd_dot, f_n)
        rec.delta_c = delta_c
        d_nom, dd_nom, _ = task.penetration(t)
        col = np.linalg.pinv(terms.J, rcond=1e-8) @ (-n)
        q_d = robot.integrate(q_d, col * (delta_c - d_nom))
        v_d = v_d + col * (loop.u - dd_nom)
        return q_d, v_d

    def observe(self, f_hat: np.ndarray, n: np.ndarray) -> None:
        """Keep the normal component ``-f_hat . n`` (N) for the next sample."""
        self.f_n = -float(f_hat @ n)

    def native_support(self) -> str | None:
        why = _support(self, LoopShift, self.MATH, "loop shift")
        return why if why is not None else self.loop.native_support()

    def native_spec(self, task: Any, dt: float, n_samples: int | None) -> dict:
        """The loop's export plus the belief's penetration ``(d, d')`` per sample of a
        ``simulate`` run (``n_samples``), or empty tables (the per-step object is given
        ``task.penetration(t)`` at each step)."""
        pen = (
            np.zeros((0, 2))
            if n_samples is None
            else np.array([task.penetration(k * dt)[:2] for k in range(n_samples)])
        )
        out = self.loop.native_spec()
        out.update(d_nom=np.ascontiguousarray(pen[:, 0]), dd_nom=np.ascontiguousarray(pen[:, 1]))
        return out


class ModelTorque:
    """The torque of an estimator that fits the robot's model error (``model_torque``, nv)."""

    RECORD_FIELDS: tuple[str, ...] = ()

    def __init__(self, estimator: Any):
        self.estimator = estimator

    def add(self, tau: np.ndarray) -> None:
        mt = self.estimator.model_torque
        if mt is not None:
            tau += mt

    def native_support(self) -> str | None:
        return "an estimator with a model torque"


class JointFrictionTerm:
    """A joint friction model's torque at the measured ``v`` (``model.torque(v)``, nv)."""

    RECORD_FIELDS: tuple[str, ...] = ()

    def __init__(self, model: Any):
        self.model = model

    def add(self, tau: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``tau += tau_f(v)`` in place; returns ``tau_f``."""
        tau_f = self.model.torque(v)
        tau += tau_f
        return tau_f

    def native_support(self) -> str | None:
        """``None`` for a :class:`~ttcaf_pin.sim.plant_model.JointFriction` (the compiled
        loop computes its ``torque``), else why not (another model)."""
        from ..sim.plant_model import JointFriction

        if type(self.model) is not JointFriction:
            return f"controller joint_friction {type(self.model).__name__}"
        return None

    def native_spec(self) -> dict:
        """``ctrl_friction``: the model's ``viscous``, ``coulomb`` (nv) and ``inv_eps``."""
        return {"ctrl_friction": self.model.native_spec()}


class EffortLimit:
    """Clip the torque to the joints' effort limits (N m) and flag it (``saturated``).

    Attributes:
        limit: The limits (nv, N m; ``inf``: none).
        active: Clip at all (all limits finite); off: the torque is returned as computed.
    """

    RECORD_FIELDS = ("tau", "saturated")
    MATH = ("clip",)

    def __init__(self, limit: np.ndarray):
        self.limit = limit
        self.active = bool(np.all(np.isfinite(limit)))
        self.min_limit = float(np.min(limit)) if limit.size else math.inf
        # Per-step constants: the limits as floats, and the lower bound of the clip.
        self._limits = [float(x) for x in limit]
        self._neg_limit = -limit

    def clip(self, tau: np.ndarray, rec) -> None:
        """Clip ``tau`` in place; sets ``rec.saturated`` (when :attr:`active`)."""
        if self.active:
            # The comparisons on plain floats (a few numpy calls on an nv-vector cost
            # more); fast path: below the smallest limit nothing can saturate.
            mags = [abs(x) for x in tau.tolist()]
            sat = max(mags) > self.min_limit and any(map(float.__gt__, mags, self._limits))
            if sat:  # np.clip's min(max(tau, -limit), limit) without its wrapper
                np.minimum(np.maximum(tau, self._neg_limit, out=tau), self.limit, out=tau)
            rec.saturated = sat

    def native_support(self) -> str | None:
        return _support(self, EffortLimit, self.MATH, "effort limit")

    def native_spec(self) -> dict:
        return {"limit": np.asarray(self.limit, dtype=float)}
