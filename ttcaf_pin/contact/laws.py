"""The built-in contact laws: linear spring, Kelvin-Voigt, Hunt-Crossley (N, m, s)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..exceptions import ConfigurationError
from ..validate import finite, nonnegative, positive
from .friction import Friction
from .model import ContactModel

__all__ = ["Spring", "KelvinVoigt", "HuntCrossley"]


class Spring(ContactModel):
    """Linear spring ``f_n = k delta`` (the paper's beam, ``k = 86.9`` N/m).

    Args:
        stiffness: ``k`` (> 0), N/m.
        friction: Optional :class:`Friction`.
    """

    name: ClassVar[str] = "spring"

    def __init__(self, stiffness: float, friction: Friction | None = None):
        super().__init__(friction=friction)
        self.k = positive("spring", "stiffness", stiffness)

    def normal_force(self, delta: float, delta_dot: float) -> float:
        return self.k * delta if delta > 0.0 else 0.0

    def stiffness(self, delta: float) -> float:
        return self.k

    def damping(self, delta: float) -> float:
        return 0.0

    def penetration_for(self, f_n: float) -> float:
        return self._check_force(f_n) / self.k

    def _inverse(self, f: np.ndarray) -> np.ndarray:
        return f / self.k

    def _law_params(self) -> dict:
        return {"stiffness": self.k}


class KelvinVoigt(ContactModel):
    """Spring and damper in parallel, ``f_n = max(0, k delta + b delta_dot)`` for ``delta > 0``.

    Note the classic Kelvin-Voigt property: at first touch with speed
    ``delta_dot > 0`` the force jumps from 0 to ``b delta_dot`` (the law is
    continuous at ``delta = 0`` only at zero speed); during fast separation
    the damper would pull and is clamped at 0.

    Args:
        stiffness: ``k`` (> 0), N/m.
        damping: ``b`` (>= 0), N s/m.
        friction: Optional :class:`Friction`.
    """

    name: ClassVar[str] = "kelvin-voigt"

    def __init__(self, stiffness: float, damping: float, friction: Friction | None = None):
        super().__init__(friction=friction)
        self.k = positive("kelvin-voigt", "stiffness", stiffness)
        self.b = nonnegative("kelvin-voigt", "damping", damping)

    def normal_force(self, delta: float, delta_dot: float) -> float:
        if delta <= 0.0:
            return 0.0
        f = self.k * delta + self.b * delta_dot
        return f if f > 0.0 else 0.0

    def stiffness(self, delta: float) -> float:
        return self.k

    def damping(self, delta: float) -> float:
        return self.b

    def penetration_for(self, f_n: float) -> float:
        return self._check_force(f_n) / self.k

    def _inverse(self, f: np.ndarray) -> np.ndarray:
        return f / self.k

    def _law_params(self) -> dict:
        return {"stiffness": self.k, "damping": self.b}


class HuntCrossley(ContactModel):
    """Hunt-Crossley ``f_n = max(0, k delta^n (1 + 1.5 c delta_dot))`` for ``delta > 0``.

    Continuous at ``delta = 0`` (unlike Kelvin-Voigt) and with a coefficient
    of restitution that falls with impact speed, ``e ~ 1 - c v_in`` for
    ``c v_in << 1``.

    Args:
        stiffness: ``k`` (> 0), N/m^n.
        damping: ``c`` (>= 0), s/m.
        exponent: ``n`` (>= 1; 1.5 for a sphere on a plane, Hertz). ``n < 1``
            is refused: its stiffness is infinite at first touch.
        friction: Optional :class:`Friction`.
    """

    name: ClassVar[str] = "hunt-crossley"

    def __init__(
        self,
        stiffness: float,
        damping: float,
        exponent: float = 1.5,
        friction: Friction | None = None,
    ):
        super().__init__(friction=friction)
        self.k = positive("hunt-crossley", "stiffness", stiffness)
        self.c = nonnegative("hunt-crossley", "damping", damping)
        self.n = finite("hunt-crossley", "exponent", exponent)
        if self.n < 1.0:
            raise ConfigurationError(
                f"hunt-crossley: exponent must be >= 1 (infinite stiffness at first touch "
                f"otherwise), got {exponent!r}"
            )
        self._c15 = 1.5 * self.c

    def normal_force(self, delta: float, delta_dot: float) -> float:
        if delta <= 0.0:
            return 0.0
        f = self.k * delta**self.n * (1.0 + self._c15 * delta_dot)
        return f if f > 0.0 else 0.0

    def stiffness(self, delta: float) -> float:
        d = max(float(delta), 0.0)
        if self.n == 1.0:
            return self.k
        return self.n * self.k * d ** (self.n - 1.0)

    def damping(self, delta: float) -> float:
        d = max(float(delta), 0.0)
        return self._c15 * self.k * d**self.n

    def penetration_for(self, f_n: float) -> float:
        return (self._check_force(f_n) / self.k) ** (1.0 / self.n)

    def _inverse(self, f: np.ndarray) -> np.ndarray:
        return (f / self.k) ** (1.0 / self.n)

    def _law_params(self) -> dict:
        return {"stiffness": self.k, "damping": self.c, "exponent": self.n}
