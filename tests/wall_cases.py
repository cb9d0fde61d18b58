"""The task the compiled-path equivalence tests share: a wall just ahead of the tool.

At the arm's default posture the contact point presses ~1 mm into a plane whose normal
is minus the tool's approach axis (z; -x on a planar arm), a Spring(2000) or the given
contact law; the path slides 2 cm along the wall (a cosine of period 4 s) while pressing
``f_d = 2 + sin(pi t)`` N.
"""

from __future__ import annotations

import numpy as np

from ttcaf_pin.contact import Plane
from ttcaf_pin.reference import CosinePath, ForceProfile, TaskReference


def wall_task(robot, contact):
    """``(q0, plane, task)`` for ``robot`` (q0: its default posture, a copy)."""
    q0 = robot.posture.copy()
    p0 = robot.frame_position(q0)
    pose = robot.frame_pose(q0)
    n = -pose.rotation[:, 2] if robot.nv >= 6 else np.array([-1.0, 0.0, 0.0])
    plane = Plane(p0 - 0.001 * n, n)  # the tool ~1 mm into a wall just ahead
    t_dir = np.cross(n, [0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.cross(n, [1.0, 0.0, 0.0])
    t_dir /= np.linalg.norm(t_dir)
    path = CosinePath(plane.point, plane.point + 0.02 * t_dir, 4.0)
    return q0, plane, TaskReference(plane, path, ForceProfile(2.0, 1.0, 0.5), contact)
