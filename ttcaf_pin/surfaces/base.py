"""The surface family: what every contact surface gives, and the plane.

A :class:`Surface` is the environment's boundary, a closed set with an
**outside** (the free side, where the robot is). For a point ``p`` (m, world):

- ``signed_distance(p)``: ``> 0`` outside, ``< 0`` inside (m);
- ``closest_point(p)``: the nearest point of the boundary (m);
- ``normal_at(p)``: the unit **outward** normal that the contact force acts
  along, the gradient of the signed distance at ``p`` (for a point on the
  boundary, the surface normal there).

The penetration of the contact laws is ``delta = -signed_distance(p)`` (> 0 in
contact). :meth:`Surface.local` gives ``(delta, nx, ny, nz)`` as plain floats
with no array allocated (the plant calls it a few times per integration
step); ``signed_distances``, ``closest_points`` and ``normals`` are the
vectorised forms for planning and logs (``(N, 3)`` in, ``(N,)`` or ``(N, 3)`` out).

Every surface also carries a **nominal tangent plane** (``point``, ``normal``,
``tangents``): the tangent plane at its nominal point (the closest point to
``nominal`` given at construction, by default a point of the shape chosen by
the class). Code written for a single plane (gain tuning, effective mass of
the arm along the contact normal, a step-size estimate) reads that plane;
``penetration(p)`` is always the true local penetration.

:class:`Plane` (a point and a unit outward normal) is the family's simplest
member and the type of every nominal tangent plane (:meth:`Surface.tangent_plane`),
so it lives here with the base class (``ttcaf_pin.contact.Plane`` is the same class).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import ConfigurationError
from ..validate import vector3

__all__ = ["Surface", "Plane", "tangent_basis", "unit_vector"]

_NORMAL_TOL = 1e-6


def tangent_basis(n: np.ndarray) -> np.ndarray:
    """(3 x 2) orthonormal basis ``t1, t2`` of the plane normal to unit ``n``, ``t1 x t2 = n``.

    ``t1`` starts from the world axis least aligned with ``n`` (the rule of
    :class:`Plane`).
    """
    a = np.zeros(3)
    a[int(np.argmin(np.abs(n)))] = 1.0
    t1 = np.cross(a, n)
    t1 /= np.linalg.norm(t1)
    return np.column_stack([t1, np.cross(n, t1)])


class Surface(ABC):
    """A contact surface (see the module docstring for the conventions).

    Subclasses set ``name`` (the registry name), implement :meth:`local`,
    :meth:`closest_points`, :meth:`normals`, :meth:`signed_distances` and
    :meth:`params`, and call :meth:`_set_nominal` at the end of ``__init__``.
    """

    #: Registry name (``"plane"``, ``"sphere"``, ...).
    name: ClassVar[str] = ""

    # ------------------------------------------------------------ per point
    @abstractmethod
    def local(self, x: float, y: float, z: float) -> tuple[float, float, float, float]:
        """``(delta, nx, ny, nz)`` at the point ``(x, y, z)`` (m): penetration
        ``delta = -signed_distance`` (m) and the unit outward normal, plain floats."""

    def signed_distance(self, p: ArrayLike) -> float:
        """Signed distance of ``p`` (m): > 0 outside, < 0 inside."""
        return -self.local(float(p[0]), float(p[1]), float(p[2]))[0]

    def penetration(self, p: ArrayLike) -> float:
        """``delta = -signed_distance(p)`` (m): > 0 inside the environment."""
        return self.local(float(p[0]), float(p[1]), float(p[2]))[0]

    def normal_at(self, p: ArrayLike) -> np.ndarray:
        """Unit outward normal (3,) at ``p`` (the direction of the contact force's reaction)."""
        _, nx, ny, nz = self.local(float(p[0]), float(p[1]), float(p[2]))
        return np.array((nx, ny, nz))

    def closest_point(self, p: ArrayLike) -> np.ndarray:
        """Nearest boundary point (3,) to ``p`` (m): ``p + delta n``."""
        d, nx, ny, nz = self.local(float(p[0]), float(p[1]), float(p[2]))
        return np.asarray(p, dtype=float) + d * np.array((nx, ny, nz))

    def project(self, p: ArrayLike) -> np.ndarray:
        """Alias of :meth:`closest_point` (the name :class:`Plane` uses)."""
        return self.closest_point(p)

    def penetration_rate(self, pdot: ArrayLike) -> float:
        """``-pdot . n`` along the **nominal** normal (m/s); the local rate is
        ``-pdot . normal_at(p)``."""
        n = self._nominal_normal
        return -float(np.asarray(pdot, dtype=float) @ n)

    def tangential_velocity(self, pdot: ArrayLike) -> np.ndarray:
        """Sliding velocity along the nominal tangent plane (3,), m/s."""
        pdot = np.asarray(pdot, dtype=float)
        n = self._nominal_normal
        return pdot - float(pdot @ n) * n

    def smooth_normal_at(self, p: ArrayLike) -> np.ndarray:
        """The normal the task reference uses at ``p`` (3,): :meth:`normal_at`, except
        on a faceted surface (a mesh), where it is interpolated to be continuous."""
        return self.normal_at(p)

    def smooth_normals(self, P: ArrayLike) -> np.ndarray:
        """:meth:`smooth_normal_at` of every row of ``P``, (N, 3)."""
        return self.normals(P)

    # ------------------------------------------------------------ vectorised
    @abstractmethod
    def signed_distances(self, P: ArrayLike) -> np.ndarray:
        """:meth:`signed_distance` of every row of ``P`` (N x 3), (N,) m."""

    @abstractmethod
    def closest_points(self, P: ArrayLike) -> np.ndarray:
        """:meth:`closest_point` of every row of ``P`` (N x 3), (N, 3) m."""

    @abstractmethod
    def normals(self, P: ArrayLike) -> np.ndarray:
        """:meth:`normal_at` of every row of ``P`` (N x 3), (N, 3)."""

    # ------------------------------------------------------------ compiled path
    def native_spec(self) -> dict | None:
        """What the compiled plant (:mod:`ttcaf_pin.native`) needs to evaluate
        :meth:`local` itself: a dict with ``"kind"`` and the shape's numbers, or
        ``None`` when the shape has no compiled form (the run then takes the Python
        path). Only the built-in shapes have one; a subclass that changes
        :meth:`local` must not inherit it (the compiled loop checks the type)."""
        return None

    # ------------------------------------------------------------ reports
    @abstractmethod
    def params(self) -> dict:
        """Constructor arguments (JSON-able): ``type(s)(**s.params())`` rebuilds ``s``."""

    def info(self) -> dict:
        """``{"shape": name, **params}`` for ``metrics.json``."""
        out = {"shape": self.name}
        for k, v in self.params().items():
            out[k] = v.tolist() if isinstance(v, np.ndarray) else v
        return out

    # ------------------------------------------------------------ nominal plane
    def _set_nominal(self, nominal: ArrayLike | None, default: ArrayLike) -> None:
        q = np.asarray(default if nominal is None else nominal, dtype=float).reshape(3)
        self._nominal_arg = None if nominal is None else q.copy()
        c = self.closest_point(q)
        n = self.normal_at(q if self.signed_distance(q) != 0.0 else q + 1e-9 * self.normal_at(c))
        n = n / np.linalg.norm(n)
        tangents = tangent_basis(n)
        for arr in (c, n, tangents):
            arr.flags.writeable = False
        self._nominal_point, self._nominal_normal, self._tangents = c, n, tangents

    @property
    def point(self) -> np.ndarray:
        """The nominal tangent plane's point (3,), m (read-only)."""
        return self._nominal_point

    @property
    def normal(self) -> np.ndarray:
        """The nominal tangent plane's unit outward normal (3,) (read-only)."""
        return self._nominal_normal

    @property
    def tangents(self) -> np.ndarray:
        """(3 x 2) tangent basis of the nominal plane (read-only)."""
        return self._tangents

    def tangent_plane(self, p: ArrayLike):
        """The :class:`Plane` tangent at the closest point to ``p``."""
        return Plane(self.closest_point(p), self.normal_at(p))

    def with_nominal(self, p: ArrayLike) -> Surface:
        """A copy whose nominal tangent plane is the one at the closest point to ``p``."""
        kw = self.params()
        kw["nominal"] = np.asarray(p, dtype=float).tolist()
        return type(self)(**kw)

    def __eq__(self, other) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return repr(self) == repr(other)

    def __hash__(self) -> int:
        return hash(repr(self))

    def __repr__(self) -> str:
        args = ", ".join(
            f"{k}={(v.tolist() if isinstance(v, np.ndarray) else v)!r}"
            for k, v in self.params().items()
        )
        return f"{type(self).__name__}({args})"


def unit_vector(owner: str, name: str, value) -> np.ndarray:
    """``value`` (a non-zero 3-vector) normalised; ``owner``, ``name``: for the error message.

    Raises:
        ConfigurationError: Not 3 finite numbers, or (near) zero.
    """
    v = vector3(owner, name, value)
    nrm = float(np.linalg.norm(v))
    if not (nrm > 1e-12 and math.isfinite(nrm)):
        raise ConfigurationError(f"{owner}: {name} must be a non-zero vector, got {v.tolist()}")
    return v / nrm


#: Old name of :func:`unit_vector` (``ttcaf_pin.paths.curves`` imports it until it moves).
_unit = unit_vector


# ----------------------------------------------------------------------- plane
class Plane(Surface):
    """A contact plane: a point ``p0`` (m) and a unit outward normal ``n``.

    The normal points to the free side (towards the robot); a contact point
    ``p`` is inside the environment when ``delta = (p0 - p) . n > 0``.

    Args:
        point: A point of the plane, world (3,), m.
        normal: Unit outward normal, world (3,). Not normalised for you: a
            normal whose norm differs from 1 by more than 1e-6 is an error
            (it usually means a typo in a scenario).

    Attributes:
        point: ``p0`` (3,), read-only.
        normal: ``n`` (3,), read-only.
        tangents: (3 x 2) orthonormal basis of the plane, columns ``t1, t2``
            with ``t1 x t2 = n`` (right-handed), read-only.

    Raises:
        ConfigurationError: Wrong size, non-finite values or a non-unit normal.
    """

    name = "plane"

    def __init__(self, point: ArrayLike, normal: ArrayLike):
        p0 = vector3("Plane", "point", point)
        n = vector3("Plane", "normal", normal)
        norm = float(np.linalg.norm(n))
        if abs(norm - 1.0) > _NORMAL_TOL:
            raise ConfigurationError(
                f"Plane: normal must be a unit vector (| |n| - 1 | <= {_NORMAL_TOL:g}), "
                f"got {n.tolist()} with norm {norm:.9g}"
            )
        # Tangent basis: start from the world axis least aligned with n.
        a = np.zeros(3)
        a[int(np.argmin(np.abs(n)))] = 1.0
        t1 = np.cross(a, n)
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
        tangents = np.column_stack([t1, t2])
        for arr in (p0, n, tangents):
            arr.flags.writeable = False
        self._point, self._normal, self._tangents = p0, n, tangents
        # Plain floats for the hot path.
        self._n = (float(n[0]), float(n[1]), float(n[2]))
        self._d = float(p0 @ n)

    @property
    def point(self) -> np.ndarray:
        """``p0`` (3,), m (read-only)."""
        return self._point

    @property
    def normal(self) -> np.ndarray:
        """Unit outward normal ``n`` (3,) (read-only)."""
        return self._normal

    @property
    def tangents(self) -> np.ndarray:
        """Orthonormal tangent basis (3 x 2), ``t1 x t2 = n`` (read-only)."""
        return self._tangents

    def penetration(self, p: ArrayLike) -> float:
        """``delta = (p0 - p) . n`` (m): > 0 inside the environment."""
        nx, ny, nz = self._n
        return self._d - (float(p[0]) * nx + float(p[1]) * ny + float(p[2]) * nz)

    def penetration_rate(self, pdot: ArrayLike) -> float:
        """``delta_dot = -pdot . n`` (m/s): > 0 when moving into the environment."""
        nx, ny, nz = self._n
        return -(float(pdot[0]) * nx + float(pdot[1]) * ny + float(pdot[2]) * nz)

    def tangential_velocity(self, pdot: ArrayLike) -> np.ndarray:
        """Sliding velocity ``pdot - (pdot . n) n`` (3,), m/s."""
        pdot = np.asarray(pdot, dtype=float)
        return pdot - float(pdot @ self._normal) * self._normal

    def project(self, p: ArrayLike) -> np.ndarray:
        """Closest point of the plane to ``p`` (3,), m."""
        p = np.asarray(p, dtype=float)
        return p + self.penetration(p) * self._normal

    def native_spec(self) -> dict:
        """``kind``, ``plane_d = p0 . n`` (m) and ``normal`` for the compiled plant."""
        return {"kind": "plane", "plane_d": self._d, "normal": np.array(self._n)}

    # the Surface interface (ttcaf_pin.surfaces): a plane is its own tangent plane
    def local(self, x, y, z):
        nx, ny, nz = self._n
        return self._d - (x * nx + y * ny + z * nz), nx, ny, nz

    def signed_distances(self, P) -> np.ndarray:
        return np.asarray(P, dtype=float).reshape(-1, 3) @ self._normal - self._d

    def closest_points(self, P) -> np.ndarray:
        P = np.asarray(P, dtype=float).reshape(-1, 3)
        return P - self.signed_distances(P)[:, None] * self._normal

    def normals(self, P) -> np.ndarray:
        return np.tile(self._normal, (np.asarray(P).reshape(-1, 3).shape[0], 1))

    def normal_at(self, p) -> np.ndarray:
        return self._normal.copy()

    def closest_point(self, p) -> np.ndarray:
        return self.project(p)

    def params(self) -> dict:
        return {"point": self._point.tolist(), "normal": self._normal.tolist()}

    def with_nominal(self, p) -> Plane:
        return self

    def __eq__(self, other) -> bool:
        if not isinstance(other, Plane):
            return NotImplemented
        return bool(np.all(self._point == other._point) and np.all(self._normal == other._normal))

    def __hash__(self) -> int:
        return hash((tuple(self._point), self._n))

    def __repr__(self) -> str:
        return f"Plane(point={self._point.tolist()}, normal={self._normal.tolist()})"
