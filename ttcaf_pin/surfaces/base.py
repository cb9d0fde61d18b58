"""The surface family: what every contact surface gives.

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
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["Surface", "tangent_basis"]


def tangent_basis(n: np.ndarray) -> np.ndarray:
    """(3 x 2) orthonormal basis ``t1, t2`` of the plane normal to unit ``n``, ``t1 x t2 = n``.

    ``t1`` starts from the world axis least aligned with ``n`` (the rule of
    :class:`~ttcaf_pin.contact.Plane`).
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
        """Alias of :meth:`closest_point` (the name :class:`~ttcaf_pin.contact.Plane` uses)."""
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
        """The :class:`~ttcaf_pin.contact.Plane` tangent at the closest point to ``p``."""
        from ..contact import Plane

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


def _unit(owner: str, name: str, value) -> np.ndarray:
    """A non-zero 3-vector, normalised."""
    from ..exceptions import ConfigurationError
    from ..validate import vector3

    v = vector3(owner, name, value)
    nrm = float(np.linalg.norm(v))
    if not (nrm > 1e-12 and math.isfinite(nrm)):
        raise ConfigurationError(f"{owner}: {name} must be a non-zero vector, got {v.tolist()}")
    return v / nrm
