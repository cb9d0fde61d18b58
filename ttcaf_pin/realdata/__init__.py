"""Recorded robot data: logs, their sample grid and signals, calibration and estimation from them.

* :mod:`~ttcaf_pin.realdata.log`: load and check a log, rebuild the robot's sample grid.
* :mod:`~ttcaf_pin.realdata.signals`: noise, lag, filter bands, velocity sources, observer gain.
* :mod:`~ttcaf_pin.realdata.friction`: the joint friction model fitted from a log.
* :mod:`~ttcaf_pin.realdata.fit`: identify inertia and friction (``ttcaf-pin calibrate``).
* :mod:`~ttcaf_pin.realdata.store`: ``calibration.npz``.
* :mod:`~ttcaf_pin.realdata.replay`: run an estimator over a log (``ttcaf-pin estimate``).
* :mod:`~ttcaf_pin.realdata.measurement`: a realistic measurement model for simulation.
"""

from .fit import LogCalibration, calibrate_log, identified_robot
from .friction import LogFriction
from .log import Grid, LogError, RobotLog, load_log, robot_grid
from .replay import estimate_log, probe_defaults
from .signals import VelocitySource, signal_stats
from .store import load_calibration, save_calibration

__all__ = [
    "Grid",
    "LogCalibration",
    "LogError",
    "LogFriction",
    "RobotLog",
    "VelocitySource",
    "calibrate_log",
    "estimate_log",
    "identified_robot",
    "load_calibration",
    "load_log",
    "probe_defaults",
    "robot_grid",
    "save_calibration",
    "signal_stats",
]
