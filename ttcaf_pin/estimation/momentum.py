"""The generalised momentum observer, :class:`MomentumObserver` (registry ``"momentum"``).

Needs the model (``M``, ``h``, ``Mdot``, ``J``) and the applied torque; not the
plane, not ``r`` (docs/theory.md).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ..exceptions import ConfigurationError
from ..validate import nonnegative, positive
from .base import ForceEstimator, register_estimator

__all__ = ["MomentumObserver"]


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

    Attributes:
        residual: ``r_k`` (nv, N m per joint) of the last update.
        started: ``False`` from :meth:`reset` until the first :meth:`update` (which
            then initialises ``p_hat = M v``, ``r = 0`` instead of stepping), ``True``
            after it or a :meth:`set_state`. Carried state: the compiled step reads and
            writes it.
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
        self.started = False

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
        self.started = False

    def update(self, t, terms, v, r, tau_prev, f_measured):
        p_hat, res, beta, tmp = self._p_hat, self.residual, self._beta, self._tmp
        if not self.started:
            np.dot(terms.M, v, out=p_hat)
            res[:] = 0.0
            self.started = True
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

    @property
    def p_hat(self) -> np.ndarray:
        """The momentum estimate (kg m^2/s per joint; the compiled loop steps it in place)."""
        return self._p_hat

    @property
    def beta(self) -> np.ndarray:
        """The modelled torque h - Mdot v of the last sample (N m per joint; stepped in place)."""
        return self._beta

    def get_state(self) -> np.ndarray:
        """``(p_hat_k, r_k, beta_k)`` (3 nv) after the last update."""
        return np.concatenate([self._p_hat, self.residual, self._beta])

    def set_state(self, x) -> None:
        x = np.asarray(x, dtype=float)
        nv = self.residual.size
        self._p_hat[:] = x[:nv]
        self.residual[:] = x[nv : 2 * nv]
        self._beta[:] = x[2 * nv :]
        self.started = True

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
