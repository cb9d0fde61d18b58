"""How fast the contact rings against the control period (the pre-run check's rules).

``omega_c = sqrt(k / Lambda_c)``: the contact's tangent stiffness ``k`` (N/m) on
the arm's inertia along the normal ``Lambda_c`` (kg), in rad/s. Times the
control period ``T`` it is the angle the contact's oscillation turns per
sample: :mod:`ttcaf_pin.sim.check` blames an unstable inner law on the contact
from ``omega_c T >= 1`` (:data:`CONTACT_OMEGA_T_MAX`), and refuses a contact
from its frequency alone, before linearising anything, above the sampling's
Nyquist frequency (:data:`CONTACT_OMEGA_T_NYQUIST`, :func:`contact_beyond_nyquist`).
"""

from __future__ import annotations

import math

__all__ = ["CONTACT_OMEGA_T_MAX", "CONTACT_OMEGA_T_NYQUIST", "contact_beyond_nyquist"]

#: ``omega_c T`` (rad per control period) above which an unstable inner law is
#: blamed on the contact: its oscillation on the arm is too fast for the sampling.
CONTACT_OMEGA_T_MAX = 1.0


#: ``omega_c T`` (rad per control period) above which the contact is refused before
#: any linearisation: its oscillation is above the sampling's Nyquist frequency.
CONTACT_OMEGA_T_NYQUIST = math.pi


def contact_beyond_nyquist(contact, step, lam_c: float, T: float) -> str | None:
    """Why the contact is refused from its frequency alone, or ``None``.

    ``omega_c = sqrt(k / Lambda_c)`` with ``k`` the contact's stiffness at the
    deepest penetration the task reaches (twice the reference's, the plant step's
    probe) and ``Lambda_c`` the arm's inertia along the normal: above
    ``omega_c T = pi`` the zero-order-hold law samples the contact's oscillation
    less than twice a period (it cannot even see it, let alone damp it). An
    overdamped contact (damping ratio ``c / (2 sqrt(k Lambda_c)) >= 1``) does not
    oscillate and is left to the linearisation.
    """
    k = float(step.k_probe)
    if not (k > 0 and math.isfinite(k) and math.isfinite(lam_c) and lam_c > 0):
        return None
    w = math.sqrt(k / lam_c)
    if w * T <= CONTACT_OMEGA_T_NYQUIST:
        return None
    try:
        c = float(contact.damping(step.d_probe))
    except Exception:  # a plug-in law without a damping
        c = 0.0
    if math.isfinite(c) and c >= 2.0 * math.sqrt(k * lam_c):
        return None
    k_ok = lam_c * (0.5 * CONTACT_OMEGA_T_MAX / T) ** 2
    rate_ok = 2.0 * w / CONTACT_OMEGA_T_MAX
    return (
        f"the contact is too stiff for the control rate: its stiffness {k:.3g} N/m on the "
        f"arm's {lam_c:.3g} kg along the normal oscillates at {w:.3g} rad/s, "
        f"{w * T:.3g} rad per control period, above the sampling's Nyquist frequency (pi "
        f"rad per period: the controller cannot see that oscillation, no gain damps it); "
        f"lower environment.stiffness (below about {k_ok:.3g} N/m here) or raise "
        f"simulation.control_rate (above about {rate_ok:.3g} Hz)"
    )
