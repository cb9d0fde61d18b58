"""The plant step of a run (s): chosen for accuracy on the stiffest contact, or checked.

:func:`plan_plant_step` needs only the plant's effective mass and the contact
law's stable step (:meth:`~ttcaf_pin.contact.ContactModel.max_stable_step`); no
simulation runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import UnstableStep
from .plant import Plant

__all__ = ["StepPlan", "plan_plant_step"]


@dataclass(frozen=True)
class StepPlan:
    """The plant step of a run: ``substeps`` per control period of ``h`` seconds each.

    ``h_max`` (s) is the largest stable step of the integrator on the stiffest
    contact the task reaches (stiffness ``k_probe``, N/m, at penetration
    ``d_probe``, m), for the effective mass ``m_eff`` (kg) at the start.
    """

    substeps: int
    h: float
    h_max: float
    m_eff: float
    d_probe: float
    k_probe: float


def plan_plant_step(robot, plane, contact, task, config, q0, *, plant=None) -> StepPlan:
    """Choose (``substeps = "auto"``) or check the plant step of a run; no simulation.

    Raises:
        UnstableStep: A fixed ``substeps`` gives a step the contact cannot
            integrate stably (the message gives the substeps that would).
    """
    plant = Plant(robot, plane, contact) if plant is None else plant
    dt = config.dt
    hints = task.hints(config.duration)
    m_eff = plant.effective_mass(np.asarray(q0, dtype=float))
    # The stiffest point the task is expected to reach: twice the deepest
    # reference penetration (margin for overshoot).
    d_probe = max(hints.delta_max * 2.0, 1e-6)
    h_max = contact.max_stable_step(m_eff, d_probe, config.integrator)
    if config.substeps == "auto":
        limit = 2.0 if config.integrator == "semi-implicit-euler" else 2.0 * math.sqrt(2.0)
        h_acc = 0.3 / limit * h_max  # omega h <= 0.3 for an undamped contact
        if getattr(plant, "friction", None) is not None:  # resolve the friction's decay
            h_acc = min(h_acc, 1.0 / max(plant.friction_rate(np.asarray(q0, dtype=float)), 1e-12))
        sub = max(1, math.ceil(dt / h_acc - 1e-9)) if math.isfinite(h_acc) else 1
    else:
        sub = int(config.substeps)
    h = dt / sub
    k_probe = contact.stiffness(d_probe)
    if config.check_step and h > h_max:
        need = math.ceil(dt / (0.9 * h_max))
        raise UnstableStep(
            f"plant step {h:.3g} s is too large for this contact (effective mass "
            f"{m_eff:.3g} kg, stiffness {k_probe:.3g} N/m): the largest "
            f"stable {config.integrator} step is {h_max:.3g} s; use substeps >= {need} "
            f"at control_rate {config.control_rate:g} Hz"
        )
    return StepPlan(sub, h, h_max, m_eff, d_probe, k_probe)
