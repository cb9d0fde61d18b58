"""The paper's adaptive fuzzy force estimator, :class:`FuzzyEstimator` (registry ``"fuzzy"``).

Needs the contact plane (its inputs are the penetration and its rate) and the
controller's ``r``; exact ``M``, ``h``, ``J`` are what its Lyapunov argument
assumes, but it uses only ``J`` (docs/theory.md). Its fuzzy system is
:mod:`ttcaf_pin.estimation.fuzzy_system`, its rule table
:mod:`ttcaf_pin.estimation.fuzzy_rules`.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ..exceptions import ConfigurationError
from ..validate import positive
from .base import ForceEstimator, register_estimator
from .fuzzy_rules import PAPER_FORCE_LABELS, PAPER_RATE_LABELS, PAPER_RULES, label_values_evenly
from .fuzzy_system import FuzzyInput, FuzzySystem, paper_fuzzy_system

__all__ = [
    "FuzzyEstimator",
    "PAPER_GAIN_RATIO",
    "DEFAULT_ADAPTATION",
    "DEFAULT_BOUND_RATIO",
]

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
    of :func:`~ttcaf_pin.estimation.fuzzy_system.paper_fuzzy_system`, ``f_hat = B zeta(x)^T phi``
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
        system: The normal component's :class:`~ttcaf_pin.estimation.fuzzy_system.FuzzySystem`.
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
            self._b = self._Bt[0]  # B's one column, and as floats
            self._b_f = tuple(float(x) for x in self._b)
        self.projection = self.bounds
        if self.projection is None:
            self.projection = self._derive_bounds(hints, dmax)
        if self.projection is not None:
            resolved["bounds"] = list(self.projection)
            lo, hi = self.projection
            big = max(abs(lo), abs(hi))
            self._lo = np.array([lo] + [-big] * (m - 1)).reshape(m, 1)
            self._hi = np.array([hi] + [big] * (m - 1)).reshape(m, 1)
            self._lo_f, self._hi_f = float(lo), float(hi)  # the normal component's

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
            f_hat = self.f_hat
            b0, b1, b2 = self._b_f  # f_hat = B fn, on plain floats (3 numbers)
            f_hat[0], f_hat[1], f_hat[2] = b0 * fn, b1 * fn, b2 * fn
            s = self._step * float(self._b @ (terms.J @ r))
            Phi += np.multiply.outer(a * s, b)
            if self.projection is not None:  # np.clip without its wrapper (one component)
                np.minimum(np.maximum(Phi, self._lo_f, out=Phi), self._hi_f, out=Phi)
            return f_hat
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
        if self.projection is not None:  # np.clip without its wrapper
            np.minimum(np.maximum(self.phi, self._lo, out=self.phi), self._hi, out=self.phi)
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
