"""Closed meshes to test and demonstrate with: a solid under a height map.

:func:`height_field_solid` triangulates ``z = top(x, y)`` on a regular grid
and closes it with vertical walls and a flat bottom, so it is watertight and
consistently wound (outward normals), e.g. a wavy plate for polishing.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["height_field_solid", "wavy_plate"]


def height_field_solid(
    top: Callable[[np.ndarray, np.ndarray], np.ndarray],
    size: tuple[float, float],
    n: int = 41,
    depth: float = 0.05,
):
    """A closed ``trimesh.Trimesh``: the height map ``top`` over
    ``[-sx/2, sx/2] x [-sy/2, sy/2]`` (m) on an ``n x n`` grid, ``depth`` (m)
    below its lowest point a flat bottom."""
    import trimesh

    sx, sy = size
    x = np.linspace(-sx / 2, sx / 2, n)
    y = np.linspace(-sy / 2, sy / 2, n)
    X, Y = np.meshgrid(x, y, indexing="ij")
    Z = np.asarray(top(X, Y), dtype=float)
    z0 = float(Z.min()) - depth
    top_v = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    bot_v = np.column_stack([X.ravel(), Y.ravel(), np.full(n * n, z0)])
    V = np.vstack([top_v, bot_v])
    idx = np.arange(n * n).reshape(n, n)
    faces = []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]
            faces += [[a, b, c], [a, c, d]]  # top: counter-clockwise seen from +z
            o = n * n
            faces += [[a + o, c + o, b + o], [a + o, d + o, c + o]]  # bottom: reversed
    ring = list(idx[:, 0]) + list(idx[-1, 1:]) + list(idx[-2::-1, -1]) + list(idx[0, -2:0:-1])
    o = n * n
    for k in range(len(ring)):
        a, b = ring[k], ring[(k + 1) % len(ring)]
        faces += [[a, a + o, b + o], [a, b + o, b]]  # walls
    tm = trimesh.Trimesh(V, np.array(faces), process=True)
    if tm.volume < 0:
        tm.invert()
    return tm


def wavy_plate(size: float = 0.3, amplitude: float = 0.005, wavelength: float = 0.1, n: int = 41):
    """A square plate (m) whose top is ``amplitude sin(2 pi x / l) sin(2 pi y / l)``."""
    k = 2 * np.pi / wavelength
    return height_field_solid(
        lambda X, Y: amplitude * np.sin(k * X) * np.sin(k * Y), (size, size), n=n
    )
