"""Stability of explicit integrators on the linear contact oscillator.

An explicit Runge-Kutta method of order ``p <= 4`` with ``p`` stages advances
``x' = lambda x`` by ``x <- R(h lambda) x`` with the truncated exponential
``R(z) = sum_{j<=p} z^j / j!``; the step is stable while ``|R(h lambda)| <= 1``.
For the contact oscillator ``m x'' + c x' + k x = 0`` the two eigenvalues
``lambda`` give the largest stable step ``h``
(:func:`oscillator_max_step`); the semi-implicit (symplectic) Euler step has a
closed-form bound from the Jury conditions of its 2x2 step matrix.
:meth:`ttcaf_pin.contact.ContactModel.max_stable_step` uses these bounds.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "INTEGRATORS",
    "RK_ORDER",
    "oscillator_max_step",
    "rk_polynomial",
    "rk_stable_radius",
]

#: Integrator names :func:`oscillator_max_step` knows the stability region of.
INTEGRATORS: tuple[str, ...] = ("rk4", "rk3", "rk2", "euler", "semi-implicit-euler")


def rk_polynomial(order: int) -> np.ndarray:
    """Coefficients (highest first) of ``R(z) = sum_{j<=order} z^j / j!``."""
    return np.array([1.0 / math.factorial(j) for j in range(order, -1, -1)])


#: Order (and number of stages) of each explicit Runge-Kutta method by name.
RK_ORDER = {"rk4": 4, "rk3": 3, "rk2": 2, "euler": 1}


def rk_stable_radius(order: int, direction: complex) -> float:
    """Largest ``s`` with ``|R(s' u)| <= 1`` for all ``0 < s' <= s``, ``u = direction/|direction|``.

    Found by a fine scan from the origin outward (the first exit of the
    stability region along the ray) refined by bisection.
    """
    u = direction / abs(direction)
    coeffs = rk_polynomial(order)
    s = np.linspace(0.0, 6.0, 6001)[1:]
    growth = np.abs(np.polyval(coeffs, s * u))
    bad = np.nonzero(growth > 1.0 + 1e-14)[0]
    if bad.size == 0:
        return float(s[-1])
    i = int(bad[0])
    if i == 0:
        return 0.0
    lo, hi = float(s[i - 1]), float(s[i])
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if abs(np.polyval(coeffs, mid * u)) > 1.0 + 1e-14:
            hi = mid
        else:
            lo = mid
    return lo


def oscillator_max_step(m: float, k: float, c: float, integrator: str) -> float:
    """Largest stable step of ``m x'' + c x' + k x = 0`` (s) for ``integrator``."""
    if k <= 0.0 and c <= 0.0:
        return math.inf
    if not (math.isfinite(k) and math.isfinite(c)):
        return 0.0
    if integrator == "semi-implicit-euler":
        if k <= 0.0:  # pure damper, explicit in v: |1 - h c/m| <= 1
            return 2.0 * m / c
        omega = math.sqrt(k / m)
        zeta = c / (2.0 * math.sqrt(k * m))
        # Jury conditions on [[1 - z^2, h (1 - 2 zeta z)], [-omega^2 h, 1 - 2 zeta z]], z = omega h:
        # det = 1 - 2 zeta z, trace = 2 - z^2 - 2 zeta z; |trace| < 1 + det gives
        # z^2 + 4 zeta z < 4, i.e. z < 2 (sqrt(zeta^2 + 1) - zeta) (< 1 / zeta, the det bound).
        return 2.0 * (math.sqrt(zeta * zeta + 1.0) - zeta) / omega
    order = RK_ORDER[integrator]
    # Eigenvalues of the linear oscillator (the conjugate one gives the same bound).
    disc = complex(c * c - 4.0 * m * k)
    lams = [(-c + np.sqrt(disc)) / (2.0 * m), (-c - np.sqrt(disc)) / (2.0 * m)]
    best = math.inf
    for lam in lams:
        lam = complex(lam)
        if abs(lam) == 0.0:
            continue
        best = min(best, rk_stable_radius(order, lam) / abs(lam))
    return best
