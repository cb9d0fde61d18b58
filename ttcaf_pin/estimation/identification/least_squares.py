"""Exponentially weighted recursive least squares with a constant-weight ridge prior."""

from __future__ import annotations

import math

import numpy as np

from ...exceptions import ConfigurationError
from ...validate import nonnegative, positive

__all__ = ["RecursiveLeastSquares"]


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

    def native_state(self) -> dict:
        """The carried state, for the compiled loop (``src/identification.hpp``)."""
        return {
            "A": np.array(self.A, dtype=float),
            "b": np.array(self.b, dtype=float),
            "theta": np.array(self.theta, dtype=float),
            "theta0": np.array(self.theta0, dtype=float),
            "forgetting": float(self.lam),
            "prior_weight": float(self.w),
            "s2": float(self.s2),
            "syy": float(self._syy),
            "neff": float(self._neff),
            "n": int(self.n),
        }

    def native_write_back(self, s: dict) -> None:
        """Take the state the compiled loop ends with (:meth:`native_state`'s keys)."""
        self.A[:], self.b[:], self.theta = s["A"], s["b"], np.array(s["theta"], dtype=float)
        self.theta0 = np.array(s["theta0"], dtype=float)
        self.s2, self._syy, self._neff, self.n = s["s2"], s["syy"], s["neff"], int(s["n"])
        if "last_error" in s:
            self.last_error = s["last_error"]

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
