"""Scenario keys of ``[surface]``: which shape, and building it.

``[surface] shape`` selects the family member (default ``"plane"``: ``point``,
``normal``, today's files unchanged); the other keys are the shape's own.
:func:`surface_from_table` builds the surface and, on bad input, raises
:class:`KeyedError` naming the key at fault.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..exceptions import ConfigurationError, UnknownName
from .registry import SURFACES, make_surface

__all__ = [
    "SURFACE_KEYS",
    "SURFACE_KEY_DOCS",
    "SHAPE_KEYS",
    "KeyedError",
    "check_family_keys",
    "key_of",
    "surface_from_table",
]

#: Keys of ``[surface]`` (kind, required, constraint), merged into the scenario schema.
SURFACE_KEYS = {
    "shape": ("string", False, None),
    "point": ("vec3", False, None),
    "normal": ("vec3", False, None),
    "center": ("vec3", False, None),
    "radius": ("number", False, None),
    "axis": ("vec3", False, None),
    "file": ("string", False, None),
    "position": ("vec3", False, None),
    "rpy": ("vec3", False, None),
    "scale": ("number", False, None),
    "smooth": ("boolean", False, None),
    "crease_angle": ("number", False, None),
}

#: One line per key for the generated key reference.
SURFACE_KEY_DOCS = {
    "surface.shape": '`"plane"` (default: `point`, `normal`), `"sphere"` (`center`, `radius`), '
    '`"cylinder"` (`point`, `axis`, `radius`; infinite), `"mesh"` (`file`, `position`, `rpy`, '
    "`scale`; a closed triangle mesh), or an import path `package.module:Class`. The contact is "
    "from outside.",
    "surface.center": "Sphere center [m], world axes.",
    "surface.radius": "Sphere or cylinder radius [m] (> 0).",
    "surface.axis": "Cylinder axis direction (any non-zero vector).",
    "surface.file": "Mesh file (STL, OBJ, PLY), relative to the scenario file; must be closed.",
    "surface.position": "Mesh translation [m], world axes (default 0).",
    "surface.rpy": "Mesh rotation [roll, pitch, yaw] [rad], R = Rz Ry Rx (default 0).",
    "surface.smooth": "Mesh contact as the smooth part it tessellates (default false: the "
    "facets as they are): the surface point on the line of interpolated vertex normals "
    "through the point, at the Phong-tessellation height; penetration and force along "
    "that normal.",
    "surface.crease_angle": "Mesh: dihedral angle [deg] above which an edge is a feature of "
    "the part (default 30): the vertex normals are averaged on each side of it and `smooth` "
    "does not round it (a box stays a box, a flat face flat).",
    "surface.scale": "Mesh scale factor applied to the file's coordinates (default 1; 0.001 "
    "for a file in mm).",
}

#: The keys each built-in shape takes (required ones first).
SHAPE_KEYS = {
    "plane": (("point", "normal"), ()),
    "sphere": (("center", "radius"), ()),
    "cylinder": (("point", "axis", "radius"), ()),
    "mesh": (("file",), ("position", "rpy", "scale", "smooth", "crease_angle")),
}


class KeyedError(ConfigurationError):
    """A bad ``[surface]`` / ``[task]`` value; ``key`` names it (``"surface.radius"``)."""

    def __init__(self, msg: str, key: str):
        super().__init__(msg)
        self.key = key


def check_family_keys(
    table: dict, name: str, keys: dict, given: list[str], section: str, selector: str
) -> None:
    """Refuse a missing required key or a key of another member of a family.

    ``keys``: member name -> ``(required, optional)`` key names; ``given``: the keys
    of ``table`` that belong to the family; ``selector``: the key that names the
    member (``"shape"``, ``"path"``). Raises :class:`KeyedError` naming the key.
    """
    if name not in keys:
        return
    req, opt = keys[name]
    for k in req:
        if k not in table:
            raise KeyedError(f'missing required key for {selector} = "{name}"', f"{section}.{k}")
    extra = [k for k in given if k not in req + opt]
    if extra:
        raise KeyedError(
            f'key not used by {selector} = "{name}" (its keys: {", ".join(req + opt)})',
            f"{section}.{extra[0]}",
        )


def key_of(msg: str, section: str, keys) -> str:
    """The ``section.key`` of the first of ``keys`` that the error message ``msg`` names
    (``section.shape`` when it names none)."""
    for k in keys:
        if k in msg:
            return f"{section}.{k}"
    return f"{section}.shape"


#: Old name of :func:`key_of` (``ttcaf_pin.paths.keys`` imports it until it moves).
_key_of = key_of


def surface_from_table(table: dict, resolve: Callable[[str], str]):
    """The surface of a validated ``[surface]`` table (``resolve``: a file path
    relative to the scenario file -> a path).

    Raises:
        KeyedError: Unknown shape, a key of another shape, a missing key, a bad value.
    """
    shape = table.get("shape", "plane")
    given = [k for k in table if k != "shape"]
    check_family_keys(table, shape, SHAPE_KEYS, given, "surface", "shape")
    kw = {k: table[k] for k in given}
    if shape == "plane":
        n = np.asarray(kw["normal"], dtype=float)
        if np.linalg.norm(n) < 1e-12:
            raise KeyedError("the surface normal must not be zero", "surface.normal")
        kw["normal"] = n / np.linalg.norm(n)
    if shape == "mesh":
        kw["file"] = resolve(kw["file"])
    try:
        if shape in SHAPE_KEYS or shape in SURFACES:
            return make_surface(shape, **kw)
        return SURFACES[shape](**kw)
    except UnknownName as exc:
        raise KeyedError(str(exc), "surface.shape") from None
    except (ConfigurationError, TypeError) as exc:
        raise KeyedError(str(exc), key_of(str(exc), "surface", given)) from None
