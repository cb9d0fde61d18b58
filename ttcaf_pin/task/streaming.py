"""The joint reference solved one sample at a time, and the choice between the two modes.

:class:`StreamingTrajectory` gives the samples of
:func:`~ttcaf_pin.task.planner.plan_joint_reference` (rad, rad/s, rad/s^2, m)
on demand, for runs of any length; :func:`joint_reference` picks the planned
or the streaming mode (a scenario's ``task.reference``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import ConfigurationError, ReferenceEnded
from ..robot import Robot
from .planner import ReferenceSolver, plan_joint_reference, sample_grid, use_compiled
from .spec import TaskReference
from .trajectory import JointTrajectory

__all__ = ["StreamingTrajectory", "joint_reference", "REFERENCE_MODES", "AUTO_PLANNED_SAMPLES"]


class _Column:
    """``traj.q``, ``traj.v``, ``traj.a``, ``traj.p`` of a :class:`StreamingTrajectory`:
    integer indexing only (``traj.q[k]``), solved on demand."""

    __slots__ = ("_traj", "_i")

    def __init__(self, traj: StreamingTrajectory, i: int):
        self._traj, self._i = traj, i

    def __getitem__(self, k):
        if isinstance(k, slice) or not isinstance(k, int | np.integer):
            raise TypeError(
                "a streaming reference is looked up one sample at a time (traj.q[k], k an "
                "integer); plan it (plan_joint_reference) for arrays"
            )
        return self._traj._row(int(k))[self._i]

    def __len__(self) -> int:
        return len(self._traj)


class StreamingTrajectory:
    """The joint reference of :func:`plan_joint_reference`, solved one sample at a time.

    Nothing is planned ahead: a run or a robot loop of any length starts at
    once and keeps only a few samples in memory. Sample ``k`` is solved when it
    is first asked for, from sample ``k - 1`` (the same warm-started Newton
    steps, velocity and acceleration as the planned mode, in the same order:
    the samples are equal to the planned ones to rounding; a redundant arm's
    central difference of ``qdot_d`` solves one sample ahead). Looking up
    forward is cheap (the samples in between are solved); looking up a sample
    older than the last three restarts the solver from sample 0 (the results
    are the same, the cost is that of the samples solved again).

    Past the end (``k >= len(traj)``) or before 0 is an
    :class:`~ttcaf_pin.exceptions.ReferenceEnded` error, never a clamp; a joint
    limit is checked per sample, when it is solved (:class:`UnreachablePath`
    mid-run, not before the first step as with the planned mode).

    Args: as :func:`plan_joint_reference` (``duration`` in s may be very long:
    memory does not depend on it). With ``backend="auto"`` each sample is solved
    by the compiled planner when the extension is available (the planned
    mode's numbers, one sample per call, about 10x faster per sample than the
    Python steps).

    Attributes:
        dt: Sample period (s).
        q, v, a, p: Integer-indexed columns (``traj.q[k]``: nq, ...), like
            :class:`JointTrajectory`'s arrays. The rows returned are the
            solver's buffers, valid until three more samples are solved: copy
            to keep them.
    """

    _WINDOW = 4  # samples kept: k - 1, k, k + 1 (central difference) and one spare

    def __init__(
        self,
        robot: Robot,
        task: TaskReference,
        duration: float,
        rate: float,
        q_start: ArrayLike,
        *,
        posture_gain: float = 1.0,
        check_limits: bool = True,
        R_target=None,
        backend: str = "auto",
    ):
        self.dt, self._n = sample_grid(duration, rate)
        self.duration = float(duration)
        self._sol = ReferenceSolver(
            robot, task, self.dt, self._n, q_start, posture_gain, R_target, check_limits
        )
        use_compiled(self._sol, backend)
        W = self._WINDOW
        self._Q = np.zeros((W, robot.nq))
        self._V = np.zeros((W, robot.nv))
        self._A = np.zeros((W, robot.nv))  # the solver's a (before any difference)
        self._P = np.zeros((W, 3))
        self._out = np.zeros((W, robot.nv))  # the acceleration handed out
        self._hi = -1  # the newest sample solved
        self._diff = self._sol.redundant and self._n > 2
        self.q, self.v, self.a, self.p = (_Column(self, i) for i in range(4))
        # sample 0 is kept for good (controllers and tools read traj.q[0])
        self._first = tuple(np.array(x, dtype=float) for x in self._row(0))

    def __len__(self) -> int:
        return self._n

    def sample(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q_d, v_d, a_d)`` of sample ``k`` (``t = k dt``): the controller's lookup.

        Raises:
            ReferenceEnded: ``k`` outside ``0 .. len(self) - 1``.
            UnreachablePath: The sample cannot be reached or leaves the joint limits.
        """
        row = self._row(k)
        return row[0], row[1], row[2]

    def _row(self, k: int):
        if not 0 <= k < self._n:
            raise ReferenceEnded(
                f"sample {k} (t = {k * self.dt:.6g} s) is outside the streaming reference, "
                f"which covers [0, {(self._n - 1) * self.dt:.6g}] s"
            )
        first = getattr(self, "_first", None)
        if k == 0 and first is not None:
            return first
        last = self._n - 1
        if self._diff:  # the difference needs the neighbours (two on one side at the ends)
            need = min(k + (2 if k == 0 else 1), last)
            low = max(k - (2 if k == last else 1), 0)
        else:
            need = low = k
        if low < self._hi - (self._WINDOW - 1):  # fallen out of the window: solve again
            self._sol.restart()
            self._hi = -1
        W = self._WINDOW
        while self._hi < need:
            q, v, a, p = self._sol.next()
            self._hi += 1
            i = self._hi % W
            self._Q[i], self._V[i], self._A[i], self._P[i] = q, v, a, p
        i = k % W
        if not self._diff:
            return self._Q[i], self._V[i], self._A[i], self._P[i]
        # np.gradient(V, dt, edge_order=2), one sample at a time
        V, out, dt = self._V, self._out[i], self.dt
        if k == 0:
            out[:] = (-1.5 / dt) * V[0] + (2.0 / dt) * V[1 % W] + (-0.5 / dt) * V[2 % W]
        elif k == self._n - 1:
            out[:] = (0.5 / dt) * V[(k - 2) % W] + (-2.0 / dt) * V[(k - 1) % W] + (1.5 / dt) * V[i]
        else:
            np.subtract(V[(k + 1) % W], V[(k - 1) % W], out=out)
            out /= 2.0 * dt
        return self._Q[i], self._V[i], out, self._P[i]


