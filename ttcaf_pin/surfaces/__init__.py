"""Contact surfaces, a pluggable family: plane, sphere, cylinder, triangle mesh.

Every :class:`Surface` gives the signed distance, the closest point and the
outward normal of a point, per point without allocation (:meth:`Surface.local`,
for the plant's contact force) and vectorised (for planning and logs). See
``docs/surfaces.md`` for the math.

Built-ins by registry name (:data:`SURFACES`): ``"plane"``
(:class:`~ttcaf_pin.contact.Plane`), ``"sphere"`` (:class:`Sphere`),
``"cylinder"`` (:class:`Cylinder`), ``"mesh"`` (:class:`Mesh`). A user surface
subclasses :class:`Surface`, sets ``name`` and registers itself with
:func:`register_surface`; a scenario can also name it by import path
``"package.module:Class"``.
"""

from __future__ import annotations

from typing import Any

from ..registry import Registry
from .base import Surface, tangent_basis
from .mesh import Mesh, closest_on_triangles
from .primitives import Cylinder, Sphere

__all__ = [
    "Surface",
    "Sphere",
    "Cylinder",
    "Mesh",
    "SURFACES",
    "register_surface",
    "make_surface",
    "available_surfaces",
    "tangent_basis",
    "closest_on_triangles",
]

#: Surfaces by registry name (``"plane"`` is added by :mod:`ttcaf_pin.contact`).
SURFACES: Registry[Surface] = Registry("surface", Surface)
SURFACES.register(Sphere)
SURFACES.register(Cylinder)
SURFACES.register(Mesh)


def register_surface(cls=None, *, replace: bool = False) -> Any:
    """Class decorator: add a :class:`Surface` subclass to :data:`SURFACES`."""
    return SURFACES.register(cls, replace=replace)


def make_surface(name: str, **params: Any) -> Surface:
    """Build a registered surface by name, e.g. ``make_surface("sphere", center=c, radius=0.2)``."""
    if name == "plane" and "plane" not in SURFACES:
        from .. import contact  # noqa: F401  (registers the plane)
    return SURFACES.build(name, **params)


def available_surfaces() -> list[str]:
    """Registered surface names."""
    if "plane" not in SURFACES:
        from .. import contact  # noqa: F401
    return list(SURFACES)
