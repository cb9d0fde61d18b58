"""Old import path of the task reference and the joint reference planner (kept working).

Split into :mod:`ttcaf_pin.task` (:mod:`~ttcaf_pin.task.spec`,
:mod:`~ttcaf_pin.task.trajectory`, :mod:`~ttcaf_pin.task.ik`,
:mod:`~ttcaf_pin.task.planner`, :mod:`~ttcaf_pin.task.streaming`) and
:mod:`ttcaf_pin.paths` (:class:`CosinePath`, :class:`ForceProfile`,
:func:`normal_rotation`); every name this module had in ``__all__`` is here.
"""

from __future__ import annotations

from .paths.force import ForceProfile
from .paths.line import CosinePath
from .paths.projected import normal_rotation
from .task.ik import (
    ORIENTATIONS,
    ik_seeds,
    inverse_kinematics,
    start_configuration,
    target_rotation,
)
from .task.planner import plan_joint_reference
from .task.spec import TaskReference
from .task.streaming import (
    AUTO_PLANNED_SAMPLES,
    REFERENCE_MODES,
    StreamingTrajectory,
    joint_reference,
)
from .task.trajectory import JointTrajectory

__all__ = [
    "CosinePath",
    "ForceProfile",
    "TaskReference",
    "JointTrajectory",
    "inverse_kinematics",
    "plan_joint_reference",
    "StreamingTrajectory",
    "joint_reference",
    "REFERENCE_MODES",
    "AUTO_PLANNED_SAMPLES",
    "ORIENTATIONS",
    "normal_rotation",
    "target_rotation",
    "ik_seeds",
    "start_configuration",
]
