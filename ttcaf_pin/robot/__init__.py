"""Load a URDF arm into Pinocchio and evaluate, per state, what a controller needs.

A :class:`Robot` wraps one Pinocchio model (reduced to the joints that move the
contact frame), its visual and collision models (for display) and one
preallocated :class:`RobotTerms` that :meth:`Robot.compute` fills in place:
``M``, ``h``, ``Mdot = C + C^T``, the linear contact Jacobian ``J``
(``LOCAL_WORLD_ALIGNED``), ``Jdot_v``, the contact point ``p``, its rotation
``R`` and velocity ``pdot``. That call is the hot path of every controller.

Joint positions seen by users are *angles*: one number per degree of freedom,
continuous joints included (Pinocchio stores those as ``(cos, sin)``, so its
``nq`` differs from ``nv``). :meth:`Robot.q_from_angles` and
:meth:`Robot.angles_from_q` convert; internally everything is Pinocchio's ``q``.

Modules: :mod:`~ttcaf_pin.robot.model` (:class:`Robot`, :class:`RobotTerms`),
:mod:`~ttcaf_pin.robot.catalogue` (the known robots, :func:`load_robot`),
:mod:`~ttcaf_pin.robot.urdf` (reading a URDF file).
"""

from __future__ import annotations

# the errors load_robot raises (the old module's namespace had them; tests import RobotNotFound)
from ..exceptions import (  # noqa: F401
    ConfigurationError,
    FrameNotFound,
    RobotNotFound,
    URDFError,
)
from .catalogue import (
    BUNDLED_ROBOTS,
    ERD_POSTURES,
    ERD_ROBOTS,
    TOOL_AXES,
    available_robots,
    bundled_urdf_dir,
    erd_names,
    load_robot,
)
from .model import Robot, RobotTerms, frame_id
from .urdf import inspect_urdf, stderr_fd_captured

#: Old name of :func:`~ttcaf_pin.robot.urdf.stderr_fd_captured` (tests import it).
_stderr_fd_captured = stderr_fd_captured

__all__ = [
    "Robot",
    "RobotTerms",
    "load_robot",
    "available_robots",
    "erd_names",
    "bundled_urdf_dir",
    "inspect_urdf",
    "BUNDLED_ROBOTS",
    "ERD_ROBOTS",
    "TOOL_AXES",
    "ERD_POSTURES",
    "frame_id",
]
