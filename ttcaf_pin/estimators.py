"""Contact force estimators, interchangeable behind one interface.

Every estimator returns ``f_hat`` (3,), world axes: the estimate of the force
**the robot applies to the environment** (convention (1') of docs/theory.md,
``M a + h = tau - J^T f``), once per control sample. Built-ins, by registry
name (:data:`ESTIMATORS`):

- ``"fuzzy"``: :class:`FuzzyEstimator`, the paper's adaptive fuzzy estimator
  (docs/theory.md). Needs the contact plane (its inputs are the penetration and its
  rate) and the controller's ``r``; exact ``M``, ``h``, ``J`` are what its
  Lyapunov argument assumes, but it uses only ``J``.
- ``"momentum"``: :class:`MomentumObserver`, the generalised momentum observer
  (docs/theory.md). Needs the model (``M``, ``h``, ``Mdot``, ``J``) and the applied
  torque; not the plane, not ``r``.
- ``"sensor"``: :class:`SensorEstimator`, a (noisy, biased, low-passed) force
  sensor: needs the measured force.
- ``"none"``: :class:`NoEstimator`, always zero.

A user estimator subclasses :class:`ForceEstimator`, sets ``name``,
implements :meth:`~ForceEstimator.update` (and extends
:meth:`~ForceEstimator.reset`) and registers with :func:`register_estimator`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from .contact import Plane
from .exceptions import ConfigurationError
from .fuzzy import (
    PAPER_FORCE_LABELS,
    PAPER_RATE_LABELS,
    PAPER_RULES,
    FuzzyInput,
    FuzzySystem,
    label_values_evenly,
    paper_fuzzy_system,
)
from .registry import Registry
from .robot import Robot, RobotTerms
from .validate import nonnegative, positive, vector3

__all__ = [
    "TaskHints",
    "ForceEstimator",
    "FuzzyEstimator",
    "MomentumObserver",
    "SensorEstimator",
    "NoEstimator",
    "ESTIMATORS",
    "register_estimator",
    "make_estimator",
    "available_estimators",
]


@dataclass
class TaskHints:
    """What the task tells an estimator about expected magnitudes.

    Attributes:
        f_max: Largest desired normal force (N).
        delta_max: Largest reference penetration (m).
        delta_dot_max: Largest ``|reference penetration rate|`` (m/s).
        speed_max: Largest tangential speed of the reference path (m/s);
            0 when unknown (used only by a tangential fuzzy estimate).
        stiffness: Believed contact stiffness ``d f_n / d delta`` at ``delta_max`` (N/m).
        damping: Believed contact damping ``d f_n / d delta_dot`` there (N s/m).
        contact_inertia: Operational-space inertia of the arm along the normal at the
            start, ``Lambda_c = 1 / (n^T J M^-1 J^T n)`` (kg).
        loop_rate: Rate at which the inner law damps a contact-space speed error
            along the normal, ``kappa_c = Lambda_c n^T J M^-1 K M^-1 J^T n`` (1/s;
            ``kappa`` for ``K = kappa M``).
        lam: The inner law's ``Lambda`` along the normal (1/s).

    The last five are 0 when unknown; a controller fills them in at reset.
    """

    f_max: float
    delta_max: float
    delta_dot_max: float
    speed_max: float = 0.0
    stiffness: float = 0.0
    damping: float = 0.0
    contact_inertia: float = 0.0
    loop_rate: float = 0.0
    lam: float = 0.0

    def __post_init__(self):
        for name in (
            "f_max",
            "delta_max",
            "delta_dot_max",
            "speed_max",
            "stiffness",
            "damping",
            "contact_inertia",
            "loop_rate",
            "lam",
        ):
            setattr(self, name, nonnegative("TaskHints", name, getattr(self, name)))


class ForceEstimator(ABC):
    """Base of every force estimator.

    Life cycle: :meth:`reset` once before a run, then :meth:`update` once
    per control sample. ``f_hat`` holds the last estimate (3,), N, world.
    """

    #: Registry name.
    name: ClassVar[str] = ""
    #: True when :meth:`update` needs ``f_measured`` (a force sensor).
    needs_measurement: ClassVar[bool] = False

    def __init__(self):
        self.f_hat = np.zeros(3)
        self.robot: Robot | None = None
        self.plane: Plane | None = None
        self.dt: float = 0.0
        self.hints: TaskHints | None = None

    def reset(
        self,
        robot: Robot,
        plane: Plane,
        dt: float,
        q: ArrayLike,
        v: ArrayLike,
        hints: TaskHints | None = None,
    ) -> None:
        """Prepare for a run; called once before the first sample.

        Args:
            robot: The arm (model the estimator may use).
            plane: The contact surface (believed geometry).
            dt: Control period (s), > 0.
            q: Initial configuration (Pinocchio ``q``).
            v: Initial velocity (nv).
            hints: Expected magnitudes of the task (optional).
        """
        self.robot = robot
        self.plane = plane
        self.dt = positive(type(self).__name__, "dt", dt)
        self.hints = hints
        self.f_hat = np.zeros(3)

    @abstractmethod
    def update(
        self,
        t: float,
        terms: RobotTerms,
        v: np.ndarray,
        r: np.ndarray,
        tau_prev: np.ndarray,
        f_measured: np.ndarray | None,
    ) -> np.ndarray:
        """Estimate the contact force at this sample, then advance the internal state by ``dt``.

        Args:
            t: Sample time (s).
            terms: Robot terms at the measured state (``robot.compute(q, v)``
                already called: ``M``, ``h``, ``Mdot``, ``J``, ``p``, ``pdot`` valid).
            v: Measured joint velocity (nv).
            r: ``e_dot + Lambda e`` of the controller (nv).
            tau_prev: Torque applied over the previous period (nv); zeros at
                the first sample.
            f_measured: Measured contact force (3,) or ``None``.

        Returns:
            ``f_hat`` (3,), N, world axes (an internal buffer: copy it to keep it).
        """

    def params(self) -> dict:
        """Constructor arguments (``make_estimator(e.name, **e.params())`` rebuilds it)."""
        return {}

    def get_state(self) -> np.ndarray:
        """The internal state carried from one sample to the next, as a flat copy.

        Together with :meth:`set_state` this lets a caller evaluate the sampled
        loop's one-period map (``ttcaf_pin.check`` linearises it by finite
        differences). Stateless estimators return an empty array; a user
        estimator with memory should override both.
        """
        return np.zeros(0)

    def set_state(self, x) -> None:
        """Restore a state returned by :meth:`get_state` (after :meth:`reset`)."""
        if np.asarray(x).size:
            raise ConfigurationError(
                f"{type(self).__name__} keeps no state between samples; got {np.asarray(x).size} "
                "values (override get_state and set_state in an estimator with memory)"
            )

    def tuned(self) -> dict:
        """The values actually used after :meth:`reset`, with the quantities they
        were derived from (what ``metrics.json`` reports as ``tuning``)."""
        return {}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.params().items())
        return f"{type(self).__name__}({args})"


# ------------------------------------------------------------------- registry
#: Force estimators by registry name (a :class:`~ttcaf_pin.registry.Registry`).
ESTIMATORS: Registry[ForceEstimator] = Registry("estimator", ForceEstimator)

_E = TypeVar("_E", bound=type)


def register_estimator(cls: _E | None = None, *, replace: bool = False) -> Any:
    """Class decorator: add a :class:`ForceEstimator` subclass to :data:`ESTIMATORS`.

    ``@register_estimator`` or ``@register_estimator(replace=True)`` (to
    replace a name registered by another class on purpose).

    Raises:
        ConfigurationError: Not a concrete subclass, no ``name``, or the name is
            taken by another class and ``replace`` is False.
    """
    return ESTIMATORS.register(cls, replace=replace)


def make_estimator(name: str, **params: Any) -> ForceEstimator:
    """Build a registered estimator by name, e.g. ``make_estimator("momentum", gain=50.0)``.

    Raises:
        UnknownName: Unknown ``name`` (lists the registered ones).
        ConfigurationError: Unknown parameter (lists the valid ones) or invalid value.
    """
    return ESTIMATORS.build(name, **params)


def available_estimators() -> list[str]:
    """Registered estimator names."""
    return list(ESTIMATORS)


# ---------------------------------------------------------------------- fuzzy
#: The paper's adaptation gain over its environment stiffness (1000 / 86.9 N/m).
PAPER_GAIN_RATIO = 1000.0 / 86.9
#: Default dimensionless adaptation rate of :class:`FuzzyEstimator` (see its ``adaptation``).
DEFAULT_ADAPTATION = 0.25
#: Default projection of the fuzzy consequents, in believed forces (see FuzzyEstimator).
DEFAULT_BOUND_RATIO = 2.0


@register_estimator
class FuzzyEstimator(ForceEstimator):
    """The paper's adaptive fuzzy force estimator (TTCAF, docs/theory.md).

    Normal component: inputs ``x = (delta, delta_dot)`` (penetration and its
    rate, from ``terms.p``, ``terms.pdot`` and the plane), the 5 x 5 layout
    of :func:`~ttcaf_pin.fuzzy.paper_fuzzy_system`, ``f_hat = B zeta(x)^T phi``
    with ``B = -n``. With ``tangential=True`` two more components along the
    plane's tangents ``t1``, ``t2`` (columns of ``B``), each with inputs
    ``(delta, v_t . t_k)`` (the signed sliding speed along that tangent).

    Adaptation (convention (1'); the paper's law with its sign flipped):

        phi_dot = + gain * zeta(x) * (B^T J r)          (gain = K_phi^-1)

    discretised by forward Euler at the control period ``dt``: at sample
    ``k`` the estimate uses the current parameters, ``f_hat_k = B zeta(x_k)^T phi_k``,
    then ``phi_{k+1} = phi_k + dt * gain * zeta(x_k) * (B^T J_k r_k)``
    (projected onto ``bounds`` when given).

    Layout: when ``delta_max`` / ``v_max`` are not given they come from the
    task hints at :meth:`reset`: ``delta_max = delta_range * hints.delta_max``
    (``delta_range = 2``: the reference penetration spans the lower half of the
    sets) and ``v_max = max(rate_range * hints.delta_dot_max, lam * delta_max)``
    (``rate_range = 1.5``; the floor, the rate at which the inner law closes a
    penetration error of the whole range, ``lam = hints.lam`` or 1/s when
    unknown, keeps a usable rate range for a constant desired force, where the
    reference rate is 0). A zero ``hints.delta_max`` (no force asked) falls
    back to ``delta_max = 1 mm``. For the paper preset that gives 11.5 mm and
    21.7 mm/s. The tangential speed range is ``vt_max`` or
    ``max(1.5 * hints.speed_max, 0.1 m/s)``.

    Adaptation gain, when ``gain`` is not given (``docs/tuning.md``): the
    adaptation raises ``f_hat`` by ``gain |zeta|^2`` per metre of contact-space
    error, and the inner law turns a force error into such an error through
    the arm's inertia along the normal ``Lambda_c`` and its damping rate
    ``kappa_c``; the loop this closes is sampled, so its rate
    ``gain |zeta|^2 / (Lambda_c kappa_c)`` must stay a fraction of the sampling
    rate ``1 / T``. Hence

        gain = adaptation * kappa_c * Lambda_c / (z_max * T)

    with ``z_max`` the largest ``|zeta(x)|^2`` of the layout (at a rule centre)
    and the dimensionless ``adaptation`` (default 0.25; the loop goes unstable
    near 1.5, ``ttcaf_pin.check`` measures it). ``Lambda_c``, ``kappa_c`` come
    from the hints a controller fills in at reset; without them (an estimator
    used on its own) the gain is ``gain_ratio`` times the believed secant
    stiffness ``hints.f_max / hints.delta_max``.

    What it needs: the plane geometry (its inputs), ``J`` and the
    controller's ``r``; the adaptation only converges where the controller
    attributes its tracking error to the contact force (it absorbs any other
    unmodelled torque seen through ``J``).

    Args:
        gain: Adaptation gain ``K_phi^-1`` (> 0), N/m (consequents in N grow at
            ``gain`` times the contact-space speed ``B^T J r`` in m/s); 1000 in the
            paper. Default ``None``: derived (see above).
        adaptation: Dimensionless adaptation rate of the rule above (> 0).
        gain_ratio: When given, ``gain = gain_ratio * hints.f_max / hints.delta_max``
            (dimensionless; the paper's ratio is ``1000 / 86.9``), the rule of
            earlier versions. Default ``None``.
        delta_range: ``delta_max`` over the deepest reference penetration (> 0).
        rate_range: ``v_max`` over the largest reference penetration rate (> 0).
        delta_max: Upper end of the penetration sets (m); default from hints.
        v_max: Half range of the penetration-rate sets (m/s); default from hints.
        width_delta: ``sigma / spacing`` of the penetration sets.
        width_v: ``sigma / spacing`` of the rate sets.
        init: ``"zeros"`` (``f_hat(0) = 0``, the paper's run) or ``"table"``
            (normal consequents from the paper's Table 1 with labels VS = 0 ...
            VL = ``hints.f_max`` evenly; tangential ones start at 0).
        bounds: ``(phi_min, phi_max)`` (N) to project the normal consequents
            onto after each update; tangential ones are projected onto
            ``+-max(|phi_min|, |phi_max|)``. ``None`` (default): derived from
            ``bound_ratio`` (below).
        bound_ratio: When ``bounds`` is not given, the consequents are projected onto
            ``+-bound_ratio * F`` with ``F`` the believed force at the layout's deepest
            penetration and the task's fastest rate, ``hints.f_max + hints.stiffness
            (delta_max - hints.delta_max)`` (``hints.f_max delta_max / hints.delta_max`` when
            the stiffness is unknown) ``+ hints.damping rate_range hints.delta_dot_max``
            (N): a rule's consequent is the force at its centre,
            so an honest one is never near the bound, while the start's tracking
            transient (which the adaptation cannot tell from a force error) cannot wind
            the consequents up to forces the task never asks. ``math.inf`` (TOML ``inf``)
            or ``None``: no projection (the paper's law). Default 2.
        tangential: Also estimate the friction components.
        vt_max: Half range of the sliding-speed sets (m/s); default from hints.
        contact_gate: When true, ``f_hat = 0`` and no adaptation while
            ``delta <= 0`` (out of contact the force is known to be 0). Off by
            default: the paper's estimator is ungated.

    Attributes (after :meth:`reset`):
        phi: Consequents, (m, N) with ``m = 1`` (normal) or 3 (normal, t1, t2)
            and ``N = 25`` rules; ``phi[0]`` is the normal component's, in N.
        system: The normal component's :class:`~ttcaf_pin.fuzzy.FuzzySystem`.
        tangential_system: The tangential components' system (or ``None``).
        B: (3 x m) map from components to world axes (``-n``, ``t1``, ``t2``).
    """

    name: ClassVar[str] = "fuzzy"

    def __init__(
        self,
        gain: float | None = None,
        adaptation: float = DEFAULT_ADAPTATION,
        gain_ratio: float | None = None,
        delta_range: float = 2.0,
        rate_range: float = 1.5,
        delta_max: float | None = None,
        v_max: float | None = None,
        width_delta: float = 0.6,
        width_v: float = 0.7,
        init: str = "zeros",
        bounds: tuple[float, float] | None = None,
        bound_ratio: float | None = DEFAULT_BOUND_RATIO,
        tangential: bool = False,
        vt_max: float | None = None,
        contact_gate: bool = False,
    ):
        super().__init__()
        own = "fuzzy estimator"
        self.gain = None if gain is None else positive(own, "gain", gain)
        self.adaptation = positive(own, "adaptation", adaptation)
        self.gain_ratio = None if gain_ratio is None else positive(own, "gain_ratio", gain_ratio)
        self.delta_range = positive(own, "delta_range", delta_range)
        self.rate_range = positive(own, "rate_range", rate_range)
        self.delta_max = None if delta_max is None else positive(own, "delta_max", delta_max)
        self.v_max = None if v_max is None else positive(own, "v_max", v_max)
        self.width_delta = positive(own, "width_delta", width_delta)
        self.width_v = positive(own, "width_v", width_v)
        if init not in ("zeros", "table"):
            raise ConfigurationError(f"{own}: init must be 'zeros' or 'table', got {init!r}")
        self.init = init
        if bounds is not None:
            try:
                lo, hi = (float(b) for b in bounds)
            except (TypeError, ValueError):
                raise ConfigurationError(
                    f"{own}: bounds must be (phi_min, phi_max) or None, got {bounds!r}"
                ) from None
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ConfigurationError(
                    f"{own}: bounds must be finite with phi_min < phi_max, got {bounds!r}"
                )
            bounds = (lo, hi)
        self.bounds = bounds
        if bound_ratio is not None and bound_ratio != math.inf:
            bound_ratio = positive(own, "bound_ratio", bound_ratio)
        self.bound_ratio = None if bound_ratio in (None, math.inf) else bound_ratio
        self.projection: tuple[float, float] | None = bounds  # resolved at reset
        if not isinstance(tangential, bool):
            raise ConfigurationError(f"{own}: tangential must be true or false, got {tangential!r}")
        self.tangential = tangential
        self.vt_max = None if vt_max is None else positive(own, "vt_max", vt_max)
        if not isinstance(contact_gate, bool):
            raise ConfigurationError(
                f"{own}: contact_gate must be true or false, got {contact_gate!r}"
            )
        self.contact_gate = contact_gate
        self.system: FuzzySystem | None = None
        self.tangential_system: FuzzySystem | None = None
        self.phi = np.zeros((0, 0))
        self._resolved: dict = {}

    def reset(self, robot, plane, dt, q, v, hints=None) -> None:
        super().reset(robot, plane, dt, q, v, hints)
        own = "fuzzy estimator"
        if self.delta_max is not None:
            dmax = self.delta_max
        elif hints is not None:
            dmax = self.delta_range * hints.delta_max if hints.delta_max > 0.0 else 1e-3
        else:
            raise ConfigurationError(
                f"{own}: give delta_max and v_max, or task hints to derive them from"
            )
        if self.v_max is not None:
            vmax = self.v_max
        elif hints is not None:
            lam = hints.lam if hints.lam > 0.0 else 1.0  # 1/s
            vmax = max(self.rate_range * hints.delta_dot_max, lam * dmax)
        else:
            raise ConfigurationError(
                f"{own}: give v_max (and delta_max), or task hints to derive them from"
            )
        self.system = paper_fuzzy_system(dmax, vmax, self.width_delta, self.width_v)
        N = self.system.n_rules
        m = 3 if self.tangential else 1
        self.phi = np.zeros((m, N))
        if self.init == "table":
            f_max = hints.f_max if hints is not None else 0.0
            if not f_max > 0.0:
                raise ConfigurationError(
                    f"{own}: init='table' needs task hints with f_max > 0 (got "
                    f"{None if hints is None else hints.f_max!r})"
                )
            self.phi[0] = self.system.consequents_from_table(
                PAPER_RULES, label_values_evenly(PAPER_FORCE_LABELS, 0.0, f_max)
            )
        resolved = {"delta_max": dmax, "v_max": vmax}
        if self.tangential:
            if self.vt_max is not None:
                vt = self.vt_max
            else:
                vt = max(1.5 * hints.speed_max, 0.1) if hints is not None else 0.1
            self.tangential_system = FuzzySystem(
                [
                    self.system.inputs[0],
                    FuzzyInput.evenly("v_t", -vt, vt, PAPER_RATE_LABELS, self.width_v),
                ]
            )
            resolved["vt_max"] = vt
            B = np.column_stack([-plane.normal, plane.tangents])
        else:
            self.tangential_system = None
            B = -plane.normal.reshape(3, 1)
        self._resolved = resolved
        self.B = np.ascontiguousarray(B)
        self._Bt = np.ascontiguousarray(B.T)
        self._zeta = np.zeros((m, N))
        self._comp = np.zeros(m)
        self._Jr = np.zeros(3)
        self._s = np.zeros(m)
        self._x = np.zeros(2)
        gain, self._tuning = self._derive_gain(hints)
        resolved["gain"] = gain
        self._step = self.dt * gain
        sys_ = self.system
        self._factored = not self.tangential and sys_.full_2d_grid and self.phi.flags.c_contiguous
        if self._factored:  # phi[0] seen as the (n_delta x n_delta_dot) rule grid
            self._Phi = self.phi[0].reshape(len(sys_.inputs[0].centers), -1)
        self.projection = self.bounds
        if self.projection is None:
            self.projection = self._derive_bounds(hints, dmax)
        if self.projection is not None:
            resolved["bounds"] = list(self.projection)
            lo, hi = self.projection
            big = max(abs(lo), abs(hi))
            self._lo = np.array([lo] + [-big] * (m - 1)).reshape(m, 1)
            self._hi = np.array([hi] + [big] * (m - 1)).reshape(m, 1)

    def _derive_bounds(self, hints, dmax) -> tuple[float, float] | None:
        """``+-bound_ratio * F`` (N, see the class doc), or ``None`` (no projection)."""
        if self.bound_ratio is None or hints is None or not hints.f_max > 0.0:
            return None
        if hints.stiffness > 0.0 and hints.delta_max > 0.0:
            F = hints.f_max + hints.stiffness * max(dmax - hints.delta_max, 0.0)
        elif hints.delta_max > 0.0:
            F = hints.f_max * max(dmax / hints.delta_max, 1.0)
        else:
            F = hints.f_max
        F += hints.damping * self.rate_range * hints.delta_dot_max
        if not (math.isfinite(F) and F > 0.0):
            return None
        return (-self.bound_ratio * F, self.bound_ratio * F)

    def _derive_gain(self, hints) -> tuple[float, dict]:
        """The adaptation gain (N/m) and how it was obtained (see the class doc)."""
        own = "fuzzy estimator"
        if self.gain is not None:
            return self.gain, {"gain_rule": "given"}
        if hints is None:
            raise ConfigurationError(f"{own}: give gain, or task hints to derive it from")
        sys_ = self.system
        mid = [inp.centers[len(inp.centers) // 2] for inp in sys_.inputs]
        z_max = float(np.sum(sys_.basis(np.array(mid)) ** 2))
        if (
            self.gain_ratio is None
            and hints.contact_inertia > 0.0
            and math.isfinite(hints.contact_inertia)
            and hints.loop_rate > 0.0
        ):
            gain = self.adaptation * hints.loop_rate * hints.contact_inertia / (z_max * self.dt)
            return gain, {
                "gain_rule": "adaptation * kappa_c * Lambda_c / (z_max * T)",
                "adaptation": self.adaptation,
                "loop_rate_kappa_c": hints.loop_rate,
                "contact_inertia_kg": hints.contact_inertia,
                "z_max": z_max,
                "period_s": self.dt,
            }
        if not (hints.f_max > 0 and hints.delta_max > 0):
            raise ConfigurationError(
                f"{own}: give gain, or task hints with f_max > 0 and delta_max > 0 to "
                "derive it from the believed stiffness"
            )
        ratio = PAPER_GAIN_RATIO if self.gain_ratio is None else self.gain_ratio
        return ratio * hints.f_max / hints.delta_max, {
            "gain_rule": "gain_ratio * f_max / delta_max",
            "gain_ratio": ratio,
            "believed_secant_stiffness": hints.f_max / hints.delta_max,
        }

    def tuned(self) -> dict:
        out = dict(getattr(self, "_tuning", {}))
        out.update(self._resolved)
        return out

    def update(self, t, terms, v, r, tau_prev, f_measured):
        plane = self.plane
        delta = plane.penetration(terms.p)
        if self.contact_gate and delta <= 0.0:
            self.f_hat[:] = 0.0
            return self.f_hat
        if self._factored:
            # Two inputs on a full grid: zeta = outer(a, b), so zeta^T phi = a^T Phi b
            # and the update adds outer(a, b): same numbers, a third of the calls.
            a, b = self.system.memberships((delta, plane.penetration_rate(terms.pdot)))
            Phi = self._Phi
            fn = float(a @ (Phi @ b))
            np.multiply(self._Bt[0], fn, out=self.f_hat)
            s = self._step * float(self._Bt[0] @ (terms.J @ r))
            Phi += np.multiply.outer(a * s, b)
            if self.projection is not None:
                np.clip(self.phi, self._lo, self._hi, out=self.phi)
            return self.f_hat
        x = self._x
        x[0] = delta
        x[1] = plane.penetration_rate(terms.pdot)
        zeta = self._zeta
        self.system.basis(x, out=zeta[0])
        if self.tangential:
            tv = self._Bt[1:] @ terms.pdot  # signed sliding speeds along t1, t2
            x[1] = tv[0]
            self.tangential_system.basis(x, out=zeta[1])
            x[1] = tv[1]
            self.tangential_system.basis(x, out=zeta[2])
        np.dot(terms.J, r, out=self._Jr)
        if not self.tangential:  # one component: plain dot products
            z0, phi0 = zeta[0], self.phi[0]
            np.multiply(self.B[:, 0], float(z0 @ phi0), out=self.f_hat)
            # phi_{k+1} = phi_k + dt gain zeta_k (B^T J r)
            z0 *= self._step * float(self._Bt[0] @ self._Jr)
            phi0 += z0
        else:
            comp = self._comp
            np.einsum("ij,ij->i", zeta, self.phi, out=comp)  # zeta_k^T phi_k
            np.dot(self.B, comp, out=self.f_hat)
            np.dot(self._Bt, self._Jr, out=self._s)
            self._s *= self._step
            zeta *= self._s[:, None]
            self.phi += zeta
        if self.projection is not None:
            np.clip(self.phi, self._lo, self._hi, out=self.phi)
        return self.f_hat

    def get_state(self) -> np.ndarray:
        """The consequents ``phi``, flattened (N)."""
        return self.phi.ravel().copy()

    def set_state(self, x) -> None:
        self.phi[...] = np.asarray(x, dtype=float).reshape(self.phi.shape)

    def params(self) -> dict:
        out = {
            "gain": self.gain,
            "adaptation": self.adaptation,
            "gain_ratio": self.gain_ratio,
            "delta_range": self.delta_range,
            "rate_range": self.rate_range,
            "delta_max": self.delta_max,
            "v_max": self.v_max,
            "width_delta": self.width_delta,
            "width_v": self.width_v,
            "init": self.init,
            "bounds": None if self.bounds is None else list(self.bounds),
            "bound_ratio": self.bound_ratio,  # None: no projection
            "tangential": self.tangential,
            "vt_max": self.vt_max,
            "contact_gate": self.contact_gate,
        }
        # After reset, the ranges actually used (derived from hints) replace None.
        for k, val in self._resolved.items():
            if out.get(k) is None:
                out[k] = val
        return out


# ------------------------------------------------------------------- momentum
@register_estimator
class MomentumObserver(ForceEstimator):
    """Generalised momentum observer (De Luca et al.), discrete form (docs/theory.md).

    With ``p = M v`` and ``beta = g - C^T v = h - Mdot v`` (since ``h = C v + g``
    and ``Mdot = C + C^T``):

        p_hat_k = p_hat_{k-1} + T (tau_{k-1} - beta_{k-1} + r_{k-1})
        r_k     = K_O (M_k v_k - p_hat_k)          (estimates tau_ext = -J^T f)
        f_hat   = -(J J^T + damping I)^-1 J r_k    (damped pseudo-inverse of J^T)

    initialised from the first sample (``p_hat_0 = M_0 v_0``, ``r_0 = 0``).
    For a constant external torque on an arm at rest
    ``r_k = (1 - (1 - K_O T)^k) tau_ext`` exactly; stable for ``0 < K_O T < 2``
    (``K_O T = 1`` is a dead-beat one-sample estimate, ``K_O T < 1`` a
    first-order lag of time constant about ``1 / K_O``).

    What it needs: the exact model (``M``, ``h``, ``Mdot``, ``J``) and the
    torque actually applied; it sees every external and unmodelled torque
    (joint friction, model error) and attributes it to the contact point;
    only the part of ``tau_ext`` in the range of ``J^T`` is observable as a
    force (a contact moment is not modelled).

    Gain, when not given (``docs/tuning.md``): ``K_O = bandwidth / T`` with the
    dimensionless ``bandwidth = K_O T = 0.5`` (the observer's discrete pole at
    0.5: half-way between no update and the dead-beat estimate). Why so fast:
    the estimate's lag ``e`` (N) is not seen by the contact, whose own stiffness
    the feed-forward cancels, so it moves the contact point by
    ``e / (kappa lam Lambda_c)`` (the inner law's stiffness along the normal) and
    the force by ``k / (kappa lam Lambda_c)`` times ``e``: 20 times on a light
    4-DOF arm on a 3000 N/m table. The lag of a first-order observer on a force
    changing at ``fdot`` is ``fdot / K_O``, so ``K_O`` is set by the sampling, not
    by the task; the sampled loop's stability with the arm and the contact is
    then measured by ``ttcaf_pin.check`` before every run.

    Args:
        gain: Observer gain ``K_O`` (> 0), 1/s; default ``bandwidth / T``.
        bandwidth: ``K_O T`` when ``gain`` is not given (0 < bandwidth < 2).
        damping: ``lambda^2`` of the damped pseudo-inverse (>= 0), in units of
            ``J J^T`` (m^2 for revolute joints); small, it only regularises
            directions the arm cannot push in.
    """

    name: ClassVar[str] = "momentum"

    def __init__(self, gain: float | None = None, bandwidth: float = 0.5, damping: float = 1e-6):
        super().__init__()
        own = "momentum observer"
        self.gain_given = None if gain is None else positive(own, "gain", gain)
        self.gain = self.gain_given if gain is not None else math.nan
        self.bandwidth = positive(own, "bandwidth", bandwidth)
        if not self.bandwidth < 2.0:
            raise ConfigurationError(
                f"{own}: bandwidth = K_O T must be < 2 for a stable observer, got {bandwidth!r}"
            )
        self.damping = nonnegative(own, "damping", damping)
        self.residual = np.zeros(0)

    def reset(self, robot, plane, dt, q, v, hints=None) -> None:
        super().reset(robot, plane, dt, q, v, hints)
        if self.gain_given is None:
            self.gain = self.bandwidth / self.dt
        kt = self.gain * self.dt
        if not (0.0 < kt < 2.0):
            raise ConfigurationError(
                f"momentum observer: gain {self.gain:g} 1/s with dt = {self.dt:g} s gives "
                f"K_O T = {kt:g}; stability needs 0 < K_O T < 2, i.e. gain < {2.0 / self.dt:g} "
                f"1/s at this control period"
            )
        nv = robot.nv
        self.residual = np.zeros(nv)
        self._p_hat = np.zeros(nv)
        self._beta = np.zeros(nv)
        self._tmp = np.zeros(nv)
        self._Jr = np.zeros(3)
        self._A = np.zeros((3, 3))
        self._first = True

    def update(self, t, terms, v, r, tau_prev, f_measured):
        p_hat, res, beta, tmp = self._p_hat, self.residual, self._beta, self._tmp
        if self._first:
            np.dot(terms.M, v, out=p_hat)
            res[:] = 0.0
            self._first = False
        else:
            # p_hat_k = p_hat_{k-1} + T (tau_{k-1} - beta_{k-1} + r_{k-1})
            np.subtract(tau_prev, beta, out=tmp)
            tmp += res
            tmp *= self.dt
            p_hat += tmp
            # r_k = K_O (M_k v_k - p_hat_k)
            np.dot(terms.M, v, out=tmp)
            np.subtract(tmp, p_hat, out=res)
            res *= self.gain
        # beta_k = h_k - Mdot_k v_k, for the next step
        np.dot(terms.Mdot, v, out=tmp)
        np.subtract(terms.h, tmp, out=beta)
        # f_hat = -(J J^T + lambda^2 I)^-1 J r
        J = terms.J
        A = self._A
        np.dot(J, J.T, out=A)
        A.flat[::4] += self.damping
        np.dot(J, res, out=self._Jr)
        if self.damping > 0.0:
            self.f_hat[:] = np.linalg.solve(A, self._Jr)
        else:
            self.f_hat[:] = np.linalg.lstsq(A, self._Jr, rcond=None)[0]
        np.negative(self.f_hat, out=self.f_hat)
        return self.f_hat

    def get_state(self) -> np.ndarray:
        """``(p_hat_k, r_k, beta_k)`` (3 nv) after the last update."""
        return np.concatenate([self._p_hat, self.residual, self._beta])

    def set_state(self, x) -> None:
        x = np.asarray(x, dtype=float)
        nv = self.residual.size
        self._p_hat[:] = x[:nv]
        self.residual[:] = x[nv : 2 * nv]
        self._beta[:] = x[2 * nv :]
        self._first = False

    def params(self) -> dict:
        gain = self.gain if math.isfinite(self.gain) else None
        return {"gain": gain, "bandwidth": self.bandwidth, "damping": self.damping}

    def tuned(self) -> dict:
        if self.gain_given is not None:
            return {"gain": self.gain, "gain_rule": "given"}
        return {
            "gain": self.gain,
            "gain_rule": "bandwidth / T",
            "bandwidth": self.bandwidth,
            "period_s": self.dt,
        }


# --------------------------------------------------------------------- sensor
@register_estimator
class SensorEstimator(ForceEstimator):
    """A force sensor: ``f_hat = lowpass(f_measured + bias + noise)``.

    ``noise`` is seeded Gaussian, ``N(0, noise_std^2)`` per axis per sample
    (re-seeded at every :meth:`reset`, so runs are reproducible). The
    optional first-order low-pass of cut-off ``f_c`` is discretised exactly
    at the control period for an input held over each period and sampled at
    its end: ``y_k = a y_{k-1} + (1 - a) u_k``, ``a = exp(-2 pi f_c dt)`` (a
    step input gives exactly ``1 - exp(-2 pi f_c t_k)`` at the samples). The
    filter starts at the first sample's value (no start-up transient).

    Args:
        noise_std: Standard deviation of the noise (>= 0), N.
        bias: Constant offset (3,), N, world axes.
        cutoff_hz: Low-pass cut-off (> 0), Hz; ``None`` for no filter.
        seed: Seed of the noise.

    Raises (at :meth:`update`):
        ConfigurationError: No measurement given (``f_measured`` is ``None``).
    """

    name: ClassVar[str] = "sensor"
    needs_measurement: ClassVar[bool] = True

    def __init__(
        self,
        noise_std: float = 0.0,
        bias=(0.0, 0.0, 0.0),
        cutoff_hz: float | None = None,
        seed: int = 0,
    ):
        super().__init__()
        own = "sensor estimator"
        self.noise_std = nonnegative(own, "noise_std", noise_std)
        self.bias = vector3(own, "bias", bias)
        self.cutoff_hz = None if cutoff_hz is None else positive(own, "cutoff_hz", cutoff_hz)
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise ConfigurationError(f"{own}: seed must be an integer, got {seed!r}")
        self.seed = int(seed)
        self._rng = np.random.default_rng(self.seed)
        self._a = 0.0
        self._started = False
        self._u = np.zeros(3)

    def reset(self, robot, plane, dt, q, v, hints=None) -> None:
        super().reset(robot, plane, dt, q, v, hints)
        self._rng = np.random.default_rng(self.seed)
        self._a = (
            0.0 if self.cutoff_hz is None else math.exp(-2.0 * math.pi * self.cutoff_hz * self.dt)
        )
        self._started = False

    def update(self, t, terms, v, r, tau_prev, f_measured):
        if f_measured is None:
            raise ConfigurationError(
                "sensor estimator needs the measured contact force, but f_measured is None "
                "(the simulation passes it to estimators with needs_measurement = True)"
            )
        u = self._u
        np.add(f_measured, self.bias, out=u)
        if self.noise_std > 0.0:
            u += self._rng.normal(0.0, self.noise_std, 3)
        if not self._started or self._a == 0.0:
            self.f_hat[:] = u
            self._started = True
        else:
            a = self._a
            self.f_hat *= a
            self.f_hat += (1.0 - a) * u
        return self.f_hat

    def get_state(self) -> np.ndarray:
        """The filtered output ``f_hat`` (3) when a low-pass is on, else nothing."""
        return self.f_hat.copy() if self._a > 0.0 else np.zeros(0)

    def set_state(self, x) -> None:
        if self._a > 0.0:
            self.f_hat[:] = x
            self._started = True

    def params(self) -> dict:
        return {
            "noise_std": self.noise_std,
            "bias": self.bias.tolist(),
            "cutoff_hz": self.cutoff_hz,
            "seed": self.seed,
        }


# ----------------------------------------------------------------------- none
@register_estimator
class NoEstimator(ForceEstimator):
    """No force information: ``f_hat = 0`` always (the paper's Fig. 5 case)."""

    name: ClassVar[str] = "none"

    def update(self, t, terms, v, r, tau_prev, f_measured):
        self.f_hat[:] = 0.0
        return self.f_hat


# The momentum observer with online robot-model correction lives in its own
# module (it needs the regressors); importing it here registers it.
from . import model_correction as _model_correction  # noqa: E402,F401
