"""The task reference on a curved surface: path points projected, force along the local normal.

For a :class:`~ttcaf_pin.task.spec.TaskReference` whose ``surface`` is not a
plane (the functions here are what its methods call):

    c(t) = closest_point(path(t)),   n(t) = smooth_normal_at(path(t))   (outward)
    p_ref(t) = c(t) - n(t) delta_d(t),   f_d(t) = -n(t) f_d(t)

with ``delta_d = belief.penetration_for(f_d)`` as on a plane. ``smooth_normal_at``
is the surface normal, except on a mesh: there the vertex normals interpolated
(the smooth mesh's own normal; on a faceted mesh at the flat closest point), so
that the reference and the tool's rotation do not jump where the path crosses an
edge between two facets. The derivatives
of ``p_ref`` are fourth-order central differences in time (step ``H``: error
~1e-12 m/s, ~1e-9 m/s^2 from rounding; no derivative of the surface is
needed, so any :class:`~ttcaf_pin.surfaces.Surface` works).

With ``orientation = "normal"`` the contact frame follows the local normal:
``R(t) = normal_rotation(R0, tool_axis, n(t))`` (the smallest rotation of the
start rotation ``R0`` taking the tool axis onto ``-n(t)``), angular velocity
and acceleration by central differences of ``log3`` (rad/s, rad/s^2).
:func:`normal_rotation` is also the rotation a tool holds with
``orientation = "normal"`` on a plane (:func:`~ttcaf_pin.task.ik.target_rotation`).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "H",
    "point",
    "points",
    "normal",
    "normals",
    "normal_rotation",
    "rotation",
    "check_path",
]

#: Time step (s) of the central differences.
H = 1e-3


def _p(task, t: float) -> np.ndarray:
    x = task.path.position(t)
    s = task.surface
    d, nx, ny, nz = s.local(float(x[0]), float(x[1]), float(x[2]))
    f = task.force.value(t)
    dd = task.belief.penetration_for(f) if f > 0.0 else 0.0
    c = np.array((x[0] + d * nx, x[1] + d * ny, x[2] + d * nz))  # the closest point
    return c - dd * s.smooth_normal_at(x)


def point(task, t: float):
    """``(p_ref, p_ref', p_ref'')`` at ``t`` (m, m/s, m/s^2)."""
    h = H
    p2, p1, p0, m1, m2 = (_p(task, t + 2 * h), _p(task, t + h), _p(task, t),
                          _p(task, t - h), _p(task, t - 2 * h))  # fmt: skip
    v = (-p2 + 8.0 * p1 - 8.0 * m1 + m2) / (12.0 * h)
    a = (-p2 + 16.0 * p1 - 30.0 * p0 + 16.0 * m1 - m2) / (12.0 * h * h)
    return p0, v, a


def normal(task, t: float) -> np.ndarray:
    """Outward normal (3,) at the path point of ``t``."""
    return task.surface.smooth_normal_at(task.path.position(t))


def normals(task, ts) -> np.ndarray:
    return task.surface.smooth_normals(task.path.positions(ts))


def points(task, ts) -> np.ndarray:
    P = task.path.positions(ts)
    C, N = task.surface.closest_points(P), task.surface.smooth_normals(P)
    f = task.force.values(ts)
    d = task.belief.penetrations_for(np.where(f > 0.0, f, 0.0))
    return C - d[:, None] * N


def normal_rotation(R_hint, tool_axis, normal) -> np.ndarray:
    """The contact frame's rotation with its approach axis pointing into the surface.

    ``R`` (world from frame) such that ``R tool_axis = -normal`` (the outward
    normal points to the free side, the tool points the other way), chosen
    nearest ``R_hint``: ``R = R_a R_hint`` with ``R_a`` the smallest rotation
    taking ``R_hint tool_axis`` onto ``-normal`` (about their cross product).
    That leaves the spin about the axis to the hint (the posture). Opposite
    vectors (the hint points the tool straight out of the surface) turn by pi
    about the hint's frame axis most orthogonal to the tool axis.
    """
    import pinocchio as pin

    R_hint = np.asarray(R_hint, dtype=float)
    a = R_hint @ (np.asarray(tool_axis, dtype=float) / np.linalg.norm(tool_axis))
    b = -np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    c = float(a @ b)
    axis = np.cross(a, b)
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        if c > 0:
            return R_hint.copy()
        cols = R_hint.T @ a  # tool axis in the hint frame
        k = int(np.argmin(np.abs(cols)))
        axis = R_hint[:, k] - a * float(R_hint[:, k] @ a)
        axis /= np.linalg.norm(axis)
        return pin.AngleAxis(math.pi, axis).matrix() @ R_hint
    return pin.AngleAxis(math.atan2(s, c), axis / s).matrix() @ R_hint


def rotation(task, t: float, R0: np.ndarray, tool_axis: np.ndarray):
    """``(R, omega, alpha)``: the rotation following the normal at ``t``, its world
    angular velocity (rad/s) and acceleration (rad/s^2)."""
    import pinocchio as pin

    def R(s):
        return normal_rotation(R0, tool_axis, normal(task, s))

    def w(s):
        return pin.log3(R(s + H) @ R(s - H).T) / (2.0 * H)

    return R(t), w(t), (w(t + H) - w(t - H)) / (2.0 * H)


def check_path(task, duration: float, samples: int = 2001) -> str | None:
    """Why the projected path is not usable (it leaves the surface), or ``None``.

    The projection must move continuously with the path: between neighbouring
    samples the projected point may not move more than ``3 |dp| + 1 mm`` and the
    normal may not turn more than 30 degrees (a jump means the path crossed the
    surface's medial axis: left it, or crossed a sharp edge of a mesh).
    """
    ts = np.linspace(0.0, float(duration), samples)
    P = task.path.positions(ts)
    C, N = task.surface.closest_points(P), task.surface.normals(P)
    dP = np.linalg.norm(np.diff(P, axis=0), axis=1)
    dC = np.linalg.norm(np.diff(C, axis=0), axis=1)
    cos = np.einsum("ij,ij->i", N[1:], N[:-1])
    bad = (dC > 3.0 * dP + 1e-3) | (cos < np.cos(np.radians(30.0)))
    if bad.any():
        k = int(np.argmax(bad))
        return (
            f"the path leaves the surface near t = {ts[k]:.3f} s: its closest surface point "
            f"jumps from {np.round(C[k], 4).tolist()} to {np.round(C[k + 1], 4).tolist()}"
        )
    return None
