"""A moving surface: any surface translated rigidly along a sine, ``[surface.motion]``.

The truth the plant sees is ``S(t) = S + o(t)``, the surface ``S`` translated by

    o(t) = a sin(2 pi f t),     o'(t) = 2 pi f a cos(2 pi f t)

(``a`` the amplitude vector, m; ``f`` the frequency, Hz). A point ``p`` meets
``S(t)`` where it meets ``S`` at ``p - o(t)``: the signed distance, the closest
point (shifted back by ``o``) and the normal are the base surface's there. The
contact law reads the penetration rate and the sliding velocity relative to the
surface, ``pdot - o'(t)``.

:class:`MovingSurface` holds the time it is evaluated at (:meth:`set_time`);
:class:`MovingPlant` (in :mod:`ttcaf_pin.surfaces.moving_plant`) sets it at every
integration stage. The controller is not told: its belief stays the static
surface, and the online identification (``[identification]``) tracks the
offset. :func:`check_motion` refuses a motion the arm cannot follow.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import ConfigurationError
from ..validate import nonnegative, vector3
from .base import Surface

__all__ = [
    "MovingSurface",
    "MOTION_KEYS",
    "MOTION_KEY_DOCS",
    "motion_from_table",
    "check_motion",
    "motion_limits",
]

#: Keys of ``[surface.motion]`` (kind, required, constraint).
MOTION_KEYS = {
    "amplitude": ("vec3", True, None),
    "frequency": ("number", True, "non-negative"),
}

#: One line per key for the generated key reference.
MOTION_KEY_DOCS = {
    "surface.motion": "The true surface moves rigidly, `p(t) = p + amplitude sin(2 pi frequency "
    "t)`; the controller is not told (the online identification tracks the offset). "
    "The own plant only (compiled for a plane, Python for the other shapes).",
    "surface.motion.amplitude": "Amplitude [ax, ay, az] of the translation [m], world axes.",
    "surface.motion.frequency": "Frequency of the translation [Hz] (>= 0); the peak speed "
    "2 pi f |a| and acceleration (2 pi f)^2 |a| must be within what the arm can follow.",
}


class MovingSurface(Surface):
    """``base`` translated by ``amplitude sin(2 pi frequency t)`` (see the module docstring).

    Args:
        base: The surface at rest (any :class:`Surface` or a
            :class:`~ttcaf_pin.contact.Plane`).
        amplitude: Translation amplitude (3,), m, world.
        frequency: Hz (>= 0).

    The nominal tangent plane is the base's (the surface at ``t = 0``).
    """

    name: ClassVar[str] = "moving"

    def __init__(self, base, amplitude: ArrayLike, frequency: float):
        self.base = base
        self.amplitude = vector3("surface.motion", "amplitude", amplitude)
        self.frequency = nonnegative("surface.motion", "frequency", frequency)
        self.amplitude.flags.writeable = False
        self._a = tuple(float(x) for x in self.amplitude)
        self._w = 2.0 * math.pi * self.frequency
        self._o = (0.0, 0.0, 0.0)
        self._velocity = np.zeros(3)
        self.t = 0.0
        self.set_time(0.0)
        self._nominal_point = np.asarray(base.point, dtype=float)
        self._nominal_normal = np.asarray(base.normal, dtype=float)
        self._tangents = np.asarray(base.tangents, dtype=float)
        self._nominal_arg = None

    # ------------------------------------------------------------ time
    def offset(self, t: float) -> np.ndarray:
        """``o(t)`` (3,), m."""
        return np.asarray(self._a) * math.sin(self._w * t)

    def offset_rate(self, t: float) -> np.ndarray:
        """``o'(t)`` (3,), m/s."""
        return np.asarray(self._a) * (self._w * math.cos(self._w * t))

    def offsets(self, t: ArrayLike) -> np.ndarray:
        """``o(t)`` of every time of ``t`` (N,), (N, 3) m."""
        t = np.asarray(t, dtype=float).reshape(-1)
        return np.sin(self._w * t)[:, None] * np.asarray(self._a)[None, :]

    def set_time(self, t: float) -> None:
        """Evaluate the surface at time ``t`` (s) from now on."""
        self.t = float(t)
        s, c = math.sin(self._w * t), math.cos(self._w * t)
        ax, ay, az = self._a
        self._o = (ax * s, ay * s, az * s)
        w = self._w * c
        v = self._velocity
        v[0], v[1], v[2] = ax * w, ay * w, az * w

    @property
    def angular_frequency(self) -> float:
        """``2 pi f`` (rad/s), the factor of ``t`` in the sine (the compiled plant's)."""
        return self._w

    @property
    def velocity(self) -> np.ndarray:
        """``o'(t)`` (3,) at the current time, m/s (a view, updated in place)."""
        return self._velocity

    def peak_speed(self) -> float:
        """``2 pi f |a|`` (m/s)."""
        return self._w * float(np.linalg.norm(self.amplitude))

    def peak_acceleration(self) -> float:
        """``(2 pi f)^2 |a|`` (m/s^2)."""
        return self._w**2 * float(np.linalg.norm(self.amplitude))

    # ------------------------------------------------------------ geometry at t
    def local(self, x, y, z):
        ox, oy, oz = self._o
        return self.base.local(x - ox, y - oy, z - oz)

    def _shift(self, P):
        return np.asarray(P, dtype=float).reshape(-1, 3) - np.asarray(self._o)

    def signed_distances(self, P):
        return self.base.signed_distances(self._shift(P))

    def closest_points(self, P):
        return self.base.closest_points(self._shift(P)) + np.asarray(self._o)

    def normals(self, P):
        return self.base.normals(self._shift(P))

    def along(self, ts: ArrayLike) -> _Along:
        """The surface at the times ``ts`` (N,), s: an object whose ``normals(P)``,
        ``signed_distances(P)`` and ``closest_points(P)`` evaluate row ``i`` of ``P``
        (N x 3) on the surface at ``ts[i]`` (for the logs of a run)."""
        return _Along(self, ts)

    def params(self) -> dict:
        return {
            "base": self.base,
            "amplitude": self.amplitude.tolist(),
            "frequency": self.frequency,
        }

    def info(self) -> dict:
        out = self.base.info() if hasattr(self.base, "info") else {"shape": "plane"}
        out["motion"] = {"amplitude": self.amplitude.tolist(), "frequency": self.frequency}
        return out

    def with_nominal(self, p):
        return MovingSurface(self.base.with_nominal(p), self.amplitude, self.frequency)

    def __repr__(self) -> str:
        return (
            f"MovingSurface({self.base!r}, amplitude={self.amplitude.tolist()!r}, "
            f"frequency={self.frequency!r})"
        )


