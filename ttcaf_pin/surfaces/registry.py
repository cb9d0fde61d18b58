"""The registry of contact surfaces: built-in shapes by name, and user shapes."""

from __future__ import annotations

from typing import Any

from ..registry import Registry
from .base import Plane, Surface
from .mesh import Mesh
from .primitives import Cylinder, Sphere

__all__ = ["SURFACES", "register_surface", "make_surface", "available_surfaces"]

#: Surfaces by registry name: ``"sphere"``, ``"cylinder"``, ``"mesh"``, ``"plane"``.
SURFACES: Registry[Surface] = Registry("surface", Surface)
SURFACES.register(Sphere)
SURFACES.register(Cylinder)
SURFACES.register(Mesh)
SURFACES.register(Plane)


def register_surface(cls=None, *, replace: bool = False) -> Any:
    """Class decorator: add a :class:`Surface` subclass to :data:`SURFACES`."""
    return SURFACES.register(cls, replace=replace)


def make_surface(name: str, **params: Any) -> Surface:
    """Build a registered surface by name, e.g. ``make_surface("sphere", center=c, radius=0.2)``."""
    return SURFACES.build(name, **params)


def available_surfaces() -> list[str]:
    """Registered surface names."""
    return list(SURFACES)
