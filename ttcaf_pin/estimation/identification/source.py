"""The identification's force source: a low-gain momentum observer and its matched filter.

The filter applies the observer's own discrete response to the regressors, so
that the observer's lag is not read as model error
(:mod:`ttcaf_pin.estimation.identification`).
"""

from __future__ import annotations

import math

import numpy as np

from ...exceptions import ConfigurationError
from ...robot import RobotTerms
from ...validate import positive

__all__ = ["MatchedMomentumSource"]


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

    def native_state(self) -> dict:
        """The carried state, for the compiled loop (``src/identification.hpp``)."""
        return {
            "src_a": float(self.a),
            "src_r": np.array(self.r, dtype=float),
            "src_p_hat": np.array(self._p_hat, dtype=float),
            "src_beta": np.array(self._beta, dtype=float),
            "src_G": np.array(self.G, dtype=float),
            "src_u_prev": np.array(self._u_prev, dtype=float),
            "src_first": bool(self._first),
        }

    def native_write_back(self, s: dict) -> None:
        """Take the state the compiled loop ends with (:meth:`native_state`'s keys)."""
        self.r[:], self._p_hat[:], self._beta[:] = s["src_r"], s["src_p_hat"], s["src_beta"]
        self.G[:], self._u_prev[:], self._first = s["src_G"], s["src_u_prev"], bool(s["src_first"])

    def filter(self, u: np.ndarray) -> np.ndarray:
        """Matched filter of the joint-space regressor ``u`` (nv x p); returns ``G_k``."""
        G = self.G
        G *= self.a
        G += (0.5 * (1.0 - self.a)) * (self._u_prev + u)
        self._u_prev[:] = u
        return G
