"""Contact surfaces, a pluggable family: plane, sphere, cylinder, triangle mesh.

Every :class:`Surface` gives the signed distance, the closest point and the
outward normal of a point, per point without allocation (:meth:`Surface.local`,
for the plant's contact force) and vectorised (for planning and logs). See
``docs/surfaces.md`` for the math.

Built-ins by registry name (:data:`SURFACES`): ``"plane"``
(:class:`Plane`, also :class:`ttcaf_pin.contact.Plane`), ``"sphere"`` (:class:`Sphere`),
``"cylinder"`` (:class:`Cylinder`), ``"mesh"`` (:class:`Mesh`). A user surface
subclasses :class:`Surface`, sets ``name`` and registers itself with
:func:`register_surface`; a scenario can also name it by import path
``"package.module:Class"``.

Modules: :mod:`~ttcaf_pin.surfaces.base` (the base class and the plane),
:mod:`~ttcaf_pin.surfaces.primitives` (sphere, cylinder), :mod:`~ttcaf_pin.surfaces.mesh`,
:mod:`~ttcaf_pin.surfaces.registry`, :mod:`~ttcaf_pin.surfaces.keys` (the ``[surface]``
scenario keys), :mod:`~ttcaf_pin.surfaces.motion` (a moving surface).
"""

from __future__ import annotations

from .base import Plane, Surface, tangent_basis
from .mesh import Mesh, closest_on_triangles
from .primitives import Cylinder, Sphere
from .registry import SURFACES, available_surfaces, make_surface, register_surface

__all__ = [
    "Surface",
    "Plane",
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
