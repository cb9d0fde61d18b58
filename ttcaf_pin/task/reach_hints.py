"""Why a task is out of the arm's reach, named by the setting at fault.

A scenario whose path the arm cannot follow fails while its reference is
planned; the raw cause (an inverse kinematics residual, a joint limit) does not
say which key to change. Two causes are recognised here, on the error path
only (they cost a few inverse kinematics solves):

* the **surface normal points away from the arm**: the joints of the contact
  frame's chain lie on the inner side of the surface (median over 2 cm) at the
  posture the inverse kinematics starts from; ``surface.normal`` must point out
  of the surface, towards the robot;
* the **orientation** is unreachable, not the path: with the tool turned along
  the surface normal (``task.orientation = "normal"``, the default) the arm
  leaves its joint limits or its workspace, while holding the start posture's
  orientation (``"keep"``) it follows the whole path.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import TTCAFError
from .ik import inverse_kinematics, start_configuration

__all__ = ["AWAY_MEDIAN", "normal_points_away", "keep_reaches", "orientation_advice"]

#: Median signed distance (m) of the chain's joints behind the surface that means
#: the normal points away from the arm.
AWAY_MEDIAN = -0.02


def normal_points_away(robot, plane, q) -> float | None:
    """The median signed distance (m, along the outward normal, from the surface) of
    the joints of the contact frame's chain at ``q`` when it is below
    :data:`AWAY_MEDIAN` (the arm is behind the surface), else ``None``."""
    import pinocchio as pin

    m, d = robot.model, robot.data
    pin.framesForwardKinematics(m, d, np.asarray(q, dtype=float))
    n, p0 = np.asarray(plane.normal, dtype=float), np.asarray(plane.point, dtype=float)
    out = []
    j = m.frames[robot.frame_id].parentJoint
    while j > 0:
        out.append(float((d.oMi[j].translation - p0) @ n))
        j = m.parents[j]
    if not out:
        return None
    med = float(np.median(out))
    return med if med < AWAY_MEDIAN else None


def keep_reaches(robot, task, seed, duration: float, samples: int = 61) -> bool:
    """Whether the arm follows the path of ``task`` over ``[0, duration]`` (s) holding
    the orientation of its start configuration (``orientation = "keep"``), inside its
    joint limits: inverse kinematics continued over ``samples`` points."""
    try:
        q, R = start_configuration(robot, task.path.position(0.0), "keep", task.plane.normal, seed)
        R = robot.frame_pose(q).rotation if R is None else R
        for t in np.linspace(0.0, float(duration), samples):
            q = inverse_kinematics(robot, task.point(float(t))[0], R, q)
            if not robot.within_limits(robot.angles_from_q(q)):
                return False
    except TTCAFError:
        return False
    return True


def orientation_advice(robot, task, orientation, seed, duration: float) -> str | None:
    """The advice to append to a path error when the orientation is the cause, or
    ``None`` (orientation already ``"keep"``, an arm with fewer than 6 joints, or a
    path that ``"keep"`` does not reach either)."""
    if orientation == "keep" or robot.nv < 6:
        return None
    if not keep_reaches(robot, task, seed, duration):
        return None
    what = (
        f"the tool axis {np.round(robot.tool_axis, 3).tolist()} along the surface normal"
        if orientation == "normal"
        else f"the rotation {orientation!r}"
    )
    return (
        f"the path is in reach but not with {what} (task.orientation = {orientation!r}"
        + (", the default" if orientation == "normal" else "")
        + '): holding the start orientation it is reachable, set task.orientation = "keep"'
    )
