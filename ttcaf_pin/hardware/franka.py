"""The Franka backend (FR3, Panda) on pylibfranka, libfranka's Python bindings.

Install with ``pip install "ttcaf-pin[franka]"`` (the pylibfranka wheel bundles
libfranka). The robot compensates gravity itself, enforces a torque-rate
limit of 1000 N m/s per joint (``controller_torque_discontinuity`` reflex
above it), applies the answer to a state over the period after the next
one (one sample of command delay), streams its state at 1 kHz and measures joint torques (unused:
the estimate stays sensorless). ``RealtimeConfig.kIgnore`` lets it run on a
kernel without real-time scheduling.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ConfigurationError
from .backend import Conventions, RobotBackend, RobotSample, register_backend

__all__ = ["FrankaBackend", "require_pylibfranka"]


def require_pylibfranka():
    """Import pylibfranka, or raise a :class:`ConfigurationError` naming the extra."""
    try:
        import pylibfranka
    except ImportError:
        raise ConfigurationError(
            'hardware.backend = "franka" needs pylibfranka: pip install "ttcaf-pin[franka]"'
        ) from None
    return pylibfranka


@register_backend
class FrankaBackend(RobotBackend):
    """A Franka arm at ``address`` through pylibfranka (torque control)."""

    name = "franka"
    conventions = Conventions(
        gravity_compensated=True,
        torque_rate_limit=1000.0,
        measured_torque=True,
        period=1e-3,
        fixed_period=True,
        command_delay=1,
    )

    def __init__(self, address: str = "127.0.0.1"):
        self.address = str(address)
        self._pf = require_pylibfranka()
        self._robot = None
        self._ctl = None

    def connect(self) -> None:
        pf = self._pf
        self._robot = pf.Robot(self.address, pf.RealtimeConfig.kIgnore)

    @staticmethod
    def _sample(st) -> RobotSample:
        return RobotSample(
            t=float(st.time.to_sec()),
            q=np.array(st.q, dtype=float),
            v=np.array(st.dq, dtype=float),
            tau=np.array(st.tau_J, dtype=float),
            tau_d=np.array(st.tau_J_d, dtype=float),
        )

    def read_state(self) -> RobotSample:
        return self._sample(self._robot.read_once())

    def start(self) -> None:
        self._ctl = self._robot.start_torque_control()

    def read(self) -> RobotSample:
        st, _ = self._ctl.readOnce()
        return self._sample(st)

    def write(self, tau: np.ndarray) -> None:
        self._ctl.writeOnce(self._pf.Torques([float(x) for x in tau]))

    def recover(self) -> bool:
        try:
            self._robot.automatic_error_recovery()
        except Exception:
            return False
        return True

    def stop(self) -> None:
        ctl, self._ctl = self._ctl, None
        if ctl is not None:
            try:
                cmd = self._pf.Torques([0.0] * 7)
                cmd.motion_finished = True
                ctl.writeOnce(cmd)
            except Exception:  # the connection may be gone: nothing more to send
                pass
        robot = self._robot
        if robot is not None:
            try:
                robot.stop()
            except Exception:
                pass
