"""Scenario keys of ``[task]`` for the path family and of ``[task.force]`` for the profiles.

``[task] path`` selects the path (default ``"line"``: ``start``, ``end``,
``period``, today's cosine law); ``[task.force]`` is the sine
(``offset``/``amplitude``/``frequency``) or, with ``times``/``values``, a
piecewise-linear profile.
"""

from __future__ import annotations

from ..exceptions import ConfigurationError, UnknownName
from ..surfaces.keys import KeyedError, check_family_keys, key_of

__all__ = ["TASK_KEYS", "FORCE_KEYS", "PATH_KEY_DOCS", "PATH_KEYS", "path_from_table",
           "force_from_table"]  # fmt: skip

TASK_KEYS = {
    "path": ("string", False, None),
    "center": ("vec3", False, None),
    "radius": ("number", False, None),
    "axis": ("vec3", False, None),
    "points": ("points", False, None),
    "speed": ("number", False, "positive"),
    "blend": ("number", False, "non-negative"),
    "closed": ("boolean", False, None),
    "acceleration": ("number", False, "positive"),
}
FORCE_KEYS = {
    "times": ("numbers", False, None),
    "values": ("numbers", False, None),
}
PATH_KEY_DOCS = {
    "task.path": '`"line"` (default: `start`, `end`, `period`, back and forth), `"circle"` '
    '(`center`, `radius`, `axis`, `period`), `"waypoints"` (`points`, `speed`, `blend`, '
    "`closed`, `acceleration`) or an import path. Every path point is projected onto the "
    "surface (closest point); the force acts along the local outward normal there.",
    "task.center": "Circle center [m], world axes.",
    "task.radius": "Circle radius [m] (> 0).",
    "task.axis": "Normal of the circle's plane (default [0, 0, 1]); counter-clockwise about it.",
    "task.points": "Waypoints [[x, y, z], ...] [m] (at least 2).",
    "task.speed": "Waypoint cruise speed [m/s] (default 0.05).",
    "task.blend": "Distance of each corner's blend arc from the corner [m] (default 0.01).",
    "task.closed": "Loop back to the first waypoint and go round (default false).",
    "task.acceleration": "Bound on the waypoint path's acceleration [m/s^2] (default: "
    "speed^2 / the smallest blend radius).",
    "task.force.times": "Times of a piecewise-linear f_d [s], strictly increasing (with values).",
    "task.force.values": "Forces of a piecewise-linear f_d [N], >= 0, one per time.",
}
#: The keys each built-in path takes (required, optional).
PATH_KEYS = {
    "line": (("start", "end", "period"), ()),
    "circle": (("center", "radius", "period"), ("axis",)),
    "waypoints": (("points",), ("speed", "blend", "closed", "acceleration")),
}
_ALL_PATH_KEYS = {"start", "end", "period", *TASK_KEYS} - {"path"}


def path_from_table(task: dict):
    """The path of a validated ``[task]`` table. Raises :class:`KeyedError`."""
    from . import PATHS, make_path

    name = task.get("path", "line")
    given = [k for k in task if k in _ALL_PATH_KEYS]
    check_family_keys(task, name, PATH_KEYS, given, "task", "path")
    kw = {k: task[k] for k in given}
    try:
        if name in PATHS or name in PATH_KEYS:
            return make_path(name, **kw)
        return PATHS[name](**kw)
    except UnknownName as exc:
        raise KeyedError(str(exc), "task.path") from None
    except (ConfigurationError, TypeError) as exc:
        key = "task.points" if "waypoints" in str(exc) and "points" in str(exc) else None
        raise KeyedError(str(exc), key or key_of(str(exc), "task", given)) from None


def force_from_table(fo: dict):
    """The force profile of a validated ``[task.force]`` table. Raises :class:`KeyedError`."""
    from .force import ForceProfile, PiecewiseLinearForce

    if "times" in fo or "values" in fo:
        for k in ("times", "values"):
            if k not in fo:
                raise KeyedError("times and values go together", f"task.force.{k}")
        extra = [k for k in ("offset", "amplitude", "frequency") if k in fo]
        if extra:
            raise KeyedError("give either times/values or offset/amplitude/frequency",
                             f"task.force.{extra[0]}")  # fmt: skip
        try:
            return PiecewiseLinearForce(fo["times"], fo["values"])
        except ConfigurationError as exc:
            key = "task.force.values" if "values must" in str(exc) else "task.force.times"
            raise KeyedError(str(exc), key) from None
    if "offset" not in fo:
        raise KeyedError("missing required key", "task.force.offset")
    try:
        return ForceProfile(fo["offset"], fo.get("amplitude", 0.0), fo.get("frequency", 0.0))
    except ConfigurationError as exc:
        raise KeyedError(str(exc), "task.force.amplitude") from None
