"""What the compiled law reads from a controller: coverage and configuration, by capability.

:meth:`Controller.native_support <ttcaf_pin.control.law.Controller.native_support>` and
:meth:`~ttcaf_pin.control.law.Controller.native_spec` assemble their answers from each term's
own export (:mod:`~.terms`), the estimator's (:mod:`~.native_estimators`) and the task's
(here: the sampled joint reference, the force profile in N, the believed plane). The
simulation loop (:mod:`ttcaf_pin.sim.native`) and the robot-loop step (:mod:`~.native_step`)
only call the controller's methods.

A streaming joint reference (:class:`~ttcaf_pin.task.streaming.StreamingTrajectory`) is
tabulated for a ``simulate`` run: its samples are solved one after the other from sample 0
(a restart solves again from sample 0, the same steps in the same order), so each one is a
function of its index alone, and the table holds the very numbers the Python loop's lookups
return (``tests/test_native_modes.py`` compares them bitwise, restarts included).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..contact import Plane
from ..paths.force import ForceProfile, PiecewiseLinearForce
from ..task.spec import TaskReference
from ..task.streaming import StreamingTrajectory
from ..task.trajectory import JointTrajectory
from .terms import overridden

__all__ = ["task_support", "task_spec", "STREAM_TABLE_BYTES"]

#: The largest table of a streaming reference's samples ``simulate`` builds (bytes); a
#: longer reference runs on the Python path (a streaming reference keeps its memory small).
STREAM_TABLE_BYTES = 256 * 2**20


def _stream_table_bytes(traj: StreamingTrajectory) -> int:
    """The size of the table of all of ``traj``'s samples: ``q``, ``v``, ``a`` and ``p``."""
    q, v, _, p = traj.q[0], traj.v[0], traj.a[0], traj.p[0]
    return 8 * len(traj) * (len(q) + 2 * len(v) + len(p))


def _sine(force: Any) -> bool:
    """A :class:`~ttcaf_pin.reference.ForceProfile` whose ``value`` and ``rate`` are its own
    (the compiled law computes the sine from ``offset``, ``amplitude``, ``frequency``)."""
    return isinstance(force, ForceProfile) and not overridden(
        force, ForceProfile, ("value", "rate")
    )


def _phased(task: Any) -> bool:
    """A task with an approach phase in front of tracking (it hands out the joint
    reference itself: :class:`~ttcaf_pin.task.approach.ApproachReference`)."""
    return getattr(task, "joint_reference", None) is not None


def task_support(
    task: Any, traj: Any, per_step: bool = False, *, loop: bool = False, identified: bool = False
) -> str | None:
    """``None`` when the compiled law covers this task and joint reference, else why not.

    ``per_step``: for the robot loop's step, which is given a time between samples (the
    tables of a ``simulate`` run, a tabulated force profile or a curved surface's normals
    per sample, do not apply to it). ``loop``, ``identified``: the controller has an outer
    force loop, an active identifier (a streaming reference with it is not compiled; an
    approach phase with an identifier is, not with a force loop).
    """
    if type(traj) is StreamingTrajectory:  # tabulated per sample of a simulate run
        if per_step:
            return "joint reference StreamingTrajectory (streaming; tabulated for simulate only)"
        if _phased(task) or identified:
            return "a streaming joint reference with an approach phase or online identification"
        if _stream_table_bytes(traj) > STREAM_TABLE_BYTES:
            return (
                "joint reference StreamingTrajectory (streaming; its table would exceed "
                f"{STREAM_TABLE_BYTES // 2**20} MB)"
            )
    elif type(traj) is not JointTrajectory:
        return f"joint reference {type(traj).__name__} (streaming)"
    if _phased(task):
        support = getattr(type(task), "native_support", None)
        why = None if support is None else support(task)
        if support is None or why is not None:
            return why or f"task {type(task).__name__} (an approach phase)"
        if per_step:
            return "an approach phase (its state machine is compiled for simulate only)"
        if loop:
            return "an approach phase with an outer force loop"
        task = task.track
        if not _sine(task.force):
            return "an approach phase with a force profile other than the sine"
    if type(task) is not TaskReference:
        return f"task {type(task).__name__} (an approach phase)"
    force = task.force
    if not (_sine(force) or type(force) is PiecewiseLinearForce) or type(task.plane) is not Plane:
        return "a custom force profile or surface"
    if per_step and getattr(task, "curved", False):
        return "a curved surface (the step's local normals are tabulated for simulate only)"
    if per_step and not _sine(force):
        return "a tabulated force profile (f_d per sample is tabulated for simulate only)"
    return None


def task_spec(task: Any, traj: Any, dt: float, n_samples: int | None) -> dict:
    """The sampled reference ``(Q, V, A, P)``, the force profile and the believed normal;
    with an approach phase, its state machine's export (``approach``: its ``native_spec()``)
    and the tracking plan's force profile.

    A profile other than the sine is tabulated at the ``n_samples`` samples of a ``simulate``
    run (``f_d`` in N and its rate in N/s), so is a curved surface's local normal.
    """
    approach = task.native_spec() if _phased(task) else None
    if approach is not None:  # the tracking plan's own force profile, its clock in C++
        task = task.track
    force = task.force
    Q, V, A, P = (
        _stream_table(traj, n_samples)
        if type(traj) is StreamingTrajectory
        else (traj.q, traj.v, traj.a, traj.p)
    )
    cfg: dict[str, Any] = {
        "Q": Q,
        "V": V,
        "A": A,
        "P": P,
        "dt": float(dt),
        "f_offset": float(force.offset),
        "f_amplitude": float(force.amplitude),
        "f_frequency": float(force.frequency),
        "normal": np.asarray(task.plane.normal, dtype=float),
    }
    if not _sine(force):  # a tabulated profile: f_d and rate per sample
        ts = [k * dt for k in range(n_samples)]
        cfg["fd_values"] = np.array([force.value(t) for t in ts], dtype=float)
        cfg["fd_rates"] = np.array([force.rate(t) for t in ts], dtype=float)
    if approach is not None:
        cfg["approach"] = approach
    if getattr(task, "curved", False):  # the local normal of each sample (Controller.step)
        cfg["normals"] = np.array([task.normal(k * dt) for k in range(n_samples)], dtype=float)
    return cfg


def _stream_table(traj: StreamingTrajectory, n_samples: int) -> tuple[np.ndarray, ...]:
    """``(Q, V, A, P)``: the streaming reference's samples ``0 .. min(n_samples, len) - 1``,
    looked up in order (``traj.sample``'s numbers: copies of the solver's rows)."""
    n = min(int(n_samples), len(traj))
    cols = (traj.q, traj.v, traj.a, traj.p)
    out = tuple(np.empty((n, len(c[0]))) for c in cols)
    for k in range(n):
        for table, col in zip(out, cols, strict=True):
            table[k] = col[k]
    return out