#: Values of a scenario's ``task.reference`` (:func:`joint_reference`).
REFERENCE_MODES = ("auto", "planned", "streaming")
#: ``"auto"`` plans a reference of at most this many samples and streams a longer one.
AUTO_PLANNED_SAMPLES = 60_001


def joint_reference(
    robot: Robot,
    task: TaskReference,
    duration: float,
    rate: float,
    q_start: ArrayLike,
    *,
    mode: str = "auto",
    **kwargs,
) -> JointTrajectory | StreamingTrajectory:
    """The joint reference in ``mode``: ``"planned"`` (:func:`plan_joint_reference`),
    ``"streaming"`` (:class:`StreamingTrajectory`) or ``"auto"``: planned up to
    :data:`AUTO_PLANNED_SAMPLES` samples (60 s at 1 kHz), streaming beyond.

    ``kwargs``: those of :func:`plan_joint_reference` (``progress`` only for planned).
    """
    if mode not in REFERENCE_MODES:
        raise ConfigurationError(
            f"unknown reference mode {mode!r}; valid: {', '.join(REFERENCE_MODES)}"
        )
    _, n = sample_grid(duration, rate)
    if mode == "auto":
        mode = "planned" if n <= AUTO_PLANNED_SAMPLES else "streaming"
    if mode == "planned":
        return plan_joint_reference(robot, task, duration, rate, q_start, **kwargs)
    kwargs.pop("progress", None)
    return StreamingTrajectory(robot, task, duration, rate, q_start, **kwargs)
