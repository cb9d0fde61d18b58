"""A circle and blended waypoints, each with a smooth start.

**Speed ramp.** Both start at rest: the path speed rises as
``v (1 - cos(pi t / T_r)) / 2`` over the ramp time ``T_r`` (continuous
acceleration, peak tangential acceleration ``v pi / (2 T_r)``), then cruises
at ``v``; an open waypoint path slows down the same way and stops at its last
point (and stays there).

**Circle** (center ``c``, radius ``r``, unit axis ``a``, period ``T``): the
angle ``phi(t)`` follows the ramp with ``omega = 2 pi / T``;
``p = c + r (cos phi u + sin phi (a x u))`` with ``u`` the first tangent of
:func:`~ttcaf_pin.surfaces.tangent_basis` (``a``), or the direction towards
``start`` when given. Default ``T_r = T / 4``.

**Waypoints**: the polyline through the points with every inner corner (every
corner when ``closed``) replaced by the circular arc tangent to both segments
whose tangent points lie ``blend`` (m) from the corner (at most half of the
shorter segment); traversed by arc length at the cruise speed
``v = min(speed, sqrt(acceleration rho_min))`` (``rho_min``: the smallest arc
radius, so the centripetal acceleration ``v^2 / rho`` stays within
``acceleration``), ramp time ``T_r = v pi / (2 acceleration)``. Default
``acceleration``: ``speed^2 / rho_min`` (the speed and blend asked for set it).
A closed path starts where the first corner's arc ends (on the first segment)
and loops forever.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ..exceptions import ConfigurationError
from ..validate import nonnegative, positive, vector3
from .base import Path

__all__ = ["Circle", "Waypoints", "SpeedRamp"]


class SpeedRamp:
    """Arc length ``s(t)`` of a start (and, for a finite ``length``, a stop) at speed ``v``.

    Args:
        v: Cruise speed (> 0), units of ``s`` per s.
        ramp: Ramp time ``T_r`` (>= 0), s.
        length: Total length (``inf``: never stops).
    """

    def __init__(self, v: float, ramp: float, length: float = math.inf):
        self.v, self.T, self.L = float(v), float(ramp), float(length)
        self.t_stop = math.inf
        if math.isfinite(self.L):
            if self.v * self.T > self.L:  # too short to reach v: lower v (same acceleration)
                a = self.v * math.pi / (2 * self.T) if self.T > 0 else math.inf
                self.v = math.sqrt(2 * a * self.L / math.pi)
                self.T = self.v * math.pi / (2 * a)
            self.t_stop = self.L / self.v + self.T if self.v > 0 else 0.0

    def __call__(self, t: float) -> tuple[float, float, float]:
        """``(s, s', s'')`` at ``t`` (s)."""
        v, T = self.v, self.T
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        if t < T:
            w = math.pi / T
            return (0.5 * v * (t - math.sin(w * t) / w), 0.5 * v * (1 - math.cos(w * t)),
                    0.5 * v * w * math.sin(w * t))  # fmt: skip
        t_down = self.t_stop - T
        if t < t_down:
            return 0.5 * v * T + v * (t - T), v, 0.0
        if t < self.t_stop:
            tau, w = t - t_down, math.pi / T
            s_d = 0.5 * v * T + v * (t_down - T)
            s = s_d + 0.5 * v * (tau + math.sin(w * tau) / w)
            return s, 0.5 * v * (1 + math.cos(w * tau)), -0.5 * v * w * math.sin(w * tau)
        return self.L, 0.0, 0.0


class Circle(Path):
    """A circle traversed at constant angular speed after a smooth start.

    Args:
        center: Center (3,), m.
        radius: Radius (> 0), m.
        axis: Normal of the circle's plane (non-zero; normalised); the motion is
            counter-clockwise about it.
        period: Time of one turn at cruise (> 0), s.
        ramp: Start ramp time (>= 0), s; default ``period / 4``.
        start: A point giving the start direction from the center (optional).
    """

    name: ClassVar[str] = "circle"

    def __init__(self, center, radius, axis=(0.0, 0.0, 1.0), period=8.0, ramp=None, start=None):
        from ..surfaces.base import tangent_basis, unit_vector

        self.center = vector3("circle", "center", center)
        self.radius = positive("circle", "radius", radius)
        self.axis = unit_vector("circle", "axis", axis)
        self.period = positive("circle", "period", period)
        self.ramp = self.period / 4 if ramp is None else nonnegative("circle", "ramp", ramp)
        if start is None:
            u = tangent_basis(self.axis)[:, 0]
        else:
            w = vector3("circle", "start", start) - self.center
            w -= float(w @ self.axis) * self.axis
            if np.linalg.norm(w) < 1e-12:
                raise ConfigurationError("circle: start must not lie on the axis")
            u = w / np.linalg.norm(w)
        self.start = None if start is None else np.asarray(start, dtype=float)
        self._u, self._v = u, np.cross(self.axis, u)
        self._phase = SpeedRamp(2 * math.pi / self.period, self.ramp)

    def _at(self, t):
        phi, w, al = self._phase(t)
        c, s = math.cos(phi), math.sin(phi)
        e = c * self._u + s * self._v  # radial
        d = -s * self._u + c * self._v  # tangent
        return e, d, w, al

    def position(self, t):
        e, _, _, _ = self._at(t)
        return self.center + self.radius * e

    def velocity(self, t):
        _, d, w, _ = self._at(t)
        return self.radius * w * d

    def acceleration(self, t):
        e, d, w, al = self._at(t)
        return self.radius * (al * d - w * w * e)

    def positions(self, ts):
        ts = np.asarray(ts, dtype=float).reshape(-1)
        phi = np.array([self._phase(float(t))[0] for t in ts])
        return self.center + self.radius * (np.cos(phi)[:, None] * self._u
                                            + np.sin(phi)[:, None] * self._v)  # fmt: skip

    def params(self) -> dict:
        out = {"center": self.center.tolist(), "radius": self.radius,
               "axis": self.axis.tolist(), "period": self.period, "ramp": self.ramp}  # fmt: skip
        if self.start is not None:
            out["start"] = self.start.tolist()
        return out


class Waypoints(Path):
    """Straight segments through waypoints, corners blended by arcs, bounded speed and acceleration.

    Args:
        points: At least 2 points (N x 3), m.
        speed: Cruise speed (> 0), m/s.
        blend: Distance of the blend arcs' tangent points from each corner (>= 0), m.
        closed: Loop back to the first point and go round forever.
        acceleration: Bound on the path acceleration (> 0), m/s^2 (see the module doc).

    Raises:
        ConfigurationError: Fewer than 2 points, repeated consecutive points, bad numbers.
    """

    name: ClassVar[str] = "waypoints"

    def __init__(self, points, speed=0.05, blend=0.01, closed=False, acceleration=None):
        try:
            P = np.asarray(points, dtype=float)
        except (TypeError, ValueError):
            raise ConfigurationError(
                f"waypoints: points must be [[x, y, z], ...], got {points!r}"
            ) from None
        if P.ndim != 2 or P.shape[1] != 3 or not np.all(np.isfinite(P)):
            raise ConfigurationError(f"waypoints: points must be [[x, y, z], ...], got {points!r}")
        if len(P) < 2:
            raise ConfigurationError(f"waypoints: need at least 2 points, got {len(P)}")
        self.points = P
        self.speed = positive("waypoints", "speed", speed)
        self.blend = nonnegative("waypoints", "blend", blend)
        self.closed = bool(closed)
        pts = list(P) + ([P[0]] if self.closed else [])
        seg = np.diff(np.array(pts), axis=0)
        lens = np.linalg.norm(seg, axis=1)
        if np.any(lens < 1e-9):
            i = int(np.argmin(lens))
            raise ConfigurationError(f"waypoints: points {i} and {i + 1} coincide")
        dirs = seg / lens[:, None]
        m = len(seg)
        corners = range(m) if self.closed else range(1, m)  # corner k: between seg k-1 and k
        pieces_in = {}  # corner k -> (tangent point in, tangent point out, arc data)
        rho_min = math.inf
        for k in corners:
            d0, d1 = dirs[k - 1], dirs[k]
            cos_t = float(np.clip(d0 @ d1, -1.0, 1.0))
            turn = math.acos(cos_t)
            b = min(self.blend, 0.5 * lens[k - 1], 0.5 * lens[k])
            if turn < 1e-9 or b <= 0.0:
                continue
            if math.pi - turn < 1e-6:
                raise ConfigurationError(f"waypoints: the path reverses at point {k % len(P)}; "
                                         "add a point to turn round")  # fmt: skip
            corner = np.array(pts[k])
            rho = b / math.tan(turn / 2)
            a_in, a_out = corner - b * d0, corner + b * d1
            nrm = d1 - cos_t * d0
            nrm /= np.linalg.norm(nrm)  # normal to d0, towards the arc's center
            center = a_in + rho * nrm
            pieces_in[k] = (a_in, a_out, center, rho, turn, d0)
            rho_min = min(rho_min, rho)
        self.max_acceleration = (
            positive("waypoints", "acceleration", acceleration) if acceleration is not None
            else (self.speed**2 / rho_min if math.isfinite(rho_min) else 10.0 * self.speed)
        )  # fmt: skip
        # pieces: ("line", p0, dir, length) | ("arc", center, e0, d0, rho, angle)
        pieces = []
        start_k = 0
        cur = np.array(pts[0])
        if self.closed and 0 in pieces_in:
            cur = pieces_in[0][1]
        for k in range(start_k, m):
            end = np.array(pts[k + 1])
            nxt = (k + 1) % m if self.closed else k + 1
            if nxt in pieces_in and (self.closed or k + 1 < m):
                end = pieces_in[nxt][0]
            L = float(np.linalg.norm(end - cur))
            if L > 1e-12:
                pieces.append(("line", cur, dirs[k], L))
            if nxt in pieces_in and (self.closed or k + 1 < m):
                a_in, a_out, center, rho, turn, d_in = pieces_in[nxt]
                pieces.append(("arc", center, a_in - center, d_in, rho, turn))
                cur = a_out
            else:
                cur = end
        self._pieces = pieces
        self._starts = np.cumsum([0.0] + [self._len(p) for p in pieces])
        self.length = float(self._starts[-1])
        v = min(self.speed, math.sqrt(self.max_acceleration * rho_min)) if math.isfinite(rho_min) \
            else self.speed  # fmt: skip
        ramp = v * math.pi / (2 * self.max_acceleration)
        self._s = SpeedRamp(v, ramp, math.inf if self.closed else self.length)
        self.cruise_speed = self._s.v

    @staticmethod
    def _len(p) -> float:
        return p[3] if p[0] == "line" else p[4] * p[5]

    def _geom(self, s: float):
        """``(gamma, gamma', gamma'')`` at arc length ``s`` (m, -, 1/m)."""
        if self.closed:
            s = s % self.length
        s = min(max(s, 0.0), self.length)
        i = int(np.searchsorted(self._starts, s, side="right")) - 1
        i = min(max(i, 0), len(self._pieces) - 1)
        p = self._pieces[i]
        u = s - self._starts[i]
        if p[0] == "line":
            return p[1] + u * p[2], p[2], np.zeros(3)
        _, c, e0, d0, rho, _ = p
        e0n = e0 / rho  # from the center to the arc start (unit)
        th = u / rho
        ct, st = math.cos(th), math.sin(th)
        e = ct * e0n + st * d0
        d = -st * e0n + ct * d0
        return c + rho * e, d, -e / rho

    def position(self, t):
        s, _, _ = self._s(t)
        return self._geom(s)[0]

    def velocity(self, t):
        s, sd, _ = self._s(t)
        return self._geom(s)[1] * sd

    def acceleration(self, t):
        s, sd, sdd = self._s(t)
        _, d, k = self._geom(s)
        return k * sd * sd + d * sdd

    def params(self) -> dict:
        return {"points": self.points.tolist(), "speed": self.speed, "blend": self.blend,
                "closed": self.closed, "acceleration": self.max_acceleration}  # fmt: skip
