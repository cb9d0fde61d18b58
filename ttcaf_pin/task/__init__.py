"""The task: the reference in task space, and the joint reference that follows it.

The chain (docs/theory.md, *The paper's scenario*):

1. a path (:mod:`ttcaf_pin.paths`, e.g. :class:`~ttcaf_pin.paths.CosinePath`)
   gives the point on the surface, ``path(t)`` (m);
2. a force profile (:class:`~ttcaf_pin.paths.ForceProfile`) gives the desired
   normal force ``f_d(t) >= 0`` (N);
3. :class:`TaskReference` (:mod:`.spec`) turns ``f_d`` into the reference
   penetration ``delta_d(t)`` by inverting the *believed* contact law and
   places the reference contact point at ``path(t) - n delta_d(t)``;
4. :func:`plan_joint_reference` (:mod:`.planner`, on the inverse kinematics of
   :mod:`.ik`) returns ``q_d, qdot_d, qddot_d`` sampled at the control rate
   (:class:`JointTrajectory`, :mod:`.trajectory`); :class:`StreamingTrajectory`
   (:mod:`.streaming`) solves the same samples one at a time.

Around it: the approach phase (:mod:`.approach`), the scenario's task reference
(:mod:`.build`) and why a task is out of reach (:mod:`.reach_hints`). This
package imports :mod:`ttcaf_pin.paths`, never the other way round.
"""

from __future__ import annotations

from ..paths.force import ForceProfile
from ..paths.line import CosinePath
from ..paths.projected import normal_rotation
from .approach import PHASES, ApproachReference
from .build import surface_task
from .ik import (
    N_RANDOM_SEEDS,
    ORIENTATIONS,
    ik_seeds,
    inverse_kinematics,
    start_configuration,
    target_rotation,
)
from .planner import plan_joint_reference
from .spec import TaskReference
from .streaming import AUTO_PLANNED_SAMPLES, REFERENCE_MODES, StreamingTrajectory, joint_reference
from .trajectory import JointTrajectory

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
    "N_RANDOM_SEEDS",
    "normal_rotation",
    "target_rotation",
    "ik_seeds",
    "start_configuration",
    "ApproachReference",
    "PHASES",
    "surface_task",
]
