"""ttcaf-pin: sensorless force/position control of any URDF arm (TTCAF), on Pinocchio."""

from .exceptions import *  # noqa: F401,F403
from .robot import Robot, RobotTerms, available_robots, load_robot

__version__ = "0.1.0"
__all__ = ["Robot", "RobotTerms", "available_robots", "load_robot", "__version__"]
