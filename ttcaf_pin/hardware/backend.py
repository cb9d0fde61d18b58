"""The robot backend protocol: what the hardware loop needs from a robot driver.

A :class:`RobotBackend` connects to one arm, streams its state sample by
sample and takes a joint torque per sample. It declares its conventions
(:class:`Conventions`) so the loop can adapt to them: whether the robot
compensates gravity itself (then the loop subtracts the model's ``g(q)`` from
the controller's torque), the torque-rate limit it enforces, whether it
measures joint torques, and its nominal period. Backends are registered by
name in :data:`BACKENDS` (``[hardware] backend = "franka"``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..registry import Registry

__all__ = ["Conventions", "RobotSample", "RobotBackend", "BACKENDS", "register_backend"]


@dataclass(frozen=True)
class Conventions:
    """What a robot does on its side of the torque interface.

    Attributes:
        gravity_compensated: The robot adds its own gravity torque to the
            command (a Franka does): the loop sends ``tau - g(q)``.
        torque_rate_limit: Largest rate of change of the commanded torque the
            robot accepts (N m/s per joint; ``inf``: none). Judged per
            ``period``.
        measured_torque: The state carries measured joint torques.
        period: Nominal sample period (s).
        fixed_period: Samples come on a fixed clock (a late sample means
            whole periods were missed) rather than whenever the host reads.
        command_delay: Samples between a state and the period its answer is
            applied over: with 1 (a Franka), the command answering sample
            ``k`` acts over ``[k+1, k+2]``, so the torque behind sample
            ``k+1`` is the answer to ``k-1``.
    """

    gravity_compensated: bool
    torque_rate_limit: float
    measured_torque: bool
    period: float
    fixed_period: bool = True
    command_delay: int = 0


@dataclass
class RobotSample:
    """One state of the robot.

    Attributes:
        t: The robot's clock (s).
        q: Joint positions (nq, rad).
        v: Joint velocities (nv, rad/s).
        tau: Measured joint torques (nv, N m) or ``None``.
        tau_d: The torque command the robot last received (nv, N m; gravity not
            included when the robot compensates it) or ``None``: the torque-rate
            clamp starts from it.
    """

    t: float
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray | None = None
    tau_d: np.ndarray | None = None


class RobotBackend(ABC):
    """A robot driver (see the module doc).

    Lifecycle: :meth:`connect`, :meth:`read_state` (before torque control),
    :meth:`start`, then per sample :meth:`read` and :meth:`write`, and
    :meth:`stop` (always; safe to call twice and after an error).
    """

    name: str = ""
    conventions: Conventions

    @abstractmethod
    def connect(self) -> None:
        """Open the connection (raises on failure)."""

    @abstractmethod
    def read_state(self) -> RobotSample:
        """The current state, outside torque control."""

    @abstractmethod
    def start(self) -> None:
        """Enter torque control."""

    @abstractmethod
    def read(self) -> RobotSample:
        """Block until the next sample and return it."""

    @abstractmethod
    def write(self, tau: np.ndarray) -> None:
        """Command the joint torque ``tau`` (nv, N m) for the coming period."""

    @abstractmethod
    def stop(self) -> None:
        """Leave torque control and release the robot (idempotent)."""

    def recover(self) -> bool:
        """Clear a robot error after a stop (``False``: the backend cannot)."""
        return False

    def urdf(self) -> str | None:
        """The robot's own URDF text, when the robot serves one (``None``: it does not)."""
        return None


#: Registered backends (name -> class); the constructor takes ``address``.
BACKENDS: Registry = Registry("hardware backend", RobotBackend)


def register_backend(cls: type[RobotBackend]) -> type[RobotBackend]:
    """Class decorator: register ``cls`` under ``cls.name``."""
    BACKENDS[cls.name] = cls
    return cls
