"""The controller protocol: what a robot loop and :func:`~ttcaf_pin.simulation.simulate` call.

A controller is a sampled object. :meth:`BaseController.reset` once with the
first measurement, then :meth:`BaseController.step` once per control period;
after each step, :attr:`BaseController.last` (a :class:`StepRecord`) describes
that sample: the torque, the force estimate, the tracking errors, the joint
reference, the outer loop's penetration command and whether the torque was
clipped. The simulator logs the record and nothing else, so a user controller
that implements this protocol runs everywhere a built-in one does (``simulate``,
scenarios, comparisons, sweeps).

The built-in laws (:class:`~ttcaf_pin.control.law.Controller` and its
subclasses) implement it; :class:`~ttcaf_pin.control.watchdog.Watchdog` wraps any of them.

What the simulator reads from a controller, beyond :meth:`~BaseController.reset`,
:meth:`~BaseController.step` and :attr:`~BaseController.last`:

* required: ``robot``, ``task`` (the task-space reference: the log's ``f_d`` and
  ``p_ref``, the metrics window), ``traj`` (the joint reference: the position error's
  reference), ``dt`` (checked against the control rate), ``name``;
* optional, with defaults here: ``estimator`` (``None``: logged as ``"none"``),
  ``identifier`` (an online contact identifier: its log and metrics),
  ``identified_law`` (what the controller does with it; its ``mode`` goes to the
  metrics), :meth:`~BaseController.params`, :meth:`~BaseController.tuning`,
  :meth:`~BaseController.warnings`, ``step_backend`` (a built-in law's own choice of
  the compiled step, set to ``"python"`` while the Python loop runs it);
* the compiled loop's capabilities (:mod:`ttcaf_pin.sim.native`), looked up on the class:
  :meth:`~BaseController.native_support` (``None`` when covered; the default says the
  law is not a built-in one), then ``native_spec(n_samples)`` (the configuration the
  extension reads after ``reset``), ``native_write_back(state)`` (the state it ends
  with) and ``reference_ended(t, k)`` (raise for a sample past the reference). A
  controller that implements ``native_support`` returning ``None`` must implement the
  other three and be computed exactly by the extension's law (only
  :class:`~ttcaf_pin.control.law.Controller` and subclasses that keep its math are).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["StepRecord", "BaseController"]


@dataclass(slots=True)
class StepRecord:
    """What one :meth:`BaseController.step` did (one object per controller, rewritten in place).

    The arrays may be the controller's own buffers, rewritten by the next step:
    copy them to keep them. Nothing is allocated to fill the record.

    Attributes:
        tau: Torque returned by the step (nv, N m).
        f_hat: Contact force estimate (3, world, N; zeros without an estimator).
        e: Joint tracking error ``q_d - q`` (nv, rad or m; a Lie difference on
            continuous joints).
        edot: Velocity error ``v_d - v`` (nv, rad/s or m/s).
        q_d: Joint reference of the sample (nq).
        v_d: Joint velocity reference (nv).
        delta_c: Reference penetration commanded by an outer force loop (m; 0 without one).
        saturated: The torque was clipped to the joints' effort limits.
        held: The step did not run the law: a :class:`~ttcaf_pin.control.watchdog.Watchdog`
            held the gravity torque instead (``reason`` says why).
        reason: Why the sample was held (``""`` when it was not).
    """

    tau: np.ndarray
    f_hat: np.ndarray
    e: np.ndarray
    edot: np.ndarray
    q_d: np.ndarray
    v_d: np.ndarray
    delta_c: float = 0.0
    saturated: bool = False
    held: bool = False
    reason: str = ""

    @classmethod
    def zeros(cls, nq: int, nv: int, q_d: ArrayLike | None = None) -> StepRecord:
        """A record of zeros (``q_d`` given, or zeros) for a controller of ``nq``/``nv``."""
        qd = np.zeros(nq) if q_d is None else np.array(q_d, dtype=float)
        return cls(
            tau=np.zeros(nv),
            f_hat=np.zeros(3),
            e=np.zeros(nv),
            edot=np.zeros(nv),
            q_d=qd,
            v_d=np.zeros(nv),
        )

    def copy(self) -> StepRecord:
        """A record that owns copies of the arrays."""
        return StepRecord(
            self.tau.copy(),
            np.array(self.f_hat, dtype=float),
            self.e.copy(),
            self.edot.copy(),
            self.q_d.copy(),
            self.v_d.copy(),
            float(self.delta_c),
            bool(self.saturated),
            bool(self.held),
            str(self.reason),
        )


class BaseController(ABC):
    """The protocol every controller implements.

    A subclass sets the class attribute ``name`` (its registry name),
    implements :meth:`reset` and :meth:`step`, and fills :attr:`last` in
    :meth:`step`. To be built from a scenario or by
    :func:`~ttcaf_pin.control.presets.make_controller`, its constructor takes
    ``(robot, task, trajectory)`` first; further keyword parameters become keys
    of the scenario's ``[controller]`` table. :meth:`__init__` here stores
    those three and the control period ``dt`` (s) of the trajectory, which
    :func:`~ttcaf_pin.simulation.simulate` checks against its control rate.

    Attributes:
        robot: The arm (:class:`~ttcaf_pin.robot.Robot`).
        task: The task-space reference (:class:`~ttcaf_pin.reference.TaskReference`).
        traj: The joint reference (planned or streaming).
        dt: Control period (s).
        estimator: A force estimator, or ``None`` (logged as ``"none"``).
        identifier: An online contact identifier, or ``None``.
        identified_law: The law built on :attr:`identifier` (its ``mode``: ``"position"``,
            ``"force"`` or ``"loop"``), or ``None``.
        last: The :class:`StepRecord` of the last :meth:`step`.
    """

    name: ClassVar[str] = ""
    #: Estimator a scenario builds when it names none (only for a class that takes ``estimator``).
    default_estimator: ClassVar[str] = "none"
    estimator: Any = None
    identifier: Any = None
    #: What the controller does with :attr:`identifier` (an object with ``mode``), or ``None``.
    identified_law: Any = None
    last: StepRecord

    def __init__(self, robot: Any, task: Any, trajectory: Any):
        self.robot = robot
        self.task = task
        self.traj = trajectory
        self.dt = float(trajectory.dt)
        self.last = StepRecord.zeros(robot.nq, robot.nv, trajectory.q[0])

    @abstractmethod
    def reset(self, t0: float, q: ArrayLike, v: ArrayLike) -> None:
        """Prepare for a run starting at ``t0`` (s) from the measured ``(q, v)``."""

    @abstractmethod
    def step(
        self,
        t: float,
        q: ArrayLike,
        v: ArrayLike,
        f_measured: ArrayLike | None = None,
        *,
        dt: float | None = None,
        tau_measured: ArrayLike | None = None,
    ) -> np.ndarray:
        """One control period: the torque (nv, N m) to hold until the next sample.

        ``f_measured`` (3, world, N): a sensed contact force, for controllers
        that use one (positional as the fourth argument, or keyword). ``dt``:
        the time since the previous sample (s), if the loop measures it.
        ``tau_measured`` (nv, N m): the torque the joints applied over the last
        period. Fills :attr:`last`.
        """

    # ------------------------------------------------ optional, with defaults
    @property
    def estimator_name(self) -> str:
        """Name of the force estimator (``"none"`` without one)."""
        est = self.estimator
        return "none" if est is None else str(getattr(est, "name", type(est).__name__))

    def params(self) -> dict:
        """The controller's parameters (for ``metrics.json``)."""
        return {}

    def tuning(self) -> dict:
        """What the tuning rules used and gave (for ``metrics.json``)."""
        return {"controller": self.params()}

    def warnings(self) -> list[str]:
        """Warnings about the last run (the simulator adds them to the result)."""
        return []

    # ------------------------------------------------ the compiled loop's capability
    def native_support(self, per_step: bool = False) -> str | None:
        """``None`` when the compiled loop computes this controller, else why not.

        ``per_step``: for the robot loop's compiled step rather than ``simulate``'s loop.
        Here: not covered (a law of your own runs on the Python path).
        """
        return f"controller {type(self).__name__} is not a built-in law"
