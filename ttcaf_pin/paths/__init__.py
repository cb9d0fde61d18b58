"""Task paths, a pluggable family (line, circle, waypoints), and force profiles.

The layer under the task reference (:mod:`ttcaf_pin.task`): nothing here imports it.
Built-in paths by registry name (:data:`PATHS`): ``"line"``
(:class:`CosinePath`, today's back-and-forth cosine law),
``"circle"`` (:class:`Circle`), ``"waypoints"`` (:class:`Waypoints`). A user
path subclasses :class:`Path`, sets ``name`` and registers itself with
:func:`register_path` (or is named by import path ``"package.module:Class"``).
The force profiles: the sine :class:`ForceProfile`, :class:`PiecewiseLinearForce`,
:class:`CallableForce`. ``docs/paths.md`` gives the math.
"""

from __future__ import annotations

from typing import Any

from ..registry import Registry
from .base import Path
from .curves import Circle, SpeedRamp, Waypoints
from .force import CallableForce, ForceProfile, PiecewiseLinearForce
from .line import CosinePath

__all__ = [
    "Path",
    "CosinePath",
    "Circle",
    "Waypoints",
    "SpeedRamp",
    "ForceProfile",
    "PiecewiseLinearForce",
    "CallableForce",
    "PATHS",
    "register_path",
    "make_path",
]

#: Paths by registry name.
PATHS: Registry[Path] = Registry("path", Path)
PATHS.register(Circle)
PATHS.register(Waypoints)
PATHS.register(CosinePath)


def register_path(cls=None, *, replace: bool = False) -> Any:
    """Class decorator: add a :class:`Path` subclass to :data:`PATHS`."""
    return PATHS.register(cls, replace=replace)


def make_path(name: str, **params: Any) -> Path:
    """Build a registered path by name, e.g. ``make_path("circle", center=c, radius=0.05)``."""
    return PATHS.build(name, **params)
