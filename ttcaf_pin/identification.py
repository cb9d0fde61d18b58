"""Online identification of the contact law, for force tracking in an unknown environment.

A TTCAF-style controller holds the force through its reference penetration
``delta_d = F^-1(f_d)``: it is only as good as the believed law ``F``. A
:class:`ContactIdentifier` fits the law online, per control sample and at a
bounded cost, from a force signal (its *source*) and the measured penetration
``d`` (m, measured from the **believed** plane, so that an unknown surface
offset is part of the law) and rate ``v = d'`` (m/s):

    f_n = F(d, v) = f_s theta^T phi(d / d_s, v / v_s)

with scaled units (``f_s`` the largest desired force, ``d_s`` the largest
believed penetration, ``v_s`` the largest believed penetration rate) so that
every column of ``phi`` is of order one. The bases (registry names):

* ``linear``: ``phi = [1, d, v]``, an affine spring-damper: stiffness
  ``f_s / d_s theta_1`` (N/m), surface offset ``-theta_0 d_s / theta_1`` (m),
  damping ``f_s / v_s theta_2`` (N s/m);
* ``hunt-crossley``: ``phi = [1, d, d^2, d^3, v, d v]``, any smooth
  stiffening law with a penetration-dependent damping (a Hunt-Crossley law
  over its operating range); it is evaluated only over the penetrations its
  data cover and extended linearly outside them (no extrapolation of the
  cubic);
* ``auto``: both; the affine fit is used first and the richer one takes over
  once it is trusted and explains the data clearly better (residual below
  ``auto_ratio`` times the affine one);
* ``none``: no identification (the controller keeps its belief).

**Sources.** ``momentum`` (default): an own low-gain momentum observer
(``gain`` about 20 1/s), with ``beta = h - Mdot v`` integrated by the trapezoid.
Its discrete response to a contact torque ``tau_ext`` is exactly
``r_k = a r_{k-1} + (1 - a) tau_ext``, ``a = 1 - K_O T``, with ``tau_ext``
averaged over the period; the same filter is applied to the regressors in joint
space (``G_k = a G_{k-1} + (1 - a) mean(J^T n phi^T)``, a *matched filter*), so
that ``r_k = G_k theta`` holds exactly for a law in the basis and the observer's
lag is not read as model error. The fitted scalar is the projection
``c^T r_k = c^T G_k theta`` with ``c^T = n^T (J J^T + eps I)^-1 J``. ``sensor``:
the measured force, no filter. ``fuzzy``: the controller's own estimate (its lag
and bias enter the fit: a comparison, not a recommendation).

**Fit.** Exponentially weighted least squares in information form with a ridge
prior at the belief (``A = lambda A + (1 - lambda) R0 + g g^T``,
``b = lambda b + (1 - lambda) R0 theta_0 + g y``, ``theta = A^-1 b``): the prior
keeps a constant weight ``prior_weight`` (in samples) whatever the memory, the
forgetting factor acts on accepted samples only. Fixed-size arrays; one small
``p x p`` solve per accepted sample.

**Gates.** A sample enters the fit only when contact has been seen for the
whole memory of the observer before it (``a^m < 1e-4``); out of contact zero is
pushed into the matched filter. Contact is a source force above 5 % of the
largest desired force before trust, and after trust a measured penetration
beyond the identified surface. Once trusted, samples whose a-priori error
exceeds ``outlier_sigma`` standard deviations are dropped.

**Trust.** At least ``trust_samples`` accepted samples, a positive slope over
the operating range the data cover, and a predicted standard deviation of the
model below ``trust_tolerance`` times the largest desired force at both ends of
that range. Stiffness is bounded to ``stiffness_bounds`` times the belief.

The controller side (reference from the identified inverse, feed-forward from
the identified law at the measured penetration, integral term, the stiff-contact
force law) is in :mod:`ttcaf_pin.controllers`; the settings it reads live here so
that one ``[identification]`` table configures both.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from .contact import ContactModel, Plane
from .exceptions import ConfigurationError
from .registry import Registry
from .robot import Robot, RobotTerms
from .validate import choice, nonnegative, positive

__all__ = [
    "RecursiveLeastSquares",
    "MatchedMomentumSource",
    "ContactIdentifier",
    "NoIdentifier",
    "BasisIdentifier",
    "LinearIdentifier",
    "HuntCrossleyIdentifier",
    "AutoIdentifier",
    "IDENTIFIERS",
    "SOURCES",
    "LAWS",
    "FEEDFORWARDS",
    "register_identifier",
    "make_identifier",
    "available_identifiers",
    "linear_basis",
    "hunt_crossley_basis",
]

SOURCES = ("momentum", "fuzzy", "sensor")
LAWS = ("auto", "position", "force")
FEEDFORWARDS = ("model", "estimator")


# ------------------------------------------------------------------ bases
def linear_basis(d: float, v: float, out: np.ndarray) -> np.ndarray:
    """``[1, d, v]`` (scaled units) into ``out`` (3,)."""
    out[0] = 1.0
    out[1] = d
    out[2] = v
    return out


def _linear_dd(d: float, v: float, out: np.ndarray) -> np.ndarray:
    out[0] = 0.0
    out[1] = 1.0
    out[2] = 0.0
    return out


def _linear_dv(d: float, v: float, out: np.ndarray) -> np.ndarray:
    out[:] = 0.0
    out[2] = 1.0
    return out


def hunt_crossley_basis(d: float, v: float, out: np.ndarray) -> np.ndarray:
    """``[1, d, d^2, d^3, v, d v]`` (scaled units) into ``out`` (6,)."""
    out[0] = 1.0
    out[1] = d
    out[2] = d * d
    out[3] = d * d * d
    out[4] = v
    out[5] = d * v
    return out


def _hc_dd(d: float, v: float, out: np.ndarray) -> np.ndarray:
    out[0] = 0.0
    out[1] = 1.0
    out[2] = 2.0 * d
    out[3] = 3.0 * d * d
    out[4] = 0.0
    out[5] = v
    return out


def _hc_dv(d: float, v: float, out: np.ndarray) -> np.ndarray:
    out[:] = 0.0
    out[4] = 1.0
    out[5] = d
    return out


# --------------------------------------------------------------------- RLS
class RecursiveLeastSquares:
    """Exponentially weighted least squares with a constant-weight ridge prior.

    Minimises ``sum_i lambda^(N-i) (y_i - g_i^T theta)^2 + w (theta - theta_0)^T
    (theta - theta_0)`` recursively (information form, fixed size):
    ``A_N = lambda A_{N-1} + (1 - lambda) w I + g g^T``, ``b_N`` likewise,
    ``theta = A^-1 b``; with ``A_0 = w I``, ``b_0 = w theta_0`` the prior keeps
    the weight ``w`` for ever. ``w = 0`` is plain forgetting least squares.

    Args:
        theta0: Prior (p,).
        forgetting: ``lambda`` in (0, 1].
        prior_weight: ``w >= 0`` (same units as ``g g^T``).
    """

    def __init__(self, theta0, forgetting: float = 0.9995, prior_weight: float = 1.0):
        self.theta0 = np.array(theta0, dtype=float)
        p = self.theta0.size
        self.lam = positive("least squares", "forgetting", forgetting)
        if self.lam > 1.0:
            raise ConfigurationError(f"least squares: forgetting must be <= 1, got {forgetting}")
        self.w = nonnegative("least squares", "prior_weight", prior_weight)
        self.A = self.w * np.eye(p)
        self.b = self.w * self.theta0.copy()
        self.theta = self.theta0.copy()
        self.n = 0
        self.s2 = 0.0  # weighted mean square residual of the current fit
        self._syy = self.w * float(self.theta0 @ self.theta0)
        self._neff = 0.0

    def error(self, g: np.ndarray, y: float) -> float:
        """A-priori error ``y - g^T theta``."""
        return float(y - g @ self.theta)

    def add(self, g: np.ndarray, y: float) -> None:
        """Add one sample ``(g, y)`` and refresh ``theta``."""
        e = self.error(g, y)
        lam, w = self.lam, self.w
        self.A *= lam
        self.b *= lam
        if w > 0.0 and lam < 1.0:
            c = (1.0 - lam) * w
            self.A.flat[:: self.A.shape[0] + 1] += c
            self.b += c * self.theta0
        self.A += np.multiply.outer(g, g)
        self.b += g * y
        self._syy = lam * self._syy + (1.0 - lam) * w * float(self.theta0 @ self.theta0) + y * y
        self._neff = lam * self._neff + 1.0
        self.n += 1
        try:
            self.theta = np.linalg.solve(self.A, self.b)
        except np.linalg.LinAlgError:  # not enough excitation yet: keep the last
            pass
        # residual of the current fit: sum lam^(N-i) (y_i - g_i^T theta)^2 (+ prior term)
        res = self._syy - float(self.b @ self.theta)
        self.s2 = max(res, 0.0) / self._neff
        self.last_error = e

    def shift_prior(self, theta0_new) -> None:
        """Move the prior to ``theta0_new`` (its weight is unchanged)."""
        theta0_new = np.asarray(theta0_new, dtype=float)
        self.b += self.w * (theta0_new - self.theta0)
        self._syy += self.w * float(theta0_new @ theta0_new - self.theta0 @ self.theta0)
        self.theta0 = theta0_new.copy()
        self.theta = np.linalg.solve(self.A, self.b)

    def prediction_std(self, g: np.ndarray) -> float:
        """Standard deviation of ``g^T theta``: ``sqrt(s2 g^T A^-1 g)``."""
        x = np.linalg.solve(self.A, g)
        return math.sqrt(max(self.s2, 0.0) * max(float(g @ x), 0.0))


# ----------------------------------------------------------------- source
class MatchedMomentumSource:
    """Low-gain momentum observer with a trapezoidal ``beta`` and its matched filter.

    ``p_hat_k = p_hat_{k-1} + T (tau_{k-1} - (beta_{k-1} + beta_k) / 2 + r_{k-1})``,
    ``r_k = K_O (M_k v_k - p_hat_k)``; :meth:`filter` applies the observer's own
    recursion ``G_k = a G_{k-1} + (1 - a) (u_{k-1} + u_k) / 2`` (``a = 1 - K_O T``)
    to any joint-space signal ``u`` (nv x p), so that ``r_k = G_k theta`` when
    ``tau_ext = u theta``.

    Args:
        gain: ``K_O`` (1/s); ``0 < K_O T < 2``.
    """

    def __init__(self, gain: float = 20.0):
        self.gain = positive("identification", "gain", gain)

    def reset(self, nv: int, p: int, dt: float) -> None:
        kt = self.gain * dt
        if not (0.0 < kt < 2.0):
            raise ConfigurationError(
                f"identification: observer gain {self.gain:g} 1/s with dt = {dt:g} s gives "
                f"K_O T = {kt:g}; stability needs 0 < K_O T < 2"
            )
        self.dt = dt
        self.a = 1.0 - kt
        self.r = np.zeros(nv)
        self._p_hat = np.zeros(nv)
        self._beta = np.zeros(nv)
        self._tmp = np.zeros(nv)
        self.G = np.zeros((nv, p))
        self._u_prev = np.zeros((nv, p))
        self._first = True

    def memory_samples(self, tol: float = 1e-4) -> int:
        """Samples after which the filter has forgotten to ``tol`` (``|a|^m < tol``)."""
        a = abs(self.a)
        if a < 1e-12:
            return 1
        return int(math.ceil(math.log(tol) / math.log(a)))

    def update(self, terms: RobotTerms, v: np.ndarray, tau_prev: np.ndarray) -> np.ndarray:
        """Advance the observer to this sample; returns ``r_k`` (nv, estimates ``tau_ext``)."""
        tmp, p_hat, beta, r = self._tmp, self._p_hat, self._beta, self.r
        np.dot(terms.Mdot, v, out=tmp)
        beta_new = terms.h - tmp
        if self._first:
            np.dot(terms.M, v, out=p_hat)
            r[:] = 0.0
            self._first = False
        else:
            # p_hat += T (tau_prev - (beta_prev + beta_k) / 2 + r_prev)
            tmp[:] = tau_prev
            tmp -= 0.5 * (beta + beta_new)
            tmp += r
            tmp *= self.dt
            p_hat += tmp
            np.dot(terms.M, v, out=tmp)
            np.subtract(tmp, p_hat, out=r)
            r *= self.gain
        beta[:] = beta_new
        return r

    def filter(self, u: np.ndarray) -> np.ndarray:
        """Matched filter of the joint-space regressor ``u`` (nv x p); returns ``G_k``."""
        G = self.G
        G *= self.a
        G += (0.5 * (1.0 - self.a)) * (self._u_prev + u)
        self._u_prev[:] = u
        return G


# -------------------------------------------------------------- identifiers
class ContactIdentifier(ABC):
    """Base of every contact identifier (registry :data:`IDENTIFIERS`).

    Life cycle: :meth:`reset` once, then :meth:`update` once per control sample
    (before the controller uses :meth:`force`, :meth:`inverse`, :meth:`slope`).
    All penetrations are measured from the **believed** plane (m); forces are
    normal magnitudes (N, pressing positive).

    Controller settings (read by :class:`~ttcaf_pin.controllers.Controller`):

    Args:
        source: ``"momentum"`` (own observer), ``"fuzzy"`` (the controller's
            estimate) or ``"sensor"`` (the measured force).
        forgetting: Forgetting factor per accepted sample (0.9995 at 1 kHz:
            about 2 s of memory).
        gain: Gain of the source observer (1/s).
        prior_weight: Weight of the ridge prior at the belief (in samples).
        trust_samples: Accepted samples needed before trust.
        trust_tolerance: Predicted standard deviation at the ends of the
            operating range, as a fraction of the largest desired force.
        outlier_sigma: Outlier gate once trusted (standard deviations).
        stiffness_bounds: ``(lo, hi)`` times the believed stiffness.
        feedforward: ``"model"`` (identified law at the measured penetration and
            rate) or ``"estimator"`` (the controller's estimate) once trusted.
        k_i: Integral gain on ``f_d - F(d_measured)`` (1/s), normalised by the
            local slope (a penetration correction); 0 disables it.
        time_constant: Blend and reference-following time constant (s).
        search_rate: Speed (m/s) at which the reference moves into the surface
            while no force is seen before trust; 0 disables the search.
        law: ``"position"`` (reference penetration + identified feed-forward),
            ``"force"`` (stiff contacts: feed-forward of ``f_d`` plus PI on the
            force error), or ``"auto"`` (force law when the believed contact is
            stiffer than the arm's position loop along the normal).
    """

    name: ClassVar[str] = ""
    #: False for ``none``: the controller then behaves as without identifier.
    active: ClassVar[bool] = True
    #: Rate (m/s) and acceleration (m/s^2) of the surface's penetration offset that the
    #: controller feeds forward (a tracked moving surface, :mod:`ttcaf_pin.tracking`).
    surface_rate: float = 0.0
    surface_accel: float = 0.0

    def __init__(
        self,
        source: str = "momentum",
        forgetting: float = 0.9995,
        gain: float = 20.0,
        prior_weight: float = 1e-3,
        trust_samples: int = 1000,
        trust_tolerance: float = 0.005,
        outlier_sigma: float = 5.0,
        stiffness_bounds=(0.1, 10.0),
        feedforward: str = "model",
        k_i: float = 30.0,
        time_constant: float = 0.3,
        search_rate: float = 5e-3,
        law: str = "auto",
    ):
        own = "identification"
        self.source = choice(own, "source", source, SOURCES)
        self.forgetting = positive(own, "forgetting", forgetting)
        if self.forgetting > 1.0:
            raise ConfigurationError(f"{own}: forgetting must be in (0, 1], got {forgetting!r}")
        self.gain = positive(own, "gain", gain)
        self.prior_weight = nonnegative(own, "prior_weight", prior_weight)
        if isinstance(trust_samples, bool) or int(trust_samples) != trust_samples:
            raise ConfigurationError(
                f"{own}: trust_samples must be an integer, got {trust_samples!r}"
            )
        self.trust_samples = int(positive(own, "trust_samples", trust_samples))
        self.trust_tolerance = positive(own, "trust_tolerance", trust_tolerance)
        self.outlier_sigma = positive(own, "outlier_sigma", outlier_sigma)
        try:
            lo, hi = (float(x) for x in stiffness_bounds)
        except (TypeError, ValueError):
            raise ConfigurationError(
                f"{own}: stiffness_bounds must be [lo, hi], got {stiffness_bounds!r}"
            ) from None
        if not (0.0 < lo < 1.0 < hi and math.isfinite(hi)):
            raise ConfigurationError(
                f"{own}: stiffness_bounds must satisfy 0 < lo < 1 < hi, got {stiffness_bounds!r}"
            )
        self.stiffness_bounds = (lo, hi)
        self.feedforward = choice(own, "feedforward", feedforward, FEEDFORWARDS)
        self.k_i = nonnegative(own, "k_i", k_i)
        self.time_constant = positive(own, "time_constant", time_constant)
        self.search_rate = nonnegative(own, "search_rate", search_rate)
        self.law = choice(own, "law", law, LAWS)
        self.trusted = False
        self.t_trusted: float | None = None
        self.contact = False
        #: Consecutive samples without contact (the controller's contact search reads it).
        self.lost_samples = 0

    def move_prior(self, shift: float) -> None:
        """Move the prior's surface by ``shift`` m (what a contact search took); no-op here."""
        return None

    def params(self) -> dict:
        return {
            "source": self.source,
            "forgetting": self.forgetting,
            "gain": self.gain,
            "prior_weight": self.prior_weight,
            "trust_samples": self.trust_samples,
            "trust_tolerance": self.trust_tolerance,
            "outlier_sigma": self.outlier_sigma,
            "stiffness_bounds": list(self.stiffness_bounds),
            "feedforward": self.feedforward,
            "k_i": self.k_i,
            "time_constant": self.time_constant,
            "search_rate": self.search_rate,
            "law": self.law,
        }

    def __repr__(self) -> str:
        return f"{type(self).__name__}(source={self.source!r})"

    @abstractmethod
    def reset(self, robot: Robot, plane: Plane, belief: ContactModel, dt: float, hints) -> None:
        """Prepare for a run (``plane``, ``belief``: what the controller believes)."""

    @abstractmethod
    def update(self, t, terms, v, tau_prev, f_hat, f_measured) -> None:
        """Take one sample (``terms`` at the measured state, ``tau_prev`` applied over the
        last period, ``f_hat`` the controller's last estimate, ``f_measured`` or None)."""

    @abstractmethod
    def force(self, d: float, v: float = 0.0) -> float:
        """Law in use: normal force (N) at penetration ``d`` (m, believed plane), rate ``v``."""

    @abstractmethod
    def slope(self, d: float) -> float:
        """``dF/dd`` at ``(d, 0)`` (N/m), > 0."""

    def inverse(self, f: float, d0: float | None = None, v: float = 0.0) -> float:
        """Penetration ``d`` (m) with ``F(d, v) = f`` (Newton from ``d0``)."""
        d = self.belief.penetration_for(max(f, 0.0)) if d0 is None else d0
        for _ in range(8):
            k = self.slope(d)
            step = (f - self.force(d, v)) / k
            d += step
            if abs(step) < 1e-13:
                break
        return d

    def estimates(self) -> dict:
        """Current estimates: stiffness (N/m), surface_offset (m), exponent, damping
        (N s/m), residual (N), trusted."""
        return {
            "stiffness": math.nan,
            "surface_offset": math.nan,
            "exponent": math.nan,
            "damping": math.nan,
            "residual": math.nan,
            "trusted": bool(self.trusted),
        }

    # Logging: preallocated arrays, one row per sample.
    LOG_FIELDS = ("stiffness", "surface_offset", "exponent", "damping", "residual", "trusted")

    def recorder(self, n: int, every: int = 10):
        """``(arrays, record)``: ``record(k)`` stores :meth:`estimates` into row ``k``,
        and ``id_force`` (N, NaN until trusted): the identified law's normal force at
        the measured penetration and rate, every sample.

        The estimates are evaluated every ``every`` samples and at the last one
        (held in between): logging stays off the control's cost.
        """
        arrays = {f"id_{k}": np.full(n, np.nan) for k in self.LOG_FIELDS}
        arrays["id_trusted"] = np.zeros(n, dtype=bool)
        arrays["id_force"] = np.full(n, np.nan)  # every sample: the estimate the law uses
        force = arrays["id_force"]
        last = {}

        def record(k: int) -> None:
            if k % every == 0 or k == n - 1 or not last:
                last.clear()
                last.update(self.estimates())
            for key, val in last.items():
                arrays[f"id_{key}"][k] = val
            if self.trusted:
                force[k] = max(self.force(self.d_meas, self.v_meas), 0.0)

        return arrays, record


#: Contact identifiers by registry name (a :class:`~ttcaf_pin.registry.Registry`).
IDENTIFIERS: Registry[ContactIdentifier] = Registry("identifier", ContactIdentifier)


def register_identifier(cls=None, *, replace: bool = False):
    """Class decorator: add a :class:`ContactIdentifier` subclass to :data:`IDENTIFIERS`."""
    if cls is None:
        return lambda c: IDENTIFIERS.register(c, replace=replace)
    return IDENTIFIERS.register(cls, replace=replace)


def make_identifier(name: str, **params: Any) -> ContactIdentifier:
    """Build a registered identifier by name (``none``, ``linear``, ``hunt-crossley``, ``auto``,
    ``track``)."""
    from . import tracking  # noqa: F401  (registers "track")

    return IDENTIFIERS.build(name, **params)


def available_identifiers() -> list[str]:
    from . import tracking  # noqa: F401  (registers "track")

    return list(IDENTIFIERS)


@register_identifier
class NoIdentifier(ContactIdentifier):
    """No identification: the belief, never trusted (the controller ignores it)."""

    name: ClassVar[str] = "none"
    active: ClassVar[bool] = False

    def reset(self, robot, plane, belief, dt, hints) -> None:
        self.belief = belief
        self.trusted = False

    def update(self, t, terms, v, tau_prev, f_hat, f_measured) -> None:
        return None

    def force(self, d, v=0.0):
        return self.belief.normal_force(d, v)

    def slope(self, d):
        return self.belief.stiffness(d)


class _Fit:
    """One basis, its least squares and its trust state (used by :class:`BasisIdentifier`)."""

    def __init__(self, basis, dbasis_d, dbasis_v, p, theta0, owner: BasisIdentifier):
        self.basis, self.dd, self.dv, self.p = basis, dbasis_d, dbasis_v, p
        self.rls = RecursiveLeastSquares(theta0, owner.forgetting, owner.prior_weight)
        self.trusted = False
        self.phi = np.zeros(p)
        self._g = np.zeros(p)
        self.polynomial = p > 3  # evaluated only over the data range


class BasisIdentifier(ContactIdentifier):
    """Identifier on one or more polynomial bases (see the module docstring).

    Subclasses set :attr:`bases` (names of the bases it fits, in order of
    preference before trust). The regressor is built by :meth:`regressor`;
    a subclass may add columns (e.g. robot-model terms) by extending it and
    :attr:`bases`.
    """

    bases: ClassVar[tuple[str, ...]] = ("linear",)
    _BASES = {
        "linear": (linear_basis, _linear_dd, _linear_dv, 3),
        "hunt-crossley": (hunt_crossley_basis, _hc_dd, _hc_dv, 6),
    }

    def __init__(
        self,
        source: str = "momentum",
        forgetting: float = 0.9995,
        gain: float = 20.0,
        prior_weight: float = 1e-3,
        trust_samples: int = 1000,
        trust_tolerance: float = 0.005,
        outlier_sigma: float = 5.0,
        stiffness_bounds=(0.1, 10.0),
        feedforward: str = "model",
        k_i: float = 30.0,
        time_constant: float = 0.3,
        search_rate: float = 5e-3,
        law: str = "auto",
        auto_ratio: float = 0.8,
    ):
        super().__init__(
            source=source,
            forgetting=forgetting,
            gain=gain,
            prior_weight=prior_weight,
            trust_samples=trust_samples,
            trust_tolerance=trust_tolerance,
            outlier_sigma=outlier_sigma,
            stiffness_bounds=stiffness_bounds,
            feedforward=feedforward,
            k_i=k_i,
            time_constant=time_constant,
            search_rate=search_rate,
            law=law,
        )
        self.auto_ratio = positive("identification", "auto_ratio", auto_ratio)

    def params(self) -> dict:
        out = super().params()
        if len(self.bases) > 1:
            out["auto_ratio"] = self.auto_ratio
        return out

    # ------------------------------------------------------------ set-up
    def reset(self, robot, plane, belief, dt, hints) -> None:
        self.robot, self.plane, self.belief, self.dt = robot, plane, belief, float(dt)
        f_max = hints.f_max if hints is not None and hints.f_max > 0 else 1.0
        d_max = hints.delta_max if hints is not None and hints.delta_max > 0 else None
        if d_max is None:
            d_max = belief.penetration_for(f_max)
        v_max = hints.delta_dot_max if hints is not None and hints.delta_dot_max > 0 else 0.0
        self.fs, self.ds = float(f_max), float(d_max)
        self.vs = max(float(v_max), self.ds)  # at least d_s per second
        self.k_belief = belief.stiffness(belief.penetration_for(0.5 * f_max))
        self.search = 0.0
        self.fits = []
        for name in self.bases:
            basis, dd, dv, p = self._BASES[name]
            theta0 = self._prior(basis, p, 0.0)
            self.fits.append(_Fit(basis, dd, dv, p, theta0, self))
        self._p_max = max(f.p for f in self.fits)
        self.current = self.fits[0]
        nv = robot.nv
        self._src = MatchedMomentumSource(self.gain)
        self._src.reset(nv, sum(f.p for f in self.fits), self.dt)
        self._u = np.zeros((nv, sum(f.p for f in self.fits)))
        self._c = np.zeros(nv)
        self._A = np.zeros((3, 3))
        self._memory = self._src.memory_samples() if self.source == "momentum" else 1
        lag = int(math.ceil(3.0 / (self.gain * self.dt))) if self.source == "momentum" else 0
        p_all = sum(f.p for f in self.fits)
        self._ring_g = np.zeros((lag + 1, p_all))
        self._ring_y = np.zeros(lag + 1)
        self._ring_d = np.zeros(lag + 1)
        self._count = 0
        self._surface = -math.inf
        self._previous: _Fit | None = None  # the law being blended out after a switch
        self._beta = 1.0
        #: ``(t, basis)`` each time a law took over (first trust, then a richer basis).
        self.switches: list[tuple[float, str]] = []
        self._held = 0  # consecutive samples in contact
        self.lost_samples = 0  # consecutive samples without contact
        self.contact = False
        self.trusted = False
        self.t_trusted = None
        self.d_lo, self.d_hi = math.inf, -math.inf
        self.y = 0.0  # last source force (N)
        self.d_meas = 0.0
        self.v_meas = 0.0
        self.threshold = 0.05 * self.fs
        self._offset0 = 0.0
        self._phi = np.zeros(self._p_max)
        self._dphi = np.zeros(self._p_max)

    def _prior(self, basis, p, shift: float) -> np.ndarray:
        """Least-squares fit of the belief (moved by ``shift`` m) over the task's range."""
        ds, vs, fs = self.ds, self.vs, self.fs
        dd = np.linspace(0.25, 1.5, 11) * ds
        vv = np.linspace(-1.0, 1.0, 5) * vs
        rows, ys = [], []
        x = np.zeros(p)
        for d in dd:
            for v in vv:
                rows.append(basis((d + shift) / ds, v / vs, x).copy())
                ys.append(self.belief.normal_force(d, v) / fs)
        G, y = np.array(rows), np.array(ys)
        return np.linalg.lstsq(G, y, rcond=None)[0]

    # ------------------------------------------------------------ sample
    def regressor(self, d: float, v: float, fit: _Fit) -> np.ndarray:
        """``phi(d, v)`` of ``fit`` in scaled units (d in m, v in m/s)."""
        return fit.basis(d / self.ds, v / self.vs, fit.phi)

    def update(self, t, terms, v, tau_prev, f_hat, f_measured) -> None:
        plane = self.plane
        n = plane.normal
        d = plane.penetration(terms.p)
        dv = plane.penetration_rate(terms.pdot)
        self.d_meas, self.v_meas = d, dv
        # Contact: the source's force before trust, the identified surface after.
        src = self.source
        if src == "momentum":
            r = self._src.update(terms, v, tau_prev)
            J = terms.J
            A = self._A
            np.dot(J, J.T, out=A)
            A.flat[::4] += 1e-9
            w = np.linalg.solve(A, n)
            np.dot(w, J, out=self._c)  # c^T = n^T (J J^T)^-1 J
            y = float(self._c @ r)
        elif src == "sensor":
            if f_measured is None:
                raise ConfigurationError(
                    "identification source 'sensor' needs the measured force (f_measured is None)"
                )
            y = -float(f_measured @ n)
        else:
            y = -float(f_hat @ n)
        self.y = y
        if self._previous is not None:
            self._beta += self.dt / self.time_constant
            if self._beta >= 1.0:
                self._previous = None
        if self.trusted:
            contact = d > self._surface
        else:  # a force is seen where the law in use (the belief) says contact
            contact = y > self.threshold and self.force(d, 0.0) > 0.0
        self.contact = contact
        if contact:
            self._held += 1
            self.lost_samples = 0
        else:
            self._held = 0
            self.lost_samples += 1
        # Matched regressor (momentum) or the plain one.
        col = 0
        gn = None
        if src == "momentum":
            gn = terms.J.T @ n  # tau_ext = J^T n f_n
            u = self._u
            u[:] = 0.0
            if contact:
                for fit in self.fits:
                    phi = self.regressor(d, dv, fit)
                    u[:, col : col + fit.p] = np.multiply.outer(gn, phi)
                    col += fit.p
            G = self._src.filter(u)
        if not (contact and self._held >= self._memory):
            return
        # The candidate row waits ``lag`` samples: it is used only if contact still
        # holds then (a contact break is seen late by the lagging source).
        slot = self._count % self._ring_y.size
        self._count += 1
        row = self._ring_g[slot]
        col = 0
        for fit in self.fits:
            if src == "momentum":
                np.dot(self._c, G[:, col : col + fit.p], out=row[col : col + fit.p])
            else:
                row[col : col + fit.p] = self.regressor(d, dv, fit)
            col += fit.p
        self._ring_y[slot] = y
        self._ring_d[slot] = d
        lag = self._ring_y.size - 1
        if self._held < self._memory + lag:
            return
        old = (self._count - 1 - lag) % self._ring_y.size
        y, d, row = self._ring_y[old], self._ring_d[old], self._ring_g[old]
        col = 0
        for fit in self.fits:
            fit._g[:] = row[col : col + fit.p]
            col += fit.p
            ys = y / self.fs
            rls = fit.rls
            if fit.trusted and rls.n > 10:
                e = rls.error(fit._g, ys)
                if e * e > (self.outlier_sigma**2) * rls.s2:
                    continue
            rls.add(fit._g, ys)
        self.d_lo = min(self.d_lo, d)
        self.d_hi = max(self.d_hi, d)
        self._check_trust(t)
        if self.trusted:
            s0 = self._surface if math.isfinite(self._surface) else None
            self._surface = self.surface(self.current, s0)

    # ------------------------------------------------------------ trust
    def _check_trust(self, t: float) -> None:
        for fit in self.fits:
            if fit.trusted or fit.rls.n < self.trust_samples:
                continue
            ok = True
            for d in (self.d_lo, self.d_hi):
                k = self._slope(fit, d)
                if not k > 0.0:
                    ok = False
                    break
                g = self.regressor(d, 0.0, fit)
                if fit.rls.prediction_std(g) * self.fs > self.trust_tolerance * self.fs:
                    ok = False
                    break
            lo, hi = self.stiffness_bounds
            if ok:
                k = self._slope(fit, 0.5 * (self.d_lo + self.d_hi))
                ok = lo * self.k_belief <= k <= hi * self.k_belief
            fit.trusted = ok
        # Which fit is in use: the first trusted; a later one (richer) takes over
        # when trusted and clearly better.
        best = self.current if self.current.trusted else None
        for fit in self.fits:
            if not fit.trusted or fit is best:
                continue
            if best is None:
                best = fit
            elif fit.rls.s2 < (self.auto_ratio**2) * best.rls.s2 and fit.p > best.p:
                best = fit
        if best is not None:
            if self.trusted and best is not self.current:
                # a richer law takes over: blend from the old one over time_constant
                self._previous, self._beta = self.current, 0.0
                self.switches.append((float(t), self.bases[self.fits.index(best)]))
            self.current = best
            if not self.trusted:
                self.trusted = True
                self.t_trusted = float(t)
                self.switches.append((float(t), self.bases[self.fits.index(best)]))

    # ------------------------------------------------------------ the law
    def _clamped(self, fit: _Fit, d: float) -> tuple[float, float]:
        """``(d_eval, d - d_eval)``: a polynomial basis is evaluated inside its data only."""
        if fit.polynomial and self.d_hi > self.d_lo:
            if d > self.d_hi:
                return self.d_hi, d - self.d_hi
            if d < self.d_lo:
                return self.d_lo, d - self.d_lo
        return d, 0.0

    def _force(self, fit: _Fit, d: float, v: float) -> float:
        de, rest = self._clamped(fit, d)
        th = fit.rls.theta
        phi = fit.basis(de / self.ds, v / self.vs, self._phi[: fit.p])
        f = float(th @ phi) * self.fs
        if rest != 0.0:
            f += rest * self._slope(fit, de)
        return f

    def _slope(self, fit: _Fit, d: float) -> float:
        de, _ = self._clamped(fit, d)
        dphi = fit.dd(de / self.ds, 0.0, self._dphi[: fit.p])
        return float(fit.rls.theta @ dphi) * self.fs / self.ds

    def _damping(self, fit: _Fit, d: float) -> float:
        de, _ = self._clamped(fit, d)
        dphi = fit.dv(de / self.ds, 0.0, self._dphi[: fit.p])
        return float(fit.rls.theta @ dphi) * self.fs / self.vs

    def force(self, d, v=0.0):
        if not self.trusted:
            return self.belief.normal_force(d - self.search, v)
        f = self._force(self.current, d, v)
        if self._previous is not None:
            f = self._beta * f + (1.0 - self._beta) * self._force(self._previous, d, v)
        return f

    def slope(self, d):
        if not self.trusted:
            return self.belief.stiffness(d - self.search)
        lo, hi = self.stiffness_bounds
        k = self._slope(self.current, d)
        if self._previous is not None:
            k = self._beta * k + (1.0 - self._beta) * self._slope(self._previous, d)
        return min(max(k, lo * self.k_belief), hi * self.k_belief)

    def surface(self, fit: _Fit, d0: float | None = None) -> float:
        """Penetration (m, believed plane) where the identified static law is zero
        (Newton from ``d0``, default the lowest penetration of the data)."""
        d = d0 if d0 is not None else (self.d_lo if math.isfinite(self.d_lo) else 0.0)
        for _ in range(20):
            k = self._slope(fit, d)
            if not k > 0:
                break
            step = -self._force(fit, d, 0.0) / k
            d += step
            if abs(step) < 1e-12:
                break
        return d

    def move_prior(self, shift: float) -> None:
        """Move the prior's surface by ``shift`` m (what a contact search took)."""
        self.search = float(shift)
        for fit in self.fits:
            basis, _, _, p = self._BASES[self.bases[self.fits.index(fit)]]
            fit.rls.shift_prior(self._prior(basis, p, shift))

    def operating_point(self) -> float:
        """Penetration (m) at half the largest desired force, with the law in use."""
        return self.inverse(0.5 * self.fs, self.belief.penetration_for(0.5 * self.fs) + self.search)

    def estimates(self) -> dict:
        fit = self.current
        d = (
            self.operating_point()
            if self.trusted
            else self.belief.penetration_for(0.5 * self.fs) + self.search
        )
        if self.trusted:
            k = self._slope(fit, d)
            f = self._force(fit, d, 0.0)
            b = self._damping(fit, d)
            h = 0.01 * self.ds
            k2 = (self._slope(fit, d + h) - self._slope(fit, d - h)) / (2.0 * h)
        else:
            k = self.belief.stiffness(d - self.search)
            f = self.belief.normal_force(d - self.search, 0.0)
            b = self.belief.damping(d - self.search)
            h = 0.01 * self.ds
            k2 = (
                self.belief.stiffness(d - self.search + h)
                - self.belief.stiffness(max(d - self.search - h, 0.0))
            ) / (2.0 * h)
        # a power law k (d - d0)^n seen locally: F F'' / F'^2 = (n - 1) / n, offset free
        ratio = f * k2 / (k * k) if k > 0 else math.nan
        expo = 1.0 / (1.0 - ratio) if ratio < 1.0 else math.nan
        off = d - expo * f / k if k > 0 and math.isfinite(expo) else math.nan
        return {
            "stiffness": k,
            "surface_offset": off,
            "exponent": expo,
            "damping": b,
            "residual": math.sqrt(fit.rls.s2) * self.fs if fit.rls.n else math.nan,
            "trusted": bool(self.trusted),
        }

    def basis_in_use(self) -> str:
        return self.bases[self.fits.index(self.current)]


@register_identifier
class LinearIdentifier(BasisIdentifier):
    """Affine spring-damper ``F = k (d - d_0) + b v``: stiffness, surface offset, damping."""

    name: ClassVar[str] = "linear"
    bases = ("linear",)


@register_identifier
class HuntCrossleyIdentifier(BasisIdentifier):
    """Cubic in ``d`` with ``v`` and ``d v`` terms: stiffening, damped laws (Hunt-Crossley)."""

    name: ClassVar[str] = "hunt-crossley"
    bases = ("hunt-crossley",)


@register_identifier
class AutoIdentifier(BasisIdentifier):
    """Both bases: the affine first, the richer one when it is trusted and fits clearly better."""

    name: ClassVar[str] = "auto"
    bases = ("linear", "hunt-crossley")
