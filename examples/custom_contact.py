"""A user-defined contact law: a stiffening foam, registered and probed.

The foam pad stiffens as it is compressed,

    f_n = k delta (1 + (delta / d0)^2) (1 + c delta_dot)     (delta > 0, clamped >= 0)

with ``k`` the small-strain stiffness (N/m), ``d0`` the penetration (m) at which
the cubic term equals the linear one, and a Hunt-Crossley-like damping ``c``
(s/m) that keeps the force continuous at first touch.

Subclassing :class:`ttcaf_pin.contact.ContactModel` needs only ``name`` and
``normal_force``; here ``stiffness`` and ``damping`` are given in closed form
(they set the stable plant step) while ``penetration_for`` is left to the base
class's bisection (it inverts the law numerically for the force reference).
Once registered, the law is available by name to ``make_contact_model`` (and
so to scenario files: ``[environment] model = "foam"``).

Run: ``python examples/custom_contact.py``
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ttcaf_pin.contact import (  # noqa: E402
    ContactModel,
    Plane,
    available_contact_models,
    make_contact_model,
    register_contact_model,
)
from ttcaf_pin.exceptions import ConfigurationError  # noqa: E402


@register_contact_model
class Foam(ContactModel):
    """Stiffening foam ``k delta (1 + (delta/d0)^2) (1 + c delta_dot)``.

    Args:
        stiffness: ``k`` (> 0), N/m, small-strain stiffness.
        d0: ``d0`` (> 0), m, stiffening length.
        damping: ``c`` (>= 0), s/m.
        friction: Optional :class:`~ttcaf_pin.contact.Friction`.
    """

    name: ClassVar[str] = "foam"

    def __init__(self, stiffness: float, d0: float, damping: float = 0.0, friction=None):
        super().__init__(friction=friction)
        if not stiffness > 0:
            raise ConfigurationError(f"foam: stiffness must be > 0, got {stiffness!r}")
        if not d0 > 0:
            raise ConfigurationError(f"foam: d0 must be > 0, got {d0!r}")
        if not damping >= 0:
            raise ConfigurationError(f"foam: damping must be >= 0, got {damping!r}")
        self.k, self.d0, self.c = float(stiffness), float(d0), float(damping)

    def normal_force(self, delta: float, delta_dot: float) -> float:
        if delta <= 0.0:
            return 0.0
        s = delta / self.d0
        f = self.k * delta * (1.0 + s * s) * (1.0 + self.c * delta_dot)
        return f if f > 0.0 else 0.0

    def stiffness(self, delta: float) -> float:
        s = max(delta, 0.0) / self.d0
        return self.k * (1.0 + 3.0 * s * s)

    def damping(self, delta: float) -> float:
        d = max(delta, 0.0)
        return self.k * d * (1.0 + (d / self.d0) ** 2) * self.c

    def _law_params(self) -> dict:
        return {"stiffness": self.k, "d0": self.d0, "damping": self.c}


def main() -> None:
    print("registered contact models:", ", ".join(available_contact_models()))
    foam = make_contact_model("foam", stiffness=2000.0, d0=0.004, damping=0.5)
    print(foam, foam.params())

    # Probe the law: static force, local stiffness, and the largest stable plant
    # step for an arm whose contact point has an effective mass of 2 kg.
    m_eff = 2.0
    print(
        f"\n{'delta (mm)':>10} {'f_n (N)':>9} {'k (N/m)':>9} {'h_rk4 (ms)':>11} {'h_sie (ms)':>11}"
    )
    for delta in (0.0, 0.001, 0.002, 0.004, 0.008, 0.012):
        f_n, k = foam.normal_force(delta, 0.0), foam.stiffness(delta)
        h_rk4 = foam.max_stable_step(m_eff, delta, "rk4")
        h_sie = foam.max_stable_step(m_eff, delta, "semi-implicit-euler")
        print(f"{delta * 1e3:10.1f} {f_n:9.3f} {k:9.0f} {h_rk4 * 1e3:11.3f} {h_sie * 1e3:11.3f}")

    # The force reference inverts the law (generic bisection from the base class).
    print(f"\n{'f_d (N)':>8} {'delta_d (mm)':>13} {'check f_n (N)':>14}")
    for f_d in (0.5, 2.0, 5.0, 10.0, 20.0):
        d = foam.penetration_for(f_d)
        print(f"{f_d:8.2f} {d * 1e3:13.4f} {foam.normal_force(d, 0.0):14.9f}")

    # Pressing into a table (n = +z) while sliding: force the arm applies to the foam.
    table = Plane([0.5, 0.0, 0.2], [0.0, 0.0, 1.0])
    slippery = make_contact_model(
        "foam", stiffness=2000.0, d0=0.004, damping=0.5, friction={"mu": 0.3}
    )
    f, delta, delta_dot = slippery.force(
        table, np.array([0.5, 0.0, 0.197]), np.array([0.05, 0, -0.01])
    )
    print(
        f"\npressing {delta * 1e3:.1f} mm in at {delta_dot * 1e3:.0f} mm/s while sliding +x: "
        f"f = {np.round(f, 3).tolist()} N (down into the foam, dragging it along +x)"
    )


if __name__ == "__main__":
    main()
