"""The contact force law family: :class:`ContactModel`, what every normal law gives.

A law turns the contact point's penetration ``delta`` (m) and its rate
``delta_dot`` (m/s) into the normal force ``f_n`` (N) the robot applies to the
environment; :meth:`ContactModel.force` adds the optional :class:`Friction`
and gives the world force (N). See :mod:`ttcaf_pin.contact` for the conventions.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from ..exceptions import ConfigurationError, UnknownName
from ..registry import init_params
from ..sim.integrators import INTEGRATORS, oscillator_max_step
from ..surfaces.base import Plane
from ..validate import finite, positive
from .friction import Friction, as_friction

__all__ = ["ContactModel"]


class ContactModel(ABC):
    """A normal contact force law, with optional tangential friction.

    Subclasses set ``name`` (the registry name), validate their parameters in
    ``__init__`` (call ``super().__init__(friction=friction)``) and implement
    :meth:`normal_force`. :meth:`stiffness`, :meth:`damping` and
    :meth:`penetration_for` have generic numerical defaults (finite
    differences, bisection) that built-ins replace with closed forms.

    Args:
        friction: Optional :class:`Friction` (or a number ``mu``, or a dict of
            Friction parameters) composed with the normal law.
    """

    #: Registry name (``"spring"``, ...).
    name: ClassVar[str] = ""
    #: Tangential friction composed with the normal law (``None``: frictionless).
    friction: Friction | None = None

    def __init__(self, friction: Friction | None = None):
        self.friction = as_friction(friction)

    # -------------------------------------------------------------- the law
    @abstractmethod
    def normal_force(self, delta: float, delta_dot: float) -> float:
        """Normal force magnitude ``f_n`` (N) along ``-n``.

        Args:
            delta: Penetration (m), > 0 in contact.
            delta_dot: Penetration rate (m/s), > 0 when pressing further in.

        Returns:
            ``f_n >= 0``; exactly 0 for ``delta <= 0``; never negative (a law
            that would pull, e.g. a damper during fast separation, is clamped at 0).
        """

    def force(
        self, plane: Plane, p: np.ndarray, pdot: np.ndarray
    ) -> tuple[np.ndarray, float, float]:
        """World force the robot applies to the environment at contact point ``p``.

        Args:
            plane: The contact surface (a :class:`Plane` or any
                :class:`~ttcaf_pin.surfaces.Surface`: the penetration and the
                normal are then the local ones at ``p``).
            p: Contact point position, world (3,), m.
            pdot: Contact point velocity, world (3,), m/s.

        Returns:
            ``(f, delta, delta_dot)``: ``f = f_n (-n) + f_t`` (3,) in N, a new
            array; penetration ``delta`` (m) and its rate ``delta_dot`` (m/s).
            ``f`` is zero when ``f_n = 0`` (no contact, or a clamped damper).
        """
        p0, p1, p2 = float(p[0]), float(p[1]), float(p[2])
        v0, v1, v2 = float(pdot[0]), float(pdot[1]), float(pdot[2])
        if type(plane) is Plane:
            nx, ny, nz = plane._n
            delta = plane._d - (p0 * nx + p1 * ny + p2 * nz)
        else:  # any Surface: the local penetration and outward normal at p
            delta, nx, ny, nz = plane.local(p0, p1, p2)
        vn = v0 * nx + v1 * ny + v2 * nz
        delta_dot = -vn
        if delta <= 0.0:
            return np.zeros(3), delta, delta_dot
        fn = self.normal_force(delta, delta_dot)
        if fn <= 0.0:
            return np.zeros(3), delta, delta_dot
        fx, fy, fz = -fn * nx, -fn * ny, -fn * nz
        fr = self.friction
        if fr is not None:
            tx, ty, tz = v0 - vn * nx, v1 - vn * ny, v2 - vn * nz
            speed = math.sqrt(tx * tx + ty * ty + tz * tz)
            if speed > 0.0:
                s = fr.magnitude(fn, speed) / speed
                fx += s * tx
                fy += s * ty
                fz += s * tz
        return np.array((fx, fy, fz)), delta, delta_dot

    # ------------------------------------------------------------ derivatives
    def stiffness(self, delta: float) -> float:
        """``d f_n / d delta`` at ``delta_dot = 0`` (N/m).

        Evaluated on the contact side: for ``delta <= 0`` this is the right
        derivative at 0 (the value that matters when contact begins). The
        default is a one-sided finite difference.
        """
        d = max(float(delta), 0.0)
        h = max(abs(d), 1e-9) * 1e-6
        return (self.normal_force(d + 2 * h, 0.0) - self.normal_force(d + h, 0.0)) / h

    def damping(self, delta: float) -> float:
        """``d f_n / d delta_dot`` at ``delta_dot = 0`` (N s/m), contact side as in stiffness.

        The default is a forward difference on the pressing side.
        """
        d = max(float(delta), 1e-12)
        h = 1e-6
        return (self.normal_force(d, h) - self.normal_force(d, 0.0)) / h

    # --------------------------------------------------------------- inverse
    def penetrations_for(self, f_n: np.ndarray) -> np.ndarray:
        """:meth:`penetration_for` of every force of ``f_n`` (N), as an array (m).

        The built-in laws invert in one array pass; others call
        :meth:`penetration_for` once per force.
        """
        f = np.asarray(f_n, dtype=float)
        inv = getattr(self, "_inverse", None)
        if inv is not None and np.all(np.isfinite(f)) and np.all(f >= 0.0):
            return inv(f)
        return np.array([self.penetration_for(x) for x in f.reshape(-1)]).reshape(f.shape)

    def penetration_for(self, f_n: float) -> float:
        """Static inverse: the ``delta`` (m) with ``normal_force(delta, 0) = f_n``.

        Used by the reference: ``delta_d = penetration_for(f_d)``. ``f_n = 0``
        gives 0. The default brackets the root by doubling and bisects it to
        ~1e-13 relative; it assumes ``normal_force(., 0)`` increases with
        ``delta`` (true for any physical contact law).

        Raises:
            ConfigurationError: ``f_n`` negative or non-finite, or a law that
                never reaches ``f_n`` (saturating).
        """
        f = self._check_force(f_n)
        if f == 0.0:
            return 0.0
        return self._bisect_penetration(f)

    def _check_force(self, f_n) -> float:
        f = finite(f"{type(self).__name__}.penetration_for", "f_n", f_n)
        if f < 0.0:
            raise ConfigurationError(
                f"{type(self).__name__}.penetration_for: a contact cannot pull, "
                f"f_n must be >= 0, got {f_n!r}"
            )
        return f

    def _bisect_penetration(self, f: float) -> float:
        lo, hi = 0.0, 1e-9
        while self.normal_force(hi, 0.0) < f:
            lo, hi = hi, hi * 2.0
            if hi > 1e6:
                raise ConfigurationError(
                    f"{self!r} does not reach f_n = {f:g} N for any penetration up to 1e6 m"
                )
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if self.normal_force(mid, 0.0) < f:
                lo = mid
            else:
                hi = mid
            if hi - lo <= 1e-13 * hi:
                break
        return 0.5 * (lo + hi)

    # ------------------------------------------------------------- stability
    def max_stable_step(
        self,
        m_eff: float,
        delta: float,
        integrator: str = "rk4",
        m_eff_tangential: float | None = None,
    ) -> float:
        """Largest plant step (s) that integrates this contact stably.

        The contact, linearised at penetration ``delta`` (and ``delta_dot = 0``),
        is the oscillator ``m_eff x'' + c x' + k x = 0`` with
        ``k = stiffness(delta)``, ``c = damping(delta)``. An explicit method is
        stable when ``h lambda`` lies in its stability region for both
        eigenvalues ``lambda`` of that oscillator. Undamped
        (``omega = sqrt(k / m_eff)``): RK4 needs ``omega h < 2 sqrt(2) ~ 2.83``,
        semi-implicit (symplectic) Euler ``omega h < 2``, explicit Euler is
        never stable (returns 0). Damping moves the eigenvalues into the left
        half plane: for Runge-Kutta methods the bound is the first exit of the
        ray ``s lambda / |lambda|`` from the region ``|R(z)| <= 1``,
        ``R(z) = sum_j z^j / j!`` (found numerically, exact to ~1e-15); for
        semi-implicit Euler the closed form ``omega h < 2 (sqrt(zeta^2 + 1) - zeta)``,
        ``zeta = c / (2 sqrt(k m_eff))`` (Jury test of its 2 x 2 step matrix).
        So moderate damping lowers the admissible step: a very stiff damper is
        itself a step limit (``h < 2.79 m / c`` for RK4 when over-damped).

        With :class:`Friction`, the regularised Coulomb law adds a tangential
        damper of slope ``mu f_n / v_eps + viscous`` (at ``v_t = 0``, with
        ``f_n = normal_force(delta, 0)``) on the tangential effective mass
        ``m_eff_tangential`` (default ``m_eff``); the result is the smaller of
        the two bounds.

        Pass the largest penetration the run will see (e.g. the largest
        reference penetration): for a law stiffening with ``delta`` (Hunt-
        Crossley) the bound shrinks as ``delta`` grows. Use a margin: this is
        the boundary, not a recommendation (the contact's nonlinearity and the
        arm's own dynamics are not in it).

        Args:
            m_eff: Effective mass of the contact point along ``n`` (kg),
                ``1 / (n^T J M^-1 J^T n)``.
            delta: Penetration (m) at which to linearise.
            integrator: One of :data:`INTEGRATORS`.
            m_eff_tangential: Effective mass for the friction bound (kg).

        Returns:
            The step bound (s); ``inf`` when the law has zero stiffness and
            damping at ``delta`` (and no friction damping).

        Raises:
            ConfigurationError: Non-positive ``m_eff``.
            UnknownName: Unknown ``integrator``.
        """
        m = positive(f"{type(self).__name__}.max_stable_step", "m_eff", m_eff)
        if integrator not in INTEGRATORS:
            raise UnknownName("integrator", integrator, INTEGRATORS)
        d = finite(f"{type(self).__name__}.max_stable_step", "delta", delta)
        k = float(self.stiffness(d))
        c = float(self.damping(d))
        h = oscillator_max_step(m, max(k, 0.0), max(c, 0.0), integrator)
        if self.friction is not None:
            mt = (
                m
                if m_eff_tangential is None
                else positive(
                    f"{type(self).__name__}.max_stable_step", "m_eff_tangential", m_eff_tangential
                )
            )
            ct = self.friction.damping(self.normal_force(max(d, 0.0), 0.0))
            if ct > 0.0:
                h = min(h, oscillator_max_step(mt, 0.0, ct, integrator))
        return h

    # --------------------------------------------------------------- reports
    def _law_params(self) -> dict:
        """Parameters of the normal law (constructor arguments, without friction).

        Default: for each constructor argument ``x``, the attribute ``x`` (when
        it is not a method) or ``_x``. Built-ins override it.
        """
        out = {}
        for pname in init_params(type(self)):
            if pname == "friction":
                continue
            val = getattr(self, pname, None)
            if val is None or callable(val):
                val = getattr(self, "_" + pname, None)
            if val is not None and not callable(val):
                out[pname] = val
        return out

    def params(self) -> dict:
        """Constructor arguments: ``make_contact_model(m.name, **m.params())`` rebuilds ``m``.

        ``friction`` is ``None`` or a dict of :class:`Friction` parameters.
        """
        out = dict(self._law_params())
        out["friction"] = None if self.friction is None else self.friction.params()
        return out

    def __eq__(self, other) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return self.params() == other.params()

    def __hash__(self) -> int:
        return hash((type(self), repr(self)))

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self._law_params().items())
        if self.friction is not None:
            args += (", " if args else "") + f"friction={self.friction!r}"
        return f"{type(self).__name__}({args})"
