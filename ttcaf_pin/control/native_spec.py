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

After an approach phase the tracking plan runs on its own clock, ``t - t_track``, and
``t_track`` is known only once the contact is detected: the compiled loop stops at the sample
the approach hands over (``Sim.run``'s status 7) and :func:`tracking_spec` tabulates, from
that sample on, what the Python path evaluates there (a force profile other than the sine,
the outer loop's penetration, the identified law's tables), then the loop resumes.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..contact import Plane
from ..paths.force import ForceProfile, PiecewiseLinearForce
from ..task.spec import TaskReference
from ..task.streaming import StreamingTrajectory
from ..task.trajectory import JointTrajectory
from .terms import overridden

__all__ = ["task_support", "task_spec", "tracking_spec", "STREAM_TABLE_BYTES"]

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
    force loop, an active identifier (no longer a reason: both are compiled with an
    approach phase and with a streaming reference; kept for the callers).
    """
    if type(traj) is StreamingTrajectory:  # tabulated per sample of a simulate run
        if per_step:
            return "joint reference StreamingTrajectory (streaming; tabulated for simulate only)"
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
        task = task.track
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
    run (``f_d`` in N and its rate in N/s), so is a curved surface's local normal. After an
    approach they are tabulated on the tracking clock when the approach hands over
    (:func:`tracking_spec`; ``approach["tabulated_force"]``, ``["tabulated_normal"]``).
    """
    approach = task.native_spec() if _phased(task) else None
    if approach is not None:  # the tracking plan's own force profile, its clock in C++
        task = task.track
        approach["tabulated_force"] = not _sine(task.force)
        approach["tabulated_normal"] = bool(getattr(task, "curved", False))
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
    if approach is None and not _sine(force):  # a tabulated profile: f_d and rate per sample
        ts = [k * dt for k in range(n_samples)]
        cfg["fd_values"] = np.array([force.value(t) for t in ts], dtype=float)
        cfg["fd_rates"] = np.array([force.rate(t) for t in ts], dtype=float)
    if approach is not None:
        cfg["approach"] = approach
    if approach is None and getattr(task, "curved", False):  # the local normal per sample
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


def tracking_spec(task: Any, dt: float, n_samples: int, *, loop: bool, law: Any) -> dict:
    """After an approach has found its ``t_track`` (s): the tables of the samples from the
    first tracking one (``k0``: ``t >= t_track - 1e-12``, ``t = k dt``) to ``n_samples - 1``,
    the numbers the Python path reads there.

    ``task`` is the :class:`~ttcaf_pin.task.approach.ApproachReference` (its state the
    run's); ``fd_values`` and ``fd_rates`` (N, N/s) for a profile other than the sine, the
    tracking plan's at ``t - t_track`` (read for ``t >= t_track``); with ``loop``, the
    penetration ``d_nom``, ``dd_nom`` (m, m/s) of ``task.penetration(t)`` (the tracking
    plan's :meth:`~ttcaf_pin.task.spec.TaskReference.penetration_samples`, equal to
    rounding, from ``t_track`` on); with ``law`` (an
    :class:`~.identified.IdentifiedLaw` in its position or force form), its tables
    (:meth:`~.identified.IdentifiedLaw.native_tracking`); on a curved surface ``normals``,
    the unit normal the force acts along (``task.normal(t)``: the approach's before
    ``t_track``, the tracking task's local one from it on).
    """
    t_track = float(task.t_track)
    k0 = max(int(math.floor((t_track - 1e-12) / dt)) - 1, 0)
    while k0 * dt < t_track - 1e-12:
        k0 += 1
    ts = np.arange(k0, max(int(n_samples), k0)) * dt
    out: dict[str, Any] = {"k0": k0}
    force = task.track.force
    if not _sine(force):
        fd, rate = np.zeros(len(ts)), np.zeros(len(ts))
        for i, t in enumerate(ts.tolist()):
            if t >= t_track:  # (before it the compiled ramp's own force)
                fd[i], rate[i] = force.value(t - t_track), force.rate(t - t_track)
        out.update(fd_values=fd, fd_rates=rate)
    if loop:  # the tracking plan's in one array pass (penetration_samples: to rounding)
        d, dd, _ = task.track.penetration_samples(ts - t_track)
        for i in np.nonzero(ts < t_track)[0].tolist():  # (the phased task's own branch)
            d[i], dd[i] = task.penetration(float(ts[i]))[:2]
        out.update(d_nom=np.ascontiguousarray(d), dd_nom=np.ascontiguousarray(dd))
    if law is not None and law.mode != "loop":
        out.update(law.native_tracking(task, ts))
    if getattr(task, "curved", False):  # the normal the force acts along (Controller.step)
        out["normals"] = np.array([task.normal(t) for t in ts.tolist()], dtype=float)
    return out
