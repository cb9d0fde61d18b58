"""Closed-form surfaces: a sphere and an infinite circular cylinder (contact from outside).

Sphere of center ``c`` and radius ``r``, ``w = p - c``:

    signed distance  |w| - r,     outward normal  w / |w|,     closest point  c + r w / |w|

Cylinder of axis point ``a``, unit axis ``u`` and radius ``r``, ``w = p - a``,
radial part ``w_r = w - (w . u) u``:

    signed distance  |w_r| - r,   outward normal  w_r / |w_r|, closest point  a + (w . u) u + r n

On the center (the axis) the normal is undefined; there the nominal normal is
used (a contact point never gets there: it is ``r`` deep).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..validate import positive, vector3
from .base import Surface, unit_vector

__all__ = ["Sphere", "Cylinder"]


class Sphere(Surface):
    """A sphere touched from outside.

    Args:
        center: Center (3,), m, world.
        radius: Radius (> 0), m.
        nominal: Point whose closest surface point is the nominal tangent plane's
            (default the top, ``center + radius z``).
    """

    name: ClassVar[str] = "sphere"

    def __init__(self, center: ArrayLike, radius: float, nominal: ArrayLike | None = None):
        self.center = vector3("sphere", "center", center)
        self.radius = positive("sphere", "radius", radius)
        self.center.flags.writeable = False
        self._c = tuple(float(x) for x in self.center)
        self._set_nominal(nominal, self.center + np.array([0.0, 0.0, self.radius]))

    def local(self, x, y, z):
        cx, cy, cz = self._c
        wx, wy, wz = x - cx, y - cy, z - cz
        rho = math.sqrt(wx * wx + wy * wy + wz * wz)
        if rho < 1e-15:
            n = self._nominal_normal
            return self.radius, float(n[0]), float(n[1]), float(n[2])
        s = 1.0 / rho
        return self.radius - rho, wx * s, wy * s, wz * s

    def signed_distances(self, P):
        P = np.asarray(P, dtype=float).reshape(-1, 3)
        return np.linalg.norm(P - self.center, axis=1) - self.radius

    def normals(self, P):
        W = np.asarray(P, dtype=float).reshape(-1, 3) - self.center
        rho = np.linalg.norm(W, axis=1)
        out = np.empty_like(W)
        ok = rho >= 1e-15
        out[ok] = W[ok] / rho[ok, None]
        out[~ok] = self._nominal_normal
        return out

    def closest_points(self, P):
        return self.center + self.radius * self.normals(P)

    def native_spec(self) -> dict:
        """``kind``, ``center`` (m), ``radius`` (m) and ``normal`` (the nominal one,
        used at the center) for the compiled plant."""
        return {"kind": "sphere", "center": np.array(self._c), "radius": float(self.radius),
                "normal": np.array(self._nominal_normal, dtype=float)}  # fmt: skip

    def params(self) -> dict:
        out = {"center": self.center.tolist(), "radius": self.radius}
        if self._nominal_arg is not None:
            out["nominal"] = self._nominal_arg.tolist()
        return out


class Cylinder(Surface):
    """An infinite circular cylinder touched from outside.

    Args:
        point: A point of the axis (3,), m, world.
        axis: Axis direction (any non-zero vector; normalised).
        radius: Radius (> 0), m.
        nominal: Point whose closest surface point is the nominal tangent plane's
            (default: on the side nearest world +z).
    """

    name: ClassVar[str] = "cylinder"

    def __init__(
        self, point: ArrayLike, axis: ArrayLike, radius: float, nominal: ArrayLike | None = None
    ):
        self.point_on_axis = vector3("cylinder", "point", point)
        self.axis = unit_vector("cylinder", "axis", axis)
        self.radius = positive("cylinder", "radius", radius)
        for a in (self.point_on_axis, self.axis):
            a.flags.writeable = False
        self._a = tuple(float(x) for x in self.point_on_axis)
        self._u = tuple(float(x) for x in self.axis)
        up = np.array([0.0, 0.0, 1.0]) - self.axis[2] * self.axis
        if np.linalg.norm(up) < 1e-9:  # vertical axis: the +x side
            up = np.array([1.0, 0.0, 0.0]) - self.axis[0] * self.axis
        up /= np.linalg.norm(up)
        self._set_nominal(nominal, self.point_on_axis + self.radius * up)

    def local(self, x, y, z):
        ax, ay, az = self._a
        ux, uy, uz = self._u
        wx, wy, wz = x - ax, y - ay, z - az
        s = wx * ux + wy * uy + wz * uz
        rx, ry, rz = wx - s * ux, wy - s * uy, wz - s * uz
        rho = math.sqrt(rx * rx + ry * ry + rz * rz)
        if rho < 1e-15:
            n = self._nominal_normal
            return self.radius, float(n[0]), float(n[1]), float(n[2])
        k = 1.0 / rho
        return self.radius - rho, rx * k, ry * k, rz * k

    def _radial(self, P):
        W = np.asarray(P, dtype=float).reshape(-1, 3) - self.point_on_axis
        s = W @ self.axis
        return W - s[:, None] * self.axis, s

    def signed_distances(self, P):
        R, _ = self._radial(P)
        return np.linalg.norm(R, axis=1) - self.radius

    def normals(self, P):
        R, _ = self._radial(P)
        rho = np.linalg.norm(R, axis=1)
        out = np.empty_like(R)
        ok = rho >= 1e-15
        out[ok] = R[ok] / rho[ok, None]
        out[~ok] = self._nominal_normal
        return out

    def closest_points(self, P):
        _, s = self._radial(P)
        return self.point_on_axis + s[:, None] * self.axis + self.radius * self.normals(P)

    def native_spec(self) -> dict:
        """``kind``, axis ``point`` (m), unit ``axis``, ``radius`` (m) and ``normal``
        (the nominal one, used on the axis) for the compiled plant."""
        return {"kind": "cylinder", "point": np.array(self._a), "axis": np.array(self._u),
                "radius": float(self.radius),
                "normal": np.array(self._nominal_normal, dtype=float)}  # fmt: skip

    def params(self) -> dict:
        out = {
            "point": self.point_on_axis.tolist(),
            "axis": self.axis.tolist(),
            "radius": self.radius,
        }
        if self._nominal_arg is not None:
            out["nominal"] = self._nominal_arg.tolist()
        return out