class _Along:
    """A :class:`MovingSurface` sampled at the times of a log (see :meth:`MovingSurface.along`)."""

    def __init__(self, surface: MovingSurface, ts: ArrayLike):
        self.base = surface.base
        self.o = surface.offsets(ts)

    def normals(self, P):
        return self.base.normals(np.asarray(P, dtype=float).reshape(-1, 3) - self.o)

    def signed_distances(self, P):
        return self.base.signed_distances(np.asarray(P, dtype=float).reshape(-1, 3) - self.o)

    def closest_points(self, P):
        P = np.asarray(P, dtype=float).reshape(-1, 3)
        return self.base.closest_points(P - self.o) + self.o


def motion_from_table(base, table: dict) -> MovingSurface:
    """The moving surface of a ``[surface.motion]`` table over ``base``.

    Raises:
        ConfigurationError: A missing key or a bad value (the message names it).
    """
    for k in MOTION_KEYS:
        if k not in table:
            raise ConfigurationError(f"surface.motion.{k}: missing required key")
    extra = [k for k in table if k not in MOTION_KEYS]
    if extra:
        raise ConfigurationError(f"surface.motion.{extra[0]}: unknown key")
    return MovingSurface(base, table["amplitude"], table["frequency"])


def check_motion(surface: MovingSurface, max_speed: float, max_acceleration: float) -> None:
    """Refuse a motion faster than the arm can follow.

    Args:
        max_speed: The largest Cartesian speed (m/s) the arm's contact point can
            reach along the motion (its joint velocity limits mapped through the
            Jacobian), with the task's own speed already taken out.
        max_acceleration: The same for the acceleration (m/s^2).

    Raises:
        ConfigurationError: Peak speed or acceleration of the motion above the limit
            (names ``surface.motion.frequency`` and the figures).
    """
    v, a = surface.peak_speed(), surface.peak_acceleration()
    if v > max_speed:
        raise ConfigurationError(
            f"surface.motion.frequency: the surface moves at up to {v:.3g} m/s "
            f"(2 pi f |amplitude|), faster than the arm can follow ({max_speed:.3g} m/s "
            "at the contact from its joint velocity limits); lower the frequency or the amplitude"
        )
    if a > max_acceleration:
        raise ConfigurationError(
            f"surface.motion.frequency: the surface accelerates at up to {a:.3g} m/s^2 "
            f"((2 pi f)^2 |amplitude|), more than the arm can follow ({max_acceleration:.3g} "
            "m/s^2 at the contact from its joint torque limits); lower the frequency or the "
            "amplitude"
        )


def motion_limits(robot, q, surface: MovingSurface) -> tuple[float, float]:
    """``(speed, acceleration)``: the most the contact point of ``robot`` at ``q`` can
    move along the motion's direction ``u = a / |a|`` (m/s, m/s^2).

    Speed: ``sum_i |u^T J_i| vmax_i`` over the joint velocity limits (``inf`` when a
    joint has none); acceleration: ``sum_i |(u^T J M^-1)_i| (tau_max_i - |g_i|)`` over
    the torque limits less what gravity takes (``inf`` when a joint has none). Both
    are upper bounds of what the arm can do: a motion above either cannot be followed.
    """
    a = np.asarray(surface.amplitude, dtype=float)
    na = float(np.linalg.norm(a))
    if na == 0.0:
        return math.inf, math.inf
    u = a / na
    J = robot.frame_jacobian(q)
    row = np.abs(u @ J)
    vmax = np.asarray(robot.model.velocityLimit, dtype=float)
    ok = np.isfinite(vmax) & (vmax > 0)
    speed = float(row @ np.where(ok, vmax, 0.0)) if ok.all() else math.inf
    terms = robot.compute(q, np.zeros(robot.nv))
    w = np.abs(np.linalg.solve(terms.M, J.T @ u))  # |u^T J M^-1| (M symmetric)
    eff = np.asarray(robot.effort_limit, dtype=float)
    if np.all(np.isfinite(eff)):
        acc = float(w @ np.maximum(eff - np.abs(terms.h), 0.0))
    else:
        acc = math.inf
    return speed, acc
