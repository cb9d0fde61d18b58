"""Robots: the backend protocol, the Franka backend and the hardware run.

``ttcaf-pin run FILE.toml`` with a ``[hardware]`` table runs the scenario on a
robot (:func:`~ttcaf_pin.hardware.run.run_on_hardware`). A backend is a
:class:`~ttcaf_pin.hardware.backend.RobotBackend` registered in
:data:`~ttcaf_pin.hardware.backend.BACKENDS`; ``franka`` (pylibfranka, extra
``ttcaf-pin[franka]``) is imported when first named.
"""

from __future__ import annotations

from .backend import BACKENDS, Conventions, RobotBackend, RobotSample, register_backend
from .safety import RobotStopped, TorqueRateLimiter, check_limits
from .tool import with_tool_offset

__all__ = [
    "BACKENDS",
    "Conventions",
    "RobotBackend",
    "RobotSample",
    "register_backend",
    "RobotStopped",
    "TorqueRateLimiter",
    "check_limits",
    "with_tool_offset",
    "run_on_hardware",
]


def run_on_hardware(*args, **kwargs):
    """See :func:`ttcaf_pin.hardware.run.run_on_hardware` (imported on first use)."""
    from .run import run_on_hardware as run

    return run(*args, **kwargs)


def _register_builtin() -> None:
    # the franka backend's module imports pylibfranka only when one is built
    from . import franka  # noqa: F401


_register_builtin()
