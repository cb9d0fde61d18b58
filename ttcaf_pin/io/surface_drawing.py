"""Meshcat geometry of a curved surface, for the animation (:mod:`ttcaf_pin.io.scene`)."""

from __future__ import annotations

import numpy as np

__all__ = ["meshcat_object"]


def _rot_y_to(a: np.ndarray) -> np.ndarray:
    """A rotation taking the y axis onto unit ``a`` (meshcat's cylinders run along y)."""
    y = np.array([0.0, 1.0, 0.0])
    v = np.cross(y, a)
    s, c = float(np.linalg.norm(v)), float(y @ a)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = v / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def meshcat_object(surface, points: np.ndarray, margin: float):
    """``(geometry, 4 x 4 transform)`` drawing ``surface``, or ``None`` for a plane
    (the animation's box). ``points`` (N x 3, m): what must be covered (the traces);
    ``margin`` (m): how far beyond them an unbounded shape (the cylinder) reaches."""
    import meshcat.geometry as mg

    name = getattr(surface, "name", "plane")
    T = np.eye(4)
    if name == "sphere":
        T[:3, 3] = surface.center
        return mg.Sphere(float(surface.radius)), T
    if name == "cylinder":
        a, u = np.asarray(surface.point_on_axis), np.asarray(surface.axis)
        s = (np.asarray(points) - a) @ u if len(points) else np.zeros(1)
        lo, hi = float(s.min()) - margin, float(s.max()) + margin
        T[:3, :3] = _rot_y_to(u)
        T[:3, 3] = a + u * (lo + hi) / 2
        return mg.Cylinder(hi - lo, float(surface.radius)), T
    if name == "mesh":
        V = np.asarray(surface.vertices, dtype=np.float32)
        F = np.asarray(surface.faces, dtype=np.uint32)
        return mg.TriangularMeshGeometry(V, F), T
    return None
