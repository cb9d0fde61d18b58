"""The phases of a run with an approach, as the pre-run check linearises them.

A run with ``task.approach`` (:class:`~ttcaf_pin.approach.ApproachReference`)
is three loops in turn, not one: the arm moving in free space along the
approach line with no desired force, the force ramp in contact (the reference
going from the detection depth to the tracking start's penetration, the
desired force following the believed law), then tracking, the planned joint
trajectory with the task's force on the clock ``t - t_track``. The check
(:mod:`ttcaf_pin.sim.check`) linearises each where it runs, with the controller
seeing the reference of that phase:

* **approach**: half-way in (``distance / 2`` off the believed surface), in
  free space;
* **ramp**: half-way through the nominal ramp and at its last sample;
* **track**: the tracking task's own points (its controller is the same law on
  the tracking task, which is what the phased controller runs once tracking).

The nominal detection is where the reference's believed normal force first
exceeds the detection threshold (the arm on its reference, the estimate
converged); the ramp and ``t_track`` follow from the reference's own state
machine (:meth:`~ttcaf_pin.approach.ApproachReference.joint_reference`), so
they are those a run with that detection time has.

:func:`frozen_phases` returns views of the reference that stay in one phase:
``reset()`` (which a controller's ``reset`` calls) puts them back into that
phase's state, so a linearisation's perturbed steps all see the same
reference.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from ..task.approach import ApproachReference

__all__ = ["PhaseView", "is_phased", "nominal_detection", "frozen_phases"]


@dataclass
class PhaseView:
    """One linearisation point of a phased run.

    Attributes:
        phase: ``"approach"`` or ``"ramp"``.
        task: A frozen copy of the reference (its ``reset`` restores the phase).
        t: Time of the point on the run's clock (s).
    """

    phase: str
    task: ApproachReference
    t: float


def is_phased(task) -> bool:
    """Whether ``task`` is a reference with an approach phase in front of tracking."""
    return isinstance(task, ApproachReference)


def nominal_detection(ref: ApproachReference) -> int:
    """Sample of the nominal contact detection: the first reference depth whose believed
    normal force exceeds ``ref.threshold`` (the last sample when none does: the creep
    runs out and the ramp starts there)."""
    for k, s in enumerate(ref._S):
        if s > 0.0 and float(ref.belief.normal_force(float(s), 0.0)) > ref.threshold:
            return k
    return len(ref._S) - 1


def _frozen(ref: ApproachReference, k_contact: int | None) -> ApproachReference:
    """A copy of ``ref`` whose ``reset`` puts it back into the approach phase
    (``k_contact`` None) or into the ramp after a detection at sample ``k_contact``."""
    view = copy.copy(ref)
    view.force = type(ref.force)(view)  # the copy's desired force, not the original's
    ApproachReference.reset(view)
    if k_contact is not None:
        view.joint_reference(k_contact * ref.dt, math.inf)  # the detection
    state = {
        k: getattr(view, k)
        for k in ("phase", "t_contact", "t_track", "detected", "_ramp", "_ramp_T", "p_ref")
    }

    def reset() -> None:
        for k, v in state.items():
            setattr(view, k, np.copy(v) if isinstance(v, np.ndarray) else v)

    view.reset = reset
    return view


def frozen_phases(ref: ApproachReference) -> tuple[list[PhaseView], float]:
    """The approach and ramp points of ``ref`` and the nominal tracking start (s)."""
    dt = ref.dt
    half = int(np.searchsorted(ref._S, -0.5 * ref.distance))
    half = min(max(half, 0), len(ref._S) - 1)
    views = [PhaseView("approach", _frozen(ref, None), half * dt)]
    k_c = nominal_detection(ref)
    ramp = _frozen(ref, k_c)
    t_c, t_track = ramp.t_contact, ramp.t_track
    k_mid = int(round(0.5 * (t_c + t_track) / dt))
    k_end = int(math.ceil(t_track / dt - 1e-9)) - 1
    for k in sorted({k_mid, k_end}):
        if k * dt >= t_c:
            views.append(PhaseView("ramp", ramp, k * dt))
    return views, t_track
