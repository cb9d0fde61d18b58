"""The contact-law fit on polynomial bases: ``linear``, ``hunt-crossley`` and ``auto``.

:class:`BasisIdentifier` fits ``f_n = f_s theta^T phi(d / d_s, v / v_s)`` online
by recursive least squares on the force of its source, with the gates and the
trust test of :mod:`ttcaf_pin.estimation.identification`; its subclasses pick the
bases (:mod:`~ttcaf_pin.estimation.identification.bases`).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ...exceptions import ConfigurationError
from ...validate import positive
from .base import ContactIdentifier, register_identifier
from .bases import BASES
from .least_squares import RecursiveLeastSquares
from .native_form import BASIS_KINDS, BELIEFS, SOURCE_KINDS, overrides
from .source import MatchedMomentumSource

__all__ = [
    "BasisIdentifier",
    "LinearIdentifier",
    "HuntCrossleyIdentifier",
    "AutoIdentifier",
]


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
    """Identifier on one or more polynomial bases (see :mod:`ttcaf_pin.estimation.identification`).

    Subclasses set :attr:`bases` (names of the bases it fits, in order of
    preference before trust). The regressor is built by :meth:`regressor`;
    a subclass may add columns (e.g. robot-model terms) by extending it and
    :attr:`bases`.
    """

    bases: ClassVar[tuple[str, ...]] = ("linear",)
    _BASES = BASES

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

    # ------------------------------------------------------------ compiled form
    def native_support(self) -> str | None:
        """``None`` when the compiled loop computes this fit (:mod:`~.native_form`): a
        subclass that keeps the math, the built-in bases and a built-in believed law (after
        :meth:`reset`); else why not, naming it."""
        label = f"identifier {self.name!r} ({type(self).__name__})"
        bad = overrides(self, BasisIdentifier)
        if bad:
            return f"{label} overrides {', '.join(bad)}"
        if self._BASES is not BASES or any(b not in BASIS_KINDS for b in self.bases):
            return f"{label} fits the bases {', '.join(self.bases)}"
        belief = getattr(self, "belief", None)
        if type(belief) not in BELIEFS or not belief.k > 0.0:
            return f"{label} with the believed contact law {type(belief).__name__}"
        return None

    def native_spec(self) -> dict:
        """Settings and carried state for the compiled loop (after :meth:`reset`)."""
        why = self.native_support()
        if why is not None:
            raise ConfigurationError(f"the compiled loop does not cover {why}")
        fits = []
        for name, fit in zip(self.bases, self.fits):
            fits.append({"kind": BASIS_KINDS[name], "trusted": bool(fit.trusted),
                         **fit.rls.native_state()})  # fmt: skip
        lo, hi = self.stiffness_bounds
        return {
            "source": SOURCE_KINDS[self.source],
            "gain": float(self.gain),
            "dt": float(self.dt),
            "time_constant": float(self.time_constant),
            "trust_tolerance": float(self.trust_tolerance),
            "outlier_sigma": float(self.outlier_sigma),
            "auto_ratio": float(self.auto_ratio),
            "bound_lo": float(lo),
            "bound_hi": float(hi),
            "trust_samples": int(self.trust_samples),
            "memory": int(self._memory),
            "record_every": int(self.RECORD_EVERY),
            "fs": float(self.fs),
            "ds": float(self.ds),
            "vs": float(self.vs),
            "k_belief": float(self.k_belief),
            "search": float(self.search),
            "threshold": float(self.threshold),
            "plane_d": float(self.plane.native_spec()["plane_d"]),
            "normal": np.asarray(self.plane.normal, dtype=float),
            "pen_op": float(self.belief.penetration_for(0.5 * self.fs)),
            **self._native_belief(),
            "fits": fits,
            "current": self.fits.index(self.current),
            "previous": -1 if self._previous is None else self.fits.index(self._previous),
            "blend": float(self._beta),
            "trusted": bool(self.trusted),
            "contact": bool(self.contact),
            "t_trusted": self.t_trusted,
            "held": int(self._held),
            "lost_samples": int(self.lost_samples),
            "count": int(self._count),
            "d_lo": float(self.d_lo),
            "d_hi": float(self.d_hi),
            "surface": float(self._surface),
            "y": float(self.y),
            "d_meas": float(self.d_meas),
            "v_meas": float(self.v_meas),
            "ring_g": np.array(self._ring_g, dtype=float),
            "ring_y": np.array(self._ring_y, dtype=float),
            "ring_d": np.array(self._ring_d, dtype=float),
            **self._src.native_state(),
        }

    def _native_belief(self) -> dict:
        b = self.belief
        return {
            "belief_kind": BELIEFS.index(type(b)),
            "belief_k": float(b.k),
            "belief_b": float(getattr(b, "b", 0.0)),
            "belief_exponent": float(getattr(b, "n", 1.0)),
            "belief_c15": 1.5 * float(getattr(b, "c", 0.0)),
        }

    def native_prior_grid(self) -> dict:
        """The grid of the prior's fit (:meth:`move_prior`): penetrations ``grid_d`` (m),
        rates ``grid_v`` (m/s) and the belief's scaled forces ``grid_y`` (row-major)."""
        dd = np.linspace(0.25, 1.5, 11) * self.ds
        vv = np.linspace(-1.0, 1.0, 5) * self.vs
        ys = [self.belief.normal_force(d, v) / self.fs for d in dd for v in vv]
        return {"grid_d": dd, "grid_v": vv, "grid_y": np.array(ys, dtype=float)}

    def native_write_back(self, s: dict) -> None:
        """Leave the identifier as the Python loop would (the compiled loop's state)."""
        for fit, f in zip(self.fits, s["fits"]):
            fit.trusted = bool(f["trusted"])
            fit.rls.native_write_back(f)
        self.search = s["search"]
        self.current = self.fits[int(s["current"])]
        self._previous = None if s["previous"] < 0 else self.fits[int(s["previous"])]
        self._beta = s["blend"]
        self.trusted, self.contact = bool(s["trusted"]), bool(s["contact"])
        self.t_trusted = s["t_trusted"]
        self._held, self.lost_samples, self._count = s["held"], s["lost_samples"], s["count"]
        self.d_lo, self.d_hi, self._surface = s["d_lo"], s["d_hi"], s["surface"]
        self.y, self.d_meas, self.v_meas = s["y"], s["d_meas"], s["v_meas"]
        self._ring_g[:], self._ring_y[:], self._ring_d[:] = s["ring_g"], s["ring_y"], s["ring_d"]
        self.switches.extend((float(t), self.bases[int(i)]) for t, i in s["switches"])
        self._src.native_write_back(s)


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
