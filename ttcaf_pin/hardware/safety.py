"""Safety of the hardware loop: the torque-rate clamp, the limits and the stop reason.

Every sample the loop commands passes :class:`TorqueRateLimiter` (the change
from the previous command is at most ``rate * period`` per joint: a Franka
aborts with ``controller_torque_discontinuity`` above 1000 N m/s) and
:func:`check_limits` (joint speed, the estimated contact force). A breach,
Ctrl-C, a robot error or a run of missed samples raises :class:`RobotStopped`:
the loop stops the robot, writes the log so far and the CLI exits with 4,
naming the reason.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import TTCAFError

__all__ = ["RobotStopped", "TorqueRateLimiter", "check_limits"]


class RobotStopped(TTCAFError):
    """The robot was stopped before the end of the run (``reason`` says why; exit 4).

    Attributes:
        reason: One line (``"interrupted (Ctrl-C)"``, ``"force limit: ..."``, ...).
        t: Time of the stop on the run's clock (s), or ``None`` before the task.
    """

    exit_code = 4

    def __init__(self, reason: str, t: float | None = None):
        self.reason = str(reason)
        self.t = t
        when = "" if t is None else f" at t = {t:.3f} s"
        super().__init__(f"robot stopped{when}: {self.reason}")


class TorqueRateLimiter:
    """Clamp the change of a commanded torque to ``rate * period`` per joint (N m).

    ``rate`` is in N m/s; ``period`` (s) is the robot's own, on which it
    judges the rate (a late sample does not earn a larger step).
    """

    def __init__(self, rate: float, period: float, tau0):
        self.step = float(rate) * float(period)
        self.prev = np.array(tau0, dtype=float)
        self.clamped = 0

    def __call__(self, tau: np.ndarray) -> np.ndarray:
        d = tau - self.prev
        if np.any(np.abs(d) > self.step):
            np.clip(d, -self.step, self.step, out=d)
            self.clamped += 1
        self.prev = self.prev + d
        return self.prev.copy()


def check_limits(v, speed_limit, f_hat, force_limit: float, names, t: float) -> None:
    """Raise :class:`RobotStopped` when a joint is faster than ``speed_limit`` (rad/s,
    per joint) or ``|f_hat|`` (N) exceeds ``force_limit``."""
    over = np.abs(v) > speed_limit
    if np.any(over):
        i = int(np.argmax(np.abs(v) - speed_limit))
        raise RobotStopped(
            f"joint speed limit: {names[i]} at {abs(v[i]):.3g} rad/s (limit "
            f"{speed_limit[i]:.3g} rad/s)", t)  # fmt: skip
    f = float(np.linalg.norm(f_hat))
    if f > force_limit:
        raise RobotStopped(
            f"force limit: estimated contact force {f:.3g} N above hardware.force_limit = "
            f"{force_limit:g} N", t)  # fmt: skip
