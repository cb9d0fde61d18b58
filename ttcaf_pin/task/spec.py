"""The task reference: the point on the surface, the force along its normal (m, N, s).

:class:`TaskReference` turns the desired normal force ``f_d(t) >= 0`` (N) of a
force profile into the reference penetration ``delta_d(t)`` (m) by inverting
the *believed* contact law (``k_nominal`` for a spring) and places the
reference contact point at ``path(t) - n delta_d(t)``, i.e. slightly inside
the surface: in TTCAF, force tracking comes from this reference, the
estimator only cancels the force (docs/theory.md, *The paper's scenario*).
The paths and force profiles it reads are :mod:`ttcaf_pin.paths`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..contact import ContactModel, Plane
from ..estimation.base import TaskHints
from ..paths import projected as proj
from ..paths.base import Path
from ..paths.force import ForceProfile
from ..paths.line import CosinePath
from ..surfaces.base import Surface

__all__ = ["TaskReference"]


@dataclass
class TaskReference:
    """Reference contact point and force in task space.

    Args:
        plane: The contact surface (believed geometry).
        path: Point on the surface over time.
        force: Desired normal force.
        belief: The contact law the controller believes (``k_nominal``): the
            reference penetration is ``delta_d = belief.penetration_for(f_d)``.
        surface: A curved believed surface (:class:`~ttcaf_pin.surfaces.Surface`),
            or ``None`` for the plane. With one, the path is projected onto it
            and the force acts along its local normal (:mod:`ttcaf_pin.paths.projected`);
            ``plane`` is then its nominal tangent plane (what tuning reads).
        follow_normal: The tool axis (3,) when the contact frame's rotation follows
            the local normal along the path (``orientation = "normal"`` on a curved
            surface), else ``None``.
    """

    plane: Plane
    path: Path
    force: ForceProfile
    belief: ContactModel
    surface: Surface | None = None
    follow_normal: np.ndarray | None = None
    #: Why the planner chose what it did where the file left it open (a run warning), or None.
    planning_note: str | None = None

    def __post_init__(self):
        if self.surface is not None and isinstance(self.surface, Plane):
            self.plane, self.surface = self.surface, None  # a plane is the plane case

    @property
    def curved(self) -> bool:
        """The surface is not a plane (the reference projects onto it)."""
        return self.surface is not None

    def normal(self, t: float) -> np.ndarray:
        """The (believed) outward normal the force acts along at ``t`` (3,)."""
        return self.plane.normal if self.surface is None else proj.normal(self, t)

    def normals(self, ts: ArrayLike) -> np.ndarray:
        """:meth:`normal` at every time of ``ts`` (s), ``(len(ts), 3)``."""
        if self.surface is None:
            return np.tile(self.plane.normal, (len(np.asarray(ts).reshape(-1)), 1))
        return proj.normals(self, ts)

    def penetration(self, t: float) -> tuple[float, float, float]:
        """``(delta_d, delta_d_dot, delta_d_ddot)`` at ``t`` (m, m/s, m/s^2).

        Derivatives by the implicit function theorem on ``F(delta) = f_d``:
        ``delta' = f_d' / F'(delta)``, ``delta'' = (f_d'' - F''(delta) delta'^2) / F'(delta)``
        (``F''`` by a central difference of the believed stiffness).
        """
        f, fd, fdd = self.force.value(t), self.force.rate(t), self.force.accel(t)
        if f <= 0.0:
            return 0.0, 0.0, 0.0
        d = self.belief.penetration_for(f)
        k = self.belief.stiffness(d)
        if not (k > 0 and math.isfinite(k)):
            return d, 0.0, 0.0
        dd = fd / k
        h = max(1e-9, 1e-4 * d)
        k2 = (self.belief.stiffness(d + h) - self.belief.stiffness(max(d - h, 0.0))) / (
            d + h - max(d - h, 0.0)
        )
        ddd = (fdd - k2 * dd * dd) / k
        return d, dd, ddd

    def point(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference contact point ``path(t) - n delta_d(t)`` and its two derivatives."""
        if self.surface is not None:
            return proj.point(self, t)
        n = self.plane.normal
        d, dd, ddd = self.penetration(t)
        return (
            self.path.position(t) - n * d,
            self.path.velocity(t) - n * dd,
            self.path.acceleration(t) - n * ddd,
        )

    def penetration_samples(self, ts: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`penetration` at every time of ``ts`` (s): three arrays (m, m/s, m/s^2).

        One array pass for the built-in sine force profile and a constant-stiffness
        belief (spring, Kelvin-Voigt), equal to :meth:`penetration` to rounding
        (tested); any other profile or belief calls :meth:`penetration` per time.
        """
        ts = np.asarray(ts, dtype=float).reshape(-1)
        from ..contact import HuntCrossley, KelvinVoigt, Spring

        if (
            type(self).penetration is not TaskReference.penetration
            or type(self.force) is not ForceProfile
            or type(self.belief) not in (Spring, KelvinVoigt, HuntCrossley)
        ):
            rows = np.array([self.penetration(float(t)) for t in ts]).reshape(-1, 3)
            return rows[:, 0].copy(), rows[:, 1].copy(), rows[:, 2].copy()
        if type(self.belief) is HuntCrossley and self.belief.n != 1.0:
            return self._power_law_samples(ts)
        force, k = self.force, self.belief.k
        wf = 2.0 * math.pi * force.frequency
        s = np.sin(wf * ts)
        on = force.offset + force.amplitude * s > 0.0  # no force, no penetration
        d = np.where(on, force.offset + force.amplitude * s, 0.0) / k
        dd = np.where(on, force.amplitude * wf * np.cos(wf * ts), 0.0) / k
        ddd = np.where(on, -force.amplitude * wf * wf * s, 0.0) / k  # constant k: F'' = 0
        return d, dd, ddd

    def _power_law_samples(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`penetration_samples` for a Hunt-Crossley belief ``f = k delta^n`` (n != 1)
        and the sine profile: :meth:`penetration`'s steps on arrays (its stiffness
        ``n k delta^(n-1)``, the same central difference for ``F''``)."""
        force, b = self.force, self.belief
        k, n = b.k, b.n
        wf = 2.0 * math.pi * force.frequency
        s = np.sin(wf * ts)
        f = force.offset + force.amplitude * s
        fd = force.amplitude * wf * np.cos(wf * ts)
        fdd = -force.amplitude * wf * wf * s
        on = f > 0.0
        d = np.zeros_like(ts)
        d[on] = (f[on] / k) ** (1.0 / n)

        def stiffness(x):
            return n * k * np.maximum(x, 0.0) ** (n - 1.0)

        kd = stiffness(d)
        live = on & (kd > 0.0) & np.isfinite(kd)
        dd, ddd = np.zeros_like(ts), np.zeros_like(ts)
        dl, kl = d[live], kd[live]
        dd[live] = fd[live] / kl
        h = np.maximum(1e-9, 1e-4 * dl)
        lo = np.maximum(dl - h, 0.0)
        k2 = (stiffness(dl + h) - stiffness(lo)) / (dl + h - lo)
        ddd[live] = (fdd[live] - k2 * dd[live] * dd[live]) / kl
        return d, dd, ddd

    def point_samples(self, ts: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`point` at every time of ``ts`` (s): three ``(len(ts), 3)`` arrays
        (m, m/s, m/s^2), what the compiled planner takes.

        One array pass for the built-in plane and cosine path (with
        :meth:`penetration_samples`), equal to :meth:`point` to rounding (tested);
        a subclass, another surface or path calls :meth:`point` once per time.
        """
        ts = np.asarray(ts, dtype=float).reshape(-1)
        if not (
            type(self) is TaskReference
            and type(self.path) is CosinePath
            and type(self.plane) is Plane
        ):
            rows = [self.point(float(t)) for t in ts]
            P, Pd, Pdd = (np.array([r[i] for r in rows]).reshape(-1, 3) for i in range(3))
            return P, Pd, Pdd
        n, path = self.plane.normal, self.path
        d, dd, ddd = self.penetration_samples(ts)
        w = 2.0 * math.pi / path.period
        dp = path.end - path.start
        wt = w * ts
        P = path.start + dp * ((1.0 - np.cos(wt)) / 2.0)[:, None] - n * d[:, None]
        Pd = dp * (w * np.sin(wt) / 2.0)[:, None] - n * dd[:, None]
        Pdd = dp * (w * w * np.cos(wt) / 2.0)[:, None] - n * ddd[:, None]
        return P, Pd, Pdd

    def desired_force(self, t: float) -> np.ndarray:
        """Desired force vector (N, world): the robot pushes along ``-n``."""
        return -self.normal(t) * self.force.value(t)

    def points(self, ts: ArrayLike) -> np.ndarray:
        """The reference contact points of :meth:`point` at every time of ``ts`` (s),
        ``(len(ts), 3)`` (m): one array pass for a logged run."""
        if self.surface is not None:
            return proj.points(self, ts)
        f = self.force.values(ts)
        d = self.belief.penetrations_for(np.where(f > 0.0, f, 0.0))
        return self.path.positions(ts) - d[:, None] * self.plane.normal

    def desired_forces(self, ts: ArrayLike) -> np.ndarray:
        """:meth:`desired_force` at every time of ``ts`` (s), ``(len(ts), 3)`` (N)."""
        if self.surface is not None:
            return -self.force.values(ts)[:, None] * proj.normals(self, ts)
        return -self.force.values(ts)[:, None] * self.plane.normal

    def hints(self, duration: float, samples: int = 2001) -> TaskHints:
        """Magnitudes an estimator may size itself with (largest f_d, delta_d, |delta_d_dot|)."""
        ts = np.linspace(0.0, duration, samples)
        d, dd, _ = self.penetration_samples(ts)
        f = (
            self.force.values(ts)
            if type(self.force) is ForceProfile
            else np.array([self.force.value(t) for t in ts])
        )
        return TaskHints(
            f_max=float(f.max()), delta_max=float(d.max()), delta_dot_max=float(np.abs(dd).max())
        )
