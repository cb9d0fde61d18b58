"""Regressor bases of the contact-law fit: ``phi(d, v)`` and its derivatives (scaled units).

``linear``: ``[1, d, v]``; ``hunt-crossley``: ``[1, d, d^2, d^3, v, d v]``, with
``d`` the penetration over ``d_s`` and ``v`` its rate over ``v_s``
(:mod:`ttcaf_pin.estimation.identification`). :data:`BASES` maps each name to
``(phi, dphi/dd, dphi/dv, p)``; every function writes into ``out`` (p,) and returns it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["linear_basis", "hunt_crossley_basis", "BASES"]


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


#: Basis name -> ``(phi, dphi/dd, dphi/dv, number of columns p)``.
BASES: dict[str, tuple[Callable, Callable, Callable, int]] = {
    "linear": (linear_basis, _linear_dd, _linear_dv, 3),
    "hunt-crossley": (hunt_crossley_basis, _hc_dd, _hc_dv, 6),
}
