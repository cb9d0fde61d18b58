"""The contact surfaces as MuJoCo geoms (``[simulation] engine = "mujoco"``, issue 23).

MuJoCo's penetration of the tool sphere (radius ``r`` = ``TOOL_RADIUS`` of
:mod:`ttcaf_pin.sim.mujoco_plant`) into a geom is the geom's distance to the sphere's
center minus ``r``. Each built-in surface becomes the geom whose penetration is
the library's ``delta = -signed_distance(p)`` less a shift ``s`` (``0``, or the
calibrated contact's re-linearisation offset), exactly:

- **plane**: a plane geom moved by ``-(r + s) n``;
- **sphere** of radius ``R``: a sphere geom of radius ``R - r - s`` (same center;
  MuJoCo's sphere-sphere test is analytic);
- **cylinder** of radius ``R`` (infinite): a capsule of radius ``R - r - s`` and
  half-length :data:`CAPSULE_HALF_LENGTH` along the axis, centred on the axis
  point; on its side (everywhere a contact within that length can be) a capsule
  *is* the cylinder, and MuJoCo's sphere-capsule test is analytic (its cylinder
  collides through the general convex solver);
- **mesh**: MuJoCo collides a mesh geom as its **convex hull**, so a mesh is
  accepted only when it is convex (``trimesh``'s ``is_convex``: the hull is then
  the mesh itself). The geom is moved by ``-(r + s) n(p)`` along the library's
  outward normal at the contact point, re-placed at every control sample:
  moving a convex surface along its normal at the closest point changes the
  distance of points on that normal line by exactly the move. A concave mesh (a
  bowl, a wavy plate) is refused with an error: its hull would fill the hollows
  the task presses into, and neither a convex decomposition (which MuJoCo does
  not do itself) nor a height field (only for a mesh that is a height map over a
  plane) is built here yet. MuJoCo touches the mesh's **facets**; a
  ``smooth = true`` mesh's own contact is the smooth surface above them
  (:meth:`~ttcaf_pin.surfaces.Mesh.smooth_local`), so the geom is also moved out by
  the height of that surface above the facets on ``p``'s normal line (its
  penetration minus the facets', up to ~0.1 mm on a 5120-facet sphere of 17 cm):
  MuJoCo's depth near ``p`` is then the smooth one, its normal the facet's, which
  differs from the interpolated normal by at most half the angle between
  neighbouring facets.

The contact direction is MuJoCo's own (the geom's normal at the closest point).
"""

from __future__ import annotations

import numpy as np

from ..contact import Plane
from ..exceptions import ConfigurationError

__all__ = ["CAPSULE_HALF_LENGTH", "surface_geom", "SurfaceGeom"]

#: Half-length (m) of the capsule standing for an infinite cylinder: far beyond any arm's reach.
CAPSULE_HALF_LENGTH = 20.0


def _fmt(x) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(x))


def _zaxis_quat(u: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) turning +z onto the unit vector ``u``."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ u)
    if c < -1.0 + 1e-12:
        return np.array([0.0, 1.0, 0.0, 0.0])
    a = np.cross(z, u)
    q = np.array([1.0 + c, a[0], a[1], a[2]])
    return q / np.linalg.norm(q)


def _names(surface) -> tuple[str, str]:
    return getattr(surface, "name", "") or type(surface).__name__, type(surface).__name__


def check_surface(surface, tool_radius: float = 1e-3) -> None:
    """Refuse a surface MuJoCo cannot represent faithfully (:class:`ConfigurationError`)."""
    from ..surfaces import Cylinder, Mesh, Sphere

    if type(surface) is Plane:
        return
    if type(surface) in (Sphere, Cylinder):
        if surface.radius <= 10.0 * tool_radius:
            raise ConfigurationError(
                f'engine = "mujoco": surface.radius {surface.radius:g} m is not larger than '
                f"10 times the tool sphere ({tool_radius:g} m)"
            )
        return
    if type(surface) is Mesh:
        if not surface.trimesh.is_convex:
            where = "the mesh" if surface.file is None else f"surface.file {surface.file!r}"
            raise ConfigurationError(
                f'engine = "mujoco": {where} is not convex; MuJoCo collides a mesh as its '
                "convex hull, which would fill the hollows the task presses into (no convex "
                'decomposition or height field is built); use engine = "pinocchio"'
            )
        return
    name, cls = _names(surface)
    raise ConfigurationError(
        f'engine = "mujoco": surface {name!r} ({cls}) has no MuJoCo geom; '
        'the built-in plane, sphere, cylinder and convex mesh do; use engine = "pinocchio"'
    )


