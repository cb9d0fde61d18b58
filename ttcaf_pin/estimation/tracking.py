"""Online tracking of a moving surface: the identifier ``[identification] model = "track"``.

The contact law's *shape* is the belief ``F`` (N, of the penetration and its
rate); the surface's *position* along the believed normal is a state tracked
per control sample. With ``s(t)`` the penetration (m, from the believed plane)
at which the true surface begins, the contact is

    f_n = F(d - s, v - s'),

``d``, ``v`` the measured penetration and rate from the believed plane. The
controller then holds ``d_ref = s + F^-1(f_d)`` with the rate ``s'`` and the
acceleration ``s''`` fed forward, and its model feed-forward is ``F(d - s, v - s')``.

**Measurement.** An own momentum observer at ``K_O T = 0.5`` (the estimator's
default pole): its response to the contact torque is exactly
``r_k = a r_{k-1} + (1 - a) tau_avg``, ``a = 1 - K_O T``, ``tau_avg`` the mean
contact torque over the last period, so ``tau_avg = (r_k - a r_{k-1}) / (1 - a)``
is recovered without the observer's lag (noise is amplified by
``(1 + |a|) / (1 - a) = 3``). Its normal force ``f = c^T tau_avg`` (``c^T = n^T
(J J^T)^-1 J``) belongs to the middle of the period, where ``d`` and ``v`` are
the means of the two samples; ``z`` solves ``F(d - z, v - s') = f`` (Newton).

**Filter.** ``x = (s, s', s'')`` follows a constant-acceleration model; the
innovation ``z - (s - s' T / 2)`` corrects it with the gains of a continuous
observer whose three poles sit at ``-bandwidth``: ``(3 w, 3 w^2, w^3) T``. A
sine of angular frequency ``W`` is tracked with a relative error of about
``(W / w)^3``. Default ``w = 0.03 / T`` (30 rad/s at 1 kHz): a third of the
inner loop's default ``kappa = 0.1 / T``, below which the arm follows the
reference. Samples enter only in contact (``f`` above 5 % of the largest desired
force); out of contact the state holds with ``s' = s'' = 0``. *In contact* is decided on the
controller's force estimate along the normal (above ``0.05 f_max``), not on the raw torque
the matched source gives, whose noise on a real robot's signals crosses that threshold.
Trusted after ``4 / (w T)`` samples of contact.

**An unknown surface** (``estimate_normal``, set by ``[belief] shape = "unknown"``): the
normal is estimated online from the controller's force estimate and the contact point's
velocity (:class:`~ttcaf_pin.estimation.surface_normal.SurfaceNormalEstimator`), and the
measured force is the projection on that estimate, ``c^T = n_e^T (J J^T)^-1 J``: the true
normal force, without the friction and the tilt the believed normal would mix in. The
position ``s`` stays along the believed normal, the reference's direction. The velocity
the estimator is given is that of the surface point under the tool, ``v + (d' - s') n_b``
(``n_b`` the believed normal, ``d'`` the measured penetration rate from the believed
plane, ``s'`` the tracked surface rate): the tool's velocity ``v`` less its motion into
or out of the surface, which is no sliding. Without it the penetration rate (a soft
contact's ``f_d' / k``, the approach, the ramp) enters the motion constraint
``n . v = 0`` and the friction correction as a tilt: ``atan(delta' / |v_t|)``, tens of
degrees where the stroke turns.
:attr:`force_normal` is the estimate (``None`` without it): the law's normal feed-forward
acts along it.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ..exceptions import ConfigurationError
from ..validate import positive
from .identification.base import ContactIdentifier, register_identifier
from .identification.native_form import BELIEFS, native_belief
from .identification.source import MatchedMomentumSource
from .surface_normal import SurfaceNormalEstimator

__all__ = ["SurfaceTracker"]


@register_identifier
class SurfaceTracker(ContactIdentifier):
    """The believed law with the surface position tracked online (module docstring).

    Args:
        bandwidth: ``w`` (rad/s) of the tracking filter; default ``0.03 / T``.
        **kw: The common settings of
            :class:`~ttcaf_pin.estimation.identification.base.ContactIdentifier` (``k_i``,
            ``time_constant``, ``feedforward``, ``law``, ``search_rate``; the fit's own
            ``forgetting``, ``prior_weight``, ``trust_*`` are not used).
    """

    name: ClassVar[str] = "track"
    #: The methods whose math the compiled tracker reproduces (``src/tracking.hpp``): a
    #: subclass overriding one of them runs in Python.
    COMPILED_METHODS: ClassVar[tuple[str, ...]] = (
        "reset", "update", "force", "slope", "inverse", "estimates", "recorder",
        "move_prior", "surface_rate", "surface_accel",
    )  # fmt: skip
    #: The estimated normal the force is measured along, or ``None`` (the believed one).
    force_normal: np.ndarray | None = None
    normal_estimator: SurfaceNormalEstimator | None = None

    def __init__(self, bandwidth: float | None = None, estimate_normal: bool = False, **kw):
        super().__init__(**kw)
        self.estimate_normal = bool(estimate_normal)
        if self.estimate_normal:  # the estimate's components, logged
            self.LOG_FIELDS = (*type(self).LOG_FIELDS, "normal_x", "normal_y", "normal_z")
        self.bandwidth_given = None if bandwidth is None else positive(
            "identification", "bandwidth", bandwidth
        )  # fmt: skip
        self.bandwidth = math.nan

    def params(self) -> dict:
        out = super().params()
        out["bandwidth"] = self.bandwidth if math.isfinite(self.bandwidth) else None
        if self.estimate_normal:
            out["estimate_normal"] = True
        return out

    def reset(self, robot, plane, belief, dt, hints) -> None:
        self.robot, self.plane, self.belief, self.dt = robot, plane, belief, float(dt)
        f_max = hints.f_max if hints is not None and hints.f_max > 0 else 1.0
        self.fs = float(f_max)
        self.threshold = 0.05 * self.fs
        w = self.bandwidth_given if self.bandwidth_given is not None else 0.03 / self.dt
        self.bandwidth = float(w)
        wt = w * self.dt
        self._l = (3.0 * wt, 3.0 * w * wt, w * w * wt)
        self._src = MatchedMomentumSource(0.5 / self.dt)
        self._src.reset(robot.nv, 1, self.dt)
        self._a = self._src.a
        self._r_prev = np.zeros(robot.nv)
        self._tau = np.zeros(robot.nv)
        self._c = np.zeros(robot.nv)
        self._A = np.zeros((3, 3))
        self._vs = np.zeros(3)
        self.s = self.s_dot = self.s_dd = 0.0
        self._d_prev = self._v_prev = None
        self._held = 0
        self._trust_after = int(math.ceil(4.0 / wt))
        self.trusted, self.t_trusted = False, None
        self.contact = False
        self.lost_samples = 0
        self.d_meas = self.v_meas = 0.0
        self.y = 0.0
        self.z = math.nan
        self.search = 0.0
        self.k_op = belief.stiffness(belief.penetration_for(0.5 * self.fs))
        # the slope used below contact (a Hunt-Crossley law has none at 0)
        self._k_floor = belief.stiffness(belief.penetration_for(self.threshold))
        if self.estimate_normal:
            # what the penetration-rate correction may leave in the velocity: the
            # task's largest penetration rate (the reference's)
            v_err = hints.delta_dot_max if hints is not None else 0.0
            self.normal_estimator = SurfaceNormalEstimator(
                plane.normal, self.dt, f_min=0.2 * self.fs, v_error=v_err
            )
            self.force_normal = self.normal_estimator.normal

    # ------------------------------------------------------------ what the controller feeds forward
    @property
    def surface_rate(self) -> float:
        """``s'`` (m/s): the rate of the surface's penetration offset (0 before trust)."""
        return self.s_dot if self.trusted else 0.0

    @property
    def surface_accel(self) -> float:
        """``s''`` (m/s^2) (0 before trust)."""
        return self.s_dd if self.trusted else 0.0

    def move_prior(self, shift: float) -> None:
        """A contact search moved the reference ``shift`` m in: start the offset there."""
        self.search = float(shift)
        if not self.trusted:
            self.s = self.search

    def update(self, t, terms, v, tau_prev, f_hat, f_measured) -> None:
        plane, dt = self.plane, self.dt
        n = plane.normal
        d = plane.penetration(terms.p)
        dv = plane.penetration_rate(terms.pdot)
        self.d_meas, self.v_meas = d, dv
        r = self._src.update(terms, v, tau_prev)
        a = self._a
        np.multiply(self._r_prev, -a, out=self._tau)
        self._tau += r
        self._tau /= 1.0 - a
        self._r_prev[:] = r
        J = terms.J
        A = self._A
        np.dot(J, J.T, out=A)
        A.flat[::4] += 1e-9
        est = self.normal_estimator
        if est is not None:  # the force along the estimated normal
            # the velocity of the surface point under the tool: the tool's, less its
            # motion along the guessed normal relative to the tracked surface (the
            # penetration rate dv - s', which is no sliding; module docstring)
            np.multiply(n, dv - self.s_dot, out=self._vs)
            self._vs += terms.pdot
            est.update(f_hat, self._vs)
            self.force_normal = n = est.normal
        np.dot(np.linalg.solve(A, n), J, out=self._c)
        f = float(self._c @ self._tau)
        self.y = f
        d_mid = d if self._d_prev is None else 0.5 * (d + self._d_prev)
        v_mid = dv if self._v_prev is None else 0.5 * (dv + self._v_prev)
        self._d_prev, self._v_prev = d, dv
        # predict
        s, sd, sdd = self.s, self.s_dot, self.s_dd
        s += dt * sd + 0.5 * dt * dt * sdd
        sd += dt * sdd
        # in contact: on the controller's estimate, not on ``f``, the observer inverted
        # to the raw torque, whose noise on realistic signals crosses the threshold
        # (each such sample would zero s' and s'')
        f_c = -float(f_hat @ n) if f_hat is not None else f
        contact = (f_c if math.isfinite(f_c) else f) > self.threshold
        self.contact = contact
        if not contact:
            self._held = 0
            self.lost_samples += 1
            self.s, self.s_dot, self.s_dd = self.s, 0.0, 0.0
            return
        self._held += 1
        self.lost_samples = 0
        # the offset that explains f at the middle of the period (Newton on the belief)
        b = self.belief
        z = s - 0.5 * dt * sd
        for _ in range(4):
            pen = d_mid - z
            k = b.stiffness(max(pen, 0.0))
            if not k > 0.0:
                break
            step = (b.normal_force(pen, v_mid - sd) - f) / k
            z += step
            if abs(step) < 1e-12:
                break
        self.z = z
        e = z - (s - 0.5 * dt * sd)
        l1, l2, l3 = self._l
        self.s, self.s_dot, self.s_dd = s + l1 * e, sd + l2 * e, sdd + l3 * e
        if not self.trusted and self._held >= self._trust_after:
            self.trusted, self.t_trusted = True, float(t)

    def force(self, d, v=0.0):
        return self.belief.normal_force(d - self.s, v - self.surface_rate)

    def slope(self, d):
        return max(self.belief.stiffness(max(d - self.s, 0.0)), self._k_floor)

    def estimates(self) -> dict:
        out = {
            "stiffness": self.k_op,
            "surface_offset": self.s,
            "exponent": math.nan,
            "damping": math.nan,
            "residual": math.nan,
            "trusted": bool(self.trusted),
        }
        if self.estimate_normal:
            n = self.plane.normal if self.force_normal is None else self.force_normal
            out.update(normal_x=n[0], normal_y=n[1], normal_z=n[2])
        return out

    # ------------------------------------------------------------ compiled form
    def native_support(self) -> str | None:
        """``None`` when the compiled loop computes this tracker (``src/tracking.hpp``, after
        :meth:`reset`), else why not: a subclass overriding :data:`COMPILED_METHODS`, a
        normal estimator of its own, a believed law other than the built-in ones."""
        label = f"identifier {self.name!r} ({type(self).__name__})"
        cls = type(self)
        bad = [m for m in self.COMPILED_METHODS
               if getattr(cls, m) is not getattr(SurfaceTracker, m)]  # fmt: skip
        if bad:
            return f"{label} overrides {', '.join(bad)}"
        est = self.normal_estimator
        if self.estimate_normal and type(est) is not SurfaceNormalEstimator:
            return f"{label} with the normal estimator {type(est).__name__}"
        belief = getattr(self, "belief", None)
        if type(belief) not in BELIEFS or not belief.k > 0.0:
            return f"{label} with the believed contact law {type(belief).__name__}"
        return None

    def native_spec(self) -> dict:
        """Settings and carried state for the compiled loop (after :meth:`reset`)."""
        why = self.native_support()
        if why is not None:
            raise ConfigurationError(f"the compiled loop does not cover {why}")
        l1, l2, l3 = self._l
        out = {
            "tracker": True,
            "gain": float(self._src.gain),
            "dt": self.dt,
            "time_constant": float(self.time_constant),
            "fs": self.fs,
            "threshold": self.threshold,
            "l1": l1,
            "l2": l2,
            "l3": l3,
            "k_op": float(self.k_op),
            "k_floor": float(self._k_floor),
            "plane_d": float(self.plane.native_spec()["plane_d"]),
            "normal": np.asarray(self.plane.normal, dtype=float),
            "trust_after": int(self._trust_after),
            "record_every": int(self.RECORD_EVERY),
            **native_belief(self.belief),
            "estimate_normal": self.estimate_normal,
            "r_prev": np.array(self._r_prev, dtype=float),
            "s": float(self.s),
            "s_dot": float(self.s_dot),
            "s_dd": float(self.s_dd),
            "d_prev": self._d_prev,
            "v_prev": self._v_prev,
            "held": int(self._held),
            "lost_samples": int(self.lost_samples),
            "trusted": bool(self.trusted),
            "t_trusted": self.t_trusted,
            "contact": bool(self.contact),
            "d_meas": float(self.d_meas),
            "v_meas": float(self.v_meas),
            "y": float(self.y),
            "z": float(self.z),
            "search": float(self.search),
            **self._src.native_state(),
        }
        if self.estimate_normal:
            out["normal_estimator"] = self.normal_estimator.native_state()
        return out

    def native_prior_grid(self) -> dict:
        """No prior's grid (the tracker moves its offset, not a fit: :meth:`move_prior`)."""
        return {"grid_d": np.zeros(0), "grid_v": np.zeros(0), "grid_y": np.zeros(0)}

    def native_write_back(self, state: dict) -> None:
        """Leave the tracker as the Python loop would (the compiled loop's state)."""
        s = state
        self._src.native_write_back({**self._src.native_state(), **s})
        self._r_prev[:], self._tau[:], self._c[:] = s["r_prev"], s["tau"], s["c"]
        self.s, self.s_dot, self.s_dd = float(s["s"]), float(s["s_dot"]), float(s["s_dd"])
        self._d_prev, self._v_prev = s["d_prev"], s["v_prev"]
        self._held, self.lost_samples = int(s["held"]), int(s["lost_samples"])
        self.trusted, self.t_trusted = bool(s["trusted"]), s["t_trusted"]
        self.contact = bool(s["contact"])
        self.d_meas, self.v_meas = float(s["d_meas"]), float(s["v_meas"])
        self.y, self.z, self.search = float(s["y"]), float(s["z"]), float(s["search"])
        if self.estimate_normal:
            self.normal_estimator.native_write_back(s)
            self.force_normal = self.normal_estimator.normal
