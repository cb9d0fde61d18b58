"""``calibration.npz``: written by ``ttcaf-pin calibrate``, read by ``estimate``.

Arrays: ``theta`` (identified inertial parameters, 10 per body), ``theta_urdf``,
``friction_coeffs`` (nv x 4, :class:`~ttcaf_pin.realdata.friction.LogFriction`),
``friction_scales`` (2, rad/s), ``joint_names``; ``info`` and ``estimator``
as JSON strings (the fit report; the estimator's velocity source and gain).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..robot import Robot
from .fit import LogCalibration, identified_robot
from .friction import LogFriction
from .log import LogError

__all__ = ["save_calibration", "load_calibration", "FORMAT"]

#: Format tag stored in the file.
FORMAT = "ttcaf-pin calibration 1"


def save_calibration(path, cal: LogCalibration, robot: Robot) -> None:
    """Write ``cal`` for ``robot`` (atomically: a temporary file, then renamed)."""
    p = Path(path)
    tmp = p.with_name(p.name + ".part.npz")
    names = [robot.model.names[j] for j in range(1, robot.model.njoints)]
    np.savez(
        tmp,
        format=np.array(FORMAT),
        theta=cal.theta,
        theta_urdf=cal.theta_urdf,
        friction_coeffs=cal.friction.coeffs,
        friction_scales=cal.friction.scales,
        joint_names=np.array(names),
        frame=np.array(robot.frame),
        info=np.array(json.dumps(cal.info)),
        estimator=np.array(json.dumps(cal.estimator)),
    )
    tmp.replace(p)


def load_calibration(path, robot: Robot):
    """Read a calibration for ``robot``: ``(identified Robot, LogFriction, estimator dict, info)``.

    Raises:
        LogError: Missing or malformed file, or joints that do not match the robot's.
    """
    p = Path(path)
    if not p.is_file():
        raise LogError(f"{p}: no such calibration file")
    try:
        with np.load(p, allow_pickle=False) as z:
            if str(z["format"]) != FORMAT:
                raise LogError(f"{p}: not a ttcaf-pin calibration (format {str(z['format'])!r})")
            theta = np.asarray(z["theta"], dtype=float)
            coeffs = np.asarray(z["friction_coeffs"], dtype=float)
            scales = np.asarray(z["friction_scales"], dtype=float)
            names = [str(n) for n in z["joint_names"]]
            est = json.loads(str(z["estimator"]))
            info = json.loads(str(z["info"]))
    except LogError:
        raise
    except (OSError, KeyError, ValueError) as exc:
        raise LogError(f"{p}: not a readable calibration file ({exc})") from None
    mine = [robot.model.names[j] for j in range(1, robot.model.njoints)]
    if names != mine:
        raise LogError(f"{p}: calibrated for joints {names}, the robot has {mine}")
    if theta.size != 10 * len(mine) or coeffs.shape[0] != robot.nv:
        raise LogError(f"{p}: parameter sizes do not match the robot")
    return identified_robot(robot, theta), LogFriction(coeffs, scales), est, info