def surface_geom(surface, tool_radius: float, shift: float = 0.0) -> tuple[str, str]:
    """``(asset, geom)`` MJCF lines of ``surface`` as the geom named ``"surface"``.

    ``shift`` (m): MuJoCo's penetration is the library's ``delta - shift``.
    """
    from ..surfaces import Cylinder, Mesh, Sphere

    check_surface(surface, tool_radius)
    off = tool_radius + shift
    flags = 'contype="0" conaffinity="0"'
    if type(surface) is Plane:
        n = surface.normal
        pos = surface.point - off * n
        return "", (
            f'<geom name="surface" type="plane" size="0 0 1" pos="{_fmt(pos)}" '
            f'zaxis="{_fmt(n)}" {flags}/>'
        )
    if type(surface) is Sphere:
        return "", (
            f'<geom name="surface" type="sphere" size="{surface.radius - off!r}" '
            f'pos="{_fmt(surface.center)}" {flags}/>'
        )
    if type(surface) is Cylinder:
        q = _zaxis_quat(surface.axis)
        return "", (
            f'<geom name="surface" type="capsule" '
            f'size="{surface.radius - off!r} {CAPSULE_HALF_LENGTH!r}" '
            f'pos="{_fmt(surface.point_on_axis)}" quat="{_fmt(q)}" {flags}/>'
        )
    assert type(surface) is Mesh
    V, F = surface.vertices, surface.faces
    faces = " ".join(str(int(i)) for i in F.ravel())
    asset = f'<mesh name="surface" vertex="{_fmt(V)}" face="{faces}"/>'
    pos = -off * surface.normal
    return asset, f'<geom name="surface" type="mesh" mesh="surface" pos="{_fmt(pos)}" {flags}/>'


class SurfaceGeom:
    """The compiled surface geom, re-placed in place for a shift (calibrated tracking)
    and, for a mesh, along the local normal at each control sample.

    Args:
        m: The compiled ``MjModel``. surface: The library's surface. tool_radius: m.
    """

    def __init__(self, m, surface, tool_radius: float):
        from ..surfaces import Mesh

        self.surface, self.r = surface, tool_radius
        self.gid = m.geom("surface").id
        self.moves = type(surface) is Mesh  # re-placed along n(p) at every sample
        if self.moves:
            self._pos0 = self._mesh_origin(m, surface)

    def _mesh_origin(self, m, surface) -> np.ndarray:
        """The geom position that puts MuJoCo's vertices on the surface's (MuJoCo
        re-centres a mesh on its inertial frame and places the geom itself; it
        stores vertices in single precision, ~1e-8 m here); checked vertex by vertex."""
        import mujoco

        g = self.gid
        mid = int(m.geom_dataid[g])
        va, nv = int(m.mesh_vertadr[mid]), int(m.mesh_vertnum[mid])
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        R = d.geom_xmat[g].reshape(3, 3)
        local = np.asarray(m.mesh_vert[va : va + nv], dtype=float) @ R.T  # world axes
        V = surface.vertices
        pos = V.mean(axis=0) - local.mean(axis=0) if nv == len(V) else None
        if pos is not None:
            from scipy.spatial import cKDTree

            gap = float(cKDTree(V).query(local + pos)[0].max())
        if pos is None or gap > 1e-6 * max(1.0, float(np.abs(V).max())):  # float32
            raise ConfigurationError(
                'engine = "mujoco": MuJoCo changed the mesh surface\'s vertices when '
                'compiling it (duplicate or unused vertices?); use engine = "pinocchio"'
            )
        return pos

    def native_spec(self) -> dict | None:
        """What the compiled loop reads to :meth:`place` the geom (``kind``: 0 a plane's
        position, 1 a sphere's or cylinder's size, 2 a mesh's position from ``point``,
        the geom's origin, along the local normal), or ``None`` (another shape)."""
        from ..surfaces import Cylinder, Mesh, Sphere

        s = self.surface
        kind = {Plane: 0, Sphere: 1, Cylinder: 1, Mesh: 2}.get(type(s))
        if kind is None:
            return None
        plane = kind == 0
        if kind == 2:  # (moves: _pos0 is the geom's origin)
            return {
                "kind": 2,
                "geom": int(self.gid),
                "tool_radius": float(self.r),
                "radius": 0.0,
                "rbound_extra": 0.0,
                "point": np.asarray(self._pos0, dtype=float),
                "normal": np.zeros(3),
            }
        return {
            "kind": kind,
            "geom": int(self.gid),
            "tool_radius": float(self.r),
            "radius": 0.0 if plane else float(s.radius),
            "rbound_extra": CAPSULE_HALF_LENGTH if type(s) is Cylinder else 0.0,
            "point": np.asarray(s.point if plane else np.zeros(3), dtype=float),
            "normal": np.asarray(s.normal if plane else np.zeros(3), dtype=float),
        }

    def place(self, m, p: np.ndarray, shift: float) -> None:
        """Set the geom so that MuJoCo's penetration near ``p`` is ``delta - shift``."""
        from ..surfaces import Cylinder, Sphere

        s, off, g = self.surface, self.r + shift, self.gid
        if type(s) is Plane:
            m.geom_pos[g] = s.point - off * s.normal
        elif type(s) in (Sphere, Cylinder):
            m.geom_size[g, 0] = s.radius - off
            if type(s) is Sphere:
                m.geom_rbound[g] = s.radius - off
            else:
                m.geom_rbound[g] = s.radius - off + CAPSULE_HALF_LENGTH
        else:
            x, y, z = float(p[0]), float(p[1]), float(p[2])
            delta, nx, ny, nz = s.local(x, y, z)
            if s.smooth:  # the facets lifted onto the smooth surface on p's normal line
                off -= delta - s.facet_local(x, y, z)[0]
            m.geom_pos[g] = self._pos0 - off * np.array((nx, ny, nz))
