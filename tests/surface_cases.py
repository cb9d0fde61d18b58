"""Curved-surface contact cases generated from each arm's own reach (issue 23).

From the arm's ``table`` geometry of :mod:`generality` (the contact point ``p0``
in reach with the tool along ``+z``, a path of length ``L`` through it along
``t``, the desired force sized from the arm's weakest joint, the contact law
sized for 5 mm at the largest force):

* ``sphere``: radius ``R = 0.25 |p0 - base|`` (the reach), top at ``p0``;
* ``cylinder``: the same radius, axis along ``t`` through ``p0 - R z``;
* ``mesh``: a closed triangle mesh of that sphere (icosphere, 5120 faces,
  written to a temporary STL), contact ``smooth``;

and the meshes of other kinds a user's part may be (``smooth``, ``MESHES``):

* ``wavy``: a closed slab whose top is ``A sin(x / l) sin(y / l)`` about ``p0``
  (``A = 2 mm``, wavelength ``2 pi l = 5 cm``, concave valleys of 32 mm radius;
  2 mm grid), 0.6 L + 2 cm around ``p0``: the polishing part;
* ``coarse``: the sphere as a 320-facet icosphere (17 degrees between facets);
* ``cylmesh``: the cylinder as ``trimesh.creation.cylinder`` (32 sections, long
  thin side facets spanning its length 2 L, sharp rims);
* ``box``: a box whose top face holds the path, one edge 1 cm beyond the circle
  (the path's side), the others a path length away;

and on each a ``circle`` (center ``p0``, radius ``L / 4``, axis ``z``, one and
a half turns per run) or ``waypoints`` (``start``, ``p0 + 0.3 L (z x t)``,
``end``; speed ``1.5 L / duration``, blend ``L / 10``). Sensorless (momentum
observer), every other setting at its default.
"""

from __future__ import annotations

import os
import tempfile

import numpy as np
from generality import case as plane_case

SHAPES = ("sphere", "cylinder", "mesh")
MESHES = ("wavy", "coarse", "cylmesh", "box")
PATHS = ("circle", "waypoints")
ARMS = ("ur5", "panda", "xarm7")


def _frame(z, t):
    """Rotation whose columns are ``t``, ``z x t``, ``z``."""
    return np.column_stack([t, np.cross(z, t), z])


def wavy_plate(
    p0,
    z,
    t,
    half: float,
    amp: float = 2e-3,
    wavelength: float = 0.05,
    spacing: float = 2e-3,
    thickness: float = 0.03,
):
    """A closed slab, top ``amp sin(x / l) sin(y / l)`` about ``p0`` (``x`` along ``t``,
    ``y`` along ``z x t``, ``2 pi l = wavelength``), ``2 half`` wide: a ``trimesh.Trimesh``."""
    import trimesh

    n = int(np.ceil(2 * half / spacing))
    u = np.linspace(-half, half, n + 1)
    X, Y = np.meshgrid(u, u, indexing="ij")
    k = 2 * np.pi / wavelength
    top = np.column_stack(
        [X.ravel(), Y.ravel(), amp * np.sin(k * X.ravel()) * np.sin(k * Y.ravel())]
    )
    bot = top.copy()
    bot[:, 2] = -thickness
    V = np.vstack([top, bot])
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = (
        idx[:-1, :-1].ravel(),
        idx[1:, :-1].ravel(),
        idx[1:, 1:].ravel(),
        idx[:-1, 1:].ravel(),
    )
    m = (n + 1) ** 2
    F = [
        np.column_stack([a, b, c]),
        np.column_stack([a, c, d]),
        np.column_stack([a, c, b]) + m,
        np.column_stack([a, d, c]) + m,
    ]
    ring = np.concatenate([idx[:, 0], idx[-1, 1:], idx[-2::-1, -1], idx[0, -2:0:-1]])
    r2 = np.roll(ring, -1)
    F += [np.column_stack([ring, r2 + m, r2]), np.column_stack([ring, ring + m, r2 + m])]
    tm = trimesh.Trimesh(V @ _frame(z, t).T + p0, np.vstack(F), process=True)
    trimesh.repair.fix_normals(tm)
    return tm


def mesh_part(kind: str, p0, z, t, L: float, R: float):
    """The ``trimesh.Trimesh`` of one of ``MESHES`` (see the module's docstring)."""
    import trimesh

    if kind == "wavy":
        return wavy_plate(p0, z, t, 0.6 * L + 0.02)
    if kind == "coarse":
        tm = trimesh.creation.icosphere(subdivisions=2, radius=R)
        tm.apply_translation(p0 - R * z)
        return tm
    T = np.eye(4)
    T[:3, :3] = _frame(z, t)
    if kind == "cylmesh":  # trimesh's axis is z: along t
        tm = trimesh.creation.cylinder(radius=R, height=2 * L)
        T[:3, :3] = np.column_stack([np.cross(z, t), z, t])
        T[:3, 3] = p0 - R * z
    else:  # box: top at p0, its +y edge 1 cm beyond the circle (radius L / 4)
        ext, th = np.array([3 * L, 2 * L, 0.05]), 0.05
        tm = trimesh.creation.box(ext)
        T[:3, 3] = p0 + _frame(z, t) @ np.array([0.0, L / 4 + 0.01 - L, -th / 2])
    tm.apply_transform(T)
    return tm


def case(arm: str, shape: str, path: str, duration: float, robot=None, smooth: bool = True) -> dict:
    """The scenario dict of one cell (``smooth``: the mesh shapes' contact)."""
    from generality import arm_geometry

    from ttcaf_pin.robot import load_robot

    robot = robot or load_robot(arm)
    d = plane_case(arm, "table", "hunt-crossley", "momentum", robot=robot)
    p0 = np.array(d["surface"]["point"])
    z = np.array(d["surface"]["normal"])
    start, end = np.array(d["task"]["start"]), np.array(d["task"]["end"])
    L = float(np.linalg.norm(end - start))
    t = (end - start) / L
    R = 0.25 * arm_geometry(robot)["reach"]
    if shape == "sphere":
        surf = {"shape": "sphere", "center": (p0 - R * z).tolist(), "radius": R}
    elif shape == "cylinder":
        surf = {"shape": "cylinder", "point": (p0 - R * z).tolist(), "axis": t.tolist(),
                "radius": R}  # fmt: skip
    else:
        import trimesh

        if shape == "mesh":
            tm = trimesh.creation.icosphere(subdivisions=4, radius=R)
            tm.apply_translation(p0 - R * z)
        else:
            tm = mesh_part(shape, p0, z, t, L, R)
        f = os.path.join(tempfile.gettempdir(), f"ttcaf-surface-{arm}-{shape}-{os.getpid()}.stl")
        tm.export(f)
        surf = {"shape": "mesh", "file": f, "smooth": bool(smooth)}
    force = d["task"]["force"]
    if path == "circle":
        task = {"path": "circle", "center": p0.tolist(), "radius": L / 4, "axis": z.tolist(),
                "period": duration / 1.5, "force": force}  # fmt: skip
    else:
        pts = [start, p0 + 0.3 * L * np.cross(z, t), end]
        task = {"path": "waypoints", "points": [[float(x) for x in p] for p in pts],
                "speed": 1.5 * L / duration, "blend": L / 10, "force": force}  # fmt: skip
    d.update(name=f"{arm}-{shape}-{path}", duration=duration, surface=surf, task=task)
    return d
