"""The outer force loops of the baselines (``spr``, ``ttc``, ``ttca``): :class:`ForceLoop`.

The loop commands the reference penetration ``delta_c`` (m) from the normal force error
(N); its compiled form is :meth:`ForceLoop.native_spec` (what the C++ loop reads) and
:meth:`ForceLoop.native_write_back` (the state it hands back).
"""

from __future__ import annotations

import math
from typing import Any

from ..exceptions import ConfigurationError, UnknownName

__all__ = ["ForceLoop", "LOOP_KINDS"]

#: The compiled loop's code of each kind (``native_spec()["loop"]``).
LOOP_KINDS = {"spr": 0, "ttc": 1, "ttca": 2}


class ForceLoop:
    """Outer force loop in velocity form (docs/theory.md, *Baselines*).

    Commands the reference penetration ``delta_c`` through
    ``u = d(delta_c)/dt`` from ``e_f = f_n - f_d`` (N):

    * ``spr``:  ``u = -k_f c0 e_f``
    * ``ttc``:  ``u = c0 fd_dot - k_f c0 e_f``
    * ``ttca``: ``u = c_hat fd_dot - k_f c0 e_f``, ``c_hat' = -gamma fd_dot e_f``,
      ``c_hat`` projected to stay ``>= c_min``.

    ``c0`` is the nominal compliance (m/N), ``1 / k_nominal`` by default.
    Integrated by forward Euler at the control period. ``delta_c(0) = c0 f_d(0)``.
    """

    KINDS = ("spr", "ttc", "ttca")

    def __init__(self, kind: str, c0: float, k_f: float = 20.0, gamma: float = 0.1, c_hat0=None):
        if kind not in self.KINDS:
            raise UnknownName("force loop", kind, self.KINDS)
        for name, val in (("c0", c0), ("k_f", k_f), ("gamma", gamma)):
            if not (math.isfinite(val) and val > 0):
                raise ConfigurationError(f"force loop {name} must be > 0, got {val!r}")
        self.kind, self.c0, self.k_f, self.gamma = kind, float(c0), float(k_f), float(gamma)
        self.c_hat0 = float(c0 if c_hat0 is None else c_hat0)
        self.c_min = 1e-3 * self.c0
        self.reset(0.0)

    def reset(self, f_d0: float) -> None:
        """Start at ``delta_c = c0 f_d0`` (``c_hat0 f_d0`` for ``ttca``), ``f_d0`` in N."""
        self.c_hat = self.c_hat0
        self.delta_c = (self.c_hat if self.kind == "ttca" else self.c0) * f_d0
        self.u = 0.0

    def update(self, dt: float, f_d: float, fd_dot: float, f_n: float) -> float:
        """Advance by ``dt`` with the current force error; returns ``delta_c`` before the step."""
        e_f = f_n - f_d
        fb = -self.k_f * self.c0 * e_f
        if self.kind == "spr":
            u = fb
        elif self.kind == "ttc":
            u = self.c0 * fd_dot + fb
        else:
            u = self.c_hat * fd_dot + fb
            self.c_hat = max(self.c_min, self.c_hat - dt * self.gamma * fd_dot * e_f)
        delta = self.delta_c
        self.u = u
        self.delta_c += dt * u
        return delta

    def params(self) -> dict:
        """The loop's parameters (for ``metrics.json``)."""
        out: dict[str, Any] = {"loop": self.kind, "k_f": self.k_f, "c0": self.c0}
        if self.kind == "ttca":
            out.update(gamma=self.gamma, c_hat0=self.c_hat0)
        return out

    # ----------------------------------------------------------- compiled form
    def native_support(self) -> str | None:
        """``None`` when the compiled loop computes this loop, else why not (names it).

        Covered: :class:`ForceLoop` and subclasses that keep its :meth:`update` (the math).
        """
        if type(self).update is not ForceLoop.update:
            return f"force loop {type(self).__name__} overrides update"
        if self.kind not in LOOP_KINDS:
            return f"force loop {type(self).__name__} of kind {self.kind!r}"
        return None

    def native_spec(self) -> dict:
        """What the compiled loop reads: the kind's code, the gains and the carried state."""
        return {
            "loop": LOOP_KINDS[self.kind],
            "c0": self.c0,
            "k_f": self.k_f,
            "gamma": self.gamma,
            "c_hat": self.c_hat,
            "c_min": self.c_min,
            "loop_delta_c": self.delta_c,
            "loop_u": self.u,
        }

    def native_write_back(self, state: dict) -> None:
        """Take the state the compiled loop ends with (``loop_delta_c``, ``loop_u``, ``c_hat``,
        and ``c0``, which an identified law sets)."""
        self.delta_c, self.u, self.c_hat = state["loop_delta_c"], state["loop_u"], state["c_hat"]
        self.c0 = state.get("c0", self.c0)
