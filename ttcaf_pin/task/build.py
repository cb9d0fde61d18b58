"""The task reference of a scenario: the surface the controller believes, the path on it."""

from __future__ import annotations

import numpy as np

from ..contact import Plane
from ..paths import projected
from .spec import TaskReference

__all__ = ["surface_task"]


def surface_task(scenario, surface, path, force, belief, robot):
    """The :class:`~ttcaf_pin.task.spec.TaskReference` of ``scenario``.

    On a plane: today's reference (the believed plane of ``[belief]``). On a
    curved surface: the path projected onto it; the frame's rotation follows
    the local normal when ``task.orientation`` is ``"normal"`` (the default).

    Raises:
        ScenarioError: The projected path leaves the surface (key ``task.path``).
    """
    if isinstance(surface, Plane):
        plane = scenario.belief_plane(surface, robot, path.position(0.0))
        return TaskReference(plane=plane, path=path, force=force, belief=belief)
    follow = None
    if scenario.task.get("orientation", "normal") == "normal":
        follow = np.asarray(robot.tool_axis, dtype=float)
    task = TaskReference(
        plane=Plane(surface.point, surface.normal),
        path=path,
        force=force,
        belief=belief,
        surface=surface,
        follow_normal=follow,
    )
    why = projected.check_path(task, scenario.duration)
    if why is not None:
        raise scenario.error(why, "task.path")
    return task
