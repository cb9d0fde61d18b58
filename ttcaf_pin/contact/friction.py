"""Regularised Coulomb + viscous tangential friction, composed with any contact law."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..exceptions import ConfigurationError
from ..validate import nonnegative, positive

__all__ = ["Friction", "as_friction"]


class Friction:
    """Regularised Coulomb + viscous tangential friction.

    Sliding at tangential velocity ``v_t`` (m/s), the robot drags the surface
    along ``v_t`` with

        f_t = (mu f_n tanh(|v_t| / v_eps) + viscous |v_t|) v_t / |v_t|

    so the reaction ``-f_t`` on the robot opposes the sliding (docs/theory.md). Zero
    when the normal force is zero (no contact) or ``v_t = 0``.

    Args:
        mu: Coulomb coefficient (>= 0, dimensionless).
        viscous: Viscous coefficient ``b_t`` (>= 0), N s/m.
        v_eps: Regularisation speed (> 0), m/s: below it the Coulomb part
            behaves like a viscous damper of coefficient ``mu f_n / v_eps``
            (which limits the stable plant step, see
            :meth:`ContactModel.max_stable_step`).
    """

    __slots__ = ("mu", "viscous", "v_eps", "_inv_eps")

    def __init__(self, mu: float, viscous: float = 0.0, v_eps: float = 1e-3):
        self.mu = nonnegative("Friction", "mu", mu)
        self.viscous = nonnegative("Friction", "viscous", viscous)
        self.v_eps = positive("Friction", "v_eps", v_eps)
        self._inv_eps = 1.0 / self.v_eps

    def magnitude(self, f_n: float, speed: float) -> float:
        """``mu f_n tanh(speed / v_eps) + viscous speed`` (N), 0 when ``f_n <= 0``."""
        if f_n <= 0.0 or speed <= 0.0:
            return 0.0
        return self.mu * f_n * math.tanh(speed * self._inv_eps) + self.viscous * speed

    def damping(self, f_n: float) -> float:
        """Largest tangential slope ``d|f_t|/d|v_t|`` (at ``v_t = 0``), N s/m."""
        if f_n <= 0.0:
            return 0.0
        return self.mu * f_n * self._inv_eps + self.viscous

    def params(self) -> dict:
        """Constructor arguments (``Friction(**f.params())`` rebuilds it)."""
        return {"mu": self.mu, "viscous": self.viscous, "v_eps": self.v_eps}

    def __eq__(self, other) -> bool:
        if not isinstance(other, Friction):
            return NotImplemented
        return self.params() == other.params()

    def __hash__(self) -> int:
        return hash((self.mu, self.viscous, self.v_eps))

    def __repr__(self) -> str:
        return f"Friction(mu={self.mu!r}, viscous={self.viscous!r}, v_eps={self.v_eps!r})"


def as_friction(value) -> Friction | None:
    """``None``/``0`` -> no friction; a number -> ``Friction(mu)``; a dict -> ``Friction(**d)``."""
    if value is None or isinstance(value, Friction):
        return value
    if isinstance(value, Mapping):
        valid = ["mu", "viscous", "v_eps"]
        unknown = [k for k in value if k not in valid]
        if unknown:
            raise ConfigurationError(
                f"Friction: unknown parameter {unknown[0]!r}; valid: {', '.join(valid)}"
            )
        if "mu" not in value:
            raise ConfigurationError("Friction: parameter 'mu' is required")
        return Friction(**value)
    if isinstance(value, bool):
        raise ConfigurationError(
            f"friction must be a Friction, a number (mu) or None, got {value!r}"
        )
    if isinstance(value, (int, float, np.floating, np.integer)):
        mu = nonnegative("contact model", "friction", value)
        return Friction(mu) if mu > 0.0 else None
    raise ConfigurationError(
        f"friction must be a Friction, a number (mu), a dict of Friction parameters or None, "
        f"got {value!r}"
    )
