"""Contact planes and pluggable contact force laws.

A :class:`Plane` is the environment's surface: a point ``p0`` and a unit
**outward** normal ``n`` (towards the free side, i.e. towards the robot).
A :class:`ContactModel` turns the contact point's position and velocity into
the force **the robot applies to the environment** (convention (1'), docs/theory.md):

    delta     = (p0 - p) . n          penetration (m), > 0 in contact
    delta_dot = -pdot . n             penetration rate (m/s)
    f         = f_n(delta, delta_dot) (-n) + f_t          (N, world axes)

The normal law ``f_n`` is what a subclass implements (:meth:`ContactModel.normal_force`);
it is zero out of contact and never pulls. Any normal law composes with an
optional regularised Coulomb + viscous :class:`Friction` that gives ``f_t``.

Built-in laws, by registry name (:data:`CONTACT_MODELS`):

- ``"spring"``: :class:`Spring`, ``k delta`` (the paper's beam);
- ``"kelvin-voigt"``: :class:`KelvinVoigt`, ``k delta + b delta_dot``, clamped at 0;
- ``"hunt-crossley"``: :class:`HuntCrossley`, ``k delta^n (1 + 1.5 c delta_dot)``, clamped at 0.

A user law subclasses :class:`ContactModel`, sets ``name``, implements
``normal_force`` (and, optionally, ``stiffness``/``damping``/``penetration_for``
in closed form) and registers itself with :func:`register_contact_model`;
:func:`make_contact_model` then builds it by name (see ``examples/custom_contact.py``).

Stiff contacts need small plant steps: :meth:`ContactModel.max_stable_step`
gives the largest step an explicit integrator can take on the linearised
contact oscillator, roughly ``dt < 2.83 / sqrt(k / m_eff)`` for RK4.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any, ClassVar, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from .exceptions import ConfigurationError, UnknownName
from .integrators import INTEGRATORS, oscillator_max_step
from .registry import Registry, init_params
from .surfaces import SURFACES
from .surfaces.base import Surface
from .validate import finite, nonnegative, positive, vector3

__all__ = [
    "Plane",
    "Friction",
    "ContactModel",
    "Spring",
    "KelvinVoigt",
    "HuntCrossley",
    "CONTACT_MODELS",
    "INTEGRATORS",
    "register_contact_model",
    "make_contact_model",
    "available_contact_models",
]

_NORMAL_TOL = 1e-6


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


SURFACES.register(Plane)


# -------------------------------------------------------------------- friction
class Friction:
    """Regularised Coulomb + viscous tangential friction.

    Sliding at tangential velocity ``v_t`` (m/s), the robot drags the surface
    along ``v_t`` with

        f_t = (mu f_n tanh(|v_t| / v_eps) + viscous |v_t|) v_t / |v_t|

    so the reaction ``-f_t`` on the robot opposes the sliding (docs/theory.md). Zero
    when the normal force is zero (no contact) or ``v_t = 0``.

    Args:
        mu: Coulomb coefficient (>= 0, dimensionless).
        viscous: Viscous coefficient ``b_t`` (>= 0), N s/m.
        v_eps: Regularisation speed (> 0), m/s: below it the Coulomb part
            behaves like a viscous damper of coefficient ``mu f_n / v_eps``
            (which limits the stable plant step, see
            :meth:`ContactModel.max_stable_step`).
    """

    __slots__ = ("mu", "viscous", "v_eps", "_inv_eps")

    def __init__(self, mu: float, viscous: float = 0.0, v_eps: float = 1e-3):
        self.mu = nonnegative("Friction", "mu", mu)
        self.viscous = nonnegative("Friction", "viscous", viscous)
        self.v_eps = positive("Friction", "v_eps", v_eps)
        self._inv_eps = 1.0 / self.v_eps

    def magnitude(self, f_n: float, speed: float) -> float:
        """``mu f_n tanh(speed / v_eps) + viscous speed`` (N), 0 when ``f_n <= 0``."""
        if f_n <= 0.0 or speed <= 0.0:
            return 0.0
        return self.mu * f_n * math.tanh(speed * self._inv_eps) + self.viscous * speed

    def damping(self, f_n: float) -> float:
        """Largest tangential slope ``d|f_t|/d|v_t|`` (at ``v_t = 0``), N s/m."""
        if f_n <= 0.0:
            return 0.0
        return self.mu * f_n * self._inv_eps + self.viscous

    def params(self) -> dict:
        """Constructor arguments (``Friction(**f.params())`` rebuilds it)."""
        return {"mu": self.mu, "viscous": self.viscous, "v_eps": self.v_eps}

    def __eq__(self, other) -> bool:
        if not isinstance(other, Friction):
            return NotImplemented
        return self.params() == other.params()

    def __hash__(self) -> int:
        return hash((self.mu, self.viscous, self.v_eps))

    def __repr__(self) -> str:
        return f"Friction(mu={self.mu!r}, viscous={self.viscous!r}, v_eps={self.v_eps!r})"


def _as_friction(value) -> Friction | None:
    """``None``/``0`` -> no friction; a number -> ``Friction(mu)``; a dict -> ``Friction(**d)``."""
    if value is None or isinstance(value, Friction):
        return value
    if isinstance(value, Mapping):
        valid = ["mu", "viscous", "v_eps"]
        unknown = [k for k in value if k not in valid]
        if unknown:
            raise ConfigurationError(
                f"Friction: unknown parameter {unknown[0]!r}; valid: {', '.join(valid)}"
            )
        if "mu" not in value:
            raise ConfigurationError("Friction: parameter 'mu' is required")
        return Friction(**value)
    if isinstance(value, bool):
        raise ConfigurationError(
            f"friction must be a Friction, a number (mu) or None, got {value!r}"
        )
    if isinstance(value, (int, float, np.floating, np.integer)):
        mu = nonnegative("contact model", "friction", value)
        return Friction(mu) if mu > 0.0 else None
    raise ConfigurationError(
        f"friction must be a Friction, a number (mu), a dict of Friction parameters or None, "
        f"got {value!r}"
    )


# ------------------------------------------------------------------ the family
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
        self.friction = _as_friction(friction)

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


# ------------------------------------------------------------------- registry
#: Contact models by registry name (a :class:`~ttcaf_pin.registry.Registry`).
CONTACT_MODELS: Registry[ContactModel] = Registry("contact model", ContactModel)

_C = TypeVar("_C", bound=type)


def register_contact_model(cls: _C | None = None, *, replace: bool = False) -> Any:
    """Class decorator: add a :class:`ContactModel` subclass to :data:`CONTACT_MODELS`.

    ``@register_contact_model`` or ``@register_contact_model(replace=True)``
    (to replace a name registered by another class on purpose).

    Raises:
        ConfigurationError: Not a concrete subclass, no ``name``, or the name is
            taken by another class and ``replace`` is False.
    """
    return CONTACT_MODELS.register(cls, replace=replace)


def make_contact_model(name: str, **params: Any) -> ContactModel:
    """Build a registered contact model by name.

    Example: ``make_contact_model("spring", stiffness=86.9)``.

    ``friction`` may be a :class:`Friction`, a number (``mu``; 0 means none)
    or a dict of Friction parameters.

    Raises:
        UnknownName: Unknown ``name`` (lists the registered ones).
        ConfigurationError: Unknown or missing parameter (lists the valid ones),
            or an invalid value.
    """
    return CONTACT_MODELS.build(name, **params)


def available_contact_models() -> list[str]:
    """Registered contact model names."""
    return list(CONTACT_MODELS)


# ------------------------------------------------------------------ built-ins
@register_contact_model
class Spring(ContactModel):
    """Linear spring ``f_n = k delta`` (the paper's beam, ``k = 86.9`` N/m).

    Args:
        stiffness: ``k`` (> 0), N/m.
        friction: Optional :class:`Friction`.
    """

    name: ClassVar[str] = "spring"

    def __init__(self, stiffness: float, friction: Friction | None = None):
        super().__init__(friction=friction)
        self.k = positive("spring", "stiffness", stiffness)

    def normal_force(self, delta: float, delta_dot: float) -> float:
        return self.k * delta if delta > 0.0 else 0.0

    def stiffness(self, delta: float) -> float:
        return self.k

    def damping(self, delta: float) -> float:
        return 0.0

    def penetration_for(self, f_n: float) -> float:
        return self._check_force(f_n) / self.k

    def _inverse(self, f: np.ndarray) -> np.ndarray:
        return f / self.k

    def _law_params(self) -> dict:
        return {"stiffness": self.k}


@register_contact_model
class KelvinVoigt(ContactModel):
    """Spring and damper in parallel, ``f_n = max(0, k delta + b delta_dot)`` for ``delta > 0``.

    Note the classic Kelvin-Voigt property: at first touch with speed
    ``delta_dot > 0`` the force jumps from 0 to ``b delta_dot`` (the law is
    continuous at ``delta = 0`` only at zero speed); during fast separation
    the damper would pull and is clamped at 0.

    Args:
        stiffness: ``k`` (> 0), N/m.
        damping: ``b`` (>= 0), N s/m.
        friction: Optional :class:`Friction`.
    """

    name: ClassVar[str] = "kelvin-voigt"

    def __init__(self, stiffness: float, damping: float, friction: Friction | None = None):
        super().__init__(friction=friction)
        self.k = positive("kelvin-voigt", "stiffness", stiffness)
        self.b = nonnegative("kelvin-voigt", "damping", damping)

    def normal_force(self, delta: float, delta_dot: float) -> float:
        if delta <= 0.0:
            return 0.0
        f = self.k * delta + self.b * delta_dot
        return f if f > 0.0 else 0.0

    def stiffness(self, delta: float) -> float:
        return self.k

    def damping(self, delta: float) -> float:
        return self.b

    def penetration_for(self, f_n: float) -> float:
        return self._check_force(f_n) / self.k

    def _inverse(self, f: np.ndarray) -> np.ndarray:
        return f / self.k

    def _law_params(self) -> dict:
        return {"stiffness": self.k, "damping": self.b}


@register_contact_model
class HuntCrossley(ContactModel):
    """Hunt-Crossley ``f_n = max(0, k delta^n (1 + 1.5 c delta_dot))`` for ``delta > 0``.

    Continuous at ``delta = 0`` (unlike Kelvin-Voigt) and with a coefficient
    of restitution that falls with impact speed, ``e ~ 1 - c v_in`` for
    ``c v_in << 1``.

    Args:
        stiffness: ``k`` (> 0), N/m^n.
        damping: ``c`` (>= 0), s/m.
        exponent: ``n`` (>= 1; 1.5 for a sphere on a plane, Hertz). ``n < 1``
            is refused: its stiffness is infinite at first touch.
        friction: Optional :class:`Friction`.
    """

    name: ClassVar[str] = "hunt-crossley"

    def __init__(
        self,
        stiffness: float,
        damping: float,
        exponent: float = 1.5,
        friction: Friction | None = None,
    ):
        super().__init__(friction=friction)
        self.k = positive("hunt-crossley", "stiffness", stiffness)
        self.c = nonnegative("hunt-crossley", "damping", damping)
        self.n = finite("hunt-crossley", "exponent", exponent)
        if self.n < 1.0:
            raise ConfigurationError(
                f"hunt-crossley: exponent must be >= 1 (infinite stiffness at first touch "
                f"otherwise), got {exponent!r}"
            )
        self._c15 = 1.5 * self.c

    def normal_force(self, delta: float, delta_dot: float) -> float:
        if delta <= 0.0:
            return 0.0
        f = self.k * delta**self.n * (1.0 + self._c15 * delta_dot)
        return f if f > 0.0 else 0.0

    def stiffness(self, delta: float) -> float:
        d = max(float(delta), 0.0)
        if self.n == 1.0:
            return self.k
        return self.n * self.k * d ** (self.n - 1.0)

    def damping(self, delta: float) -> float:
        d = max(float(delta), 0.0)
        return self._c15 * self.k * d**self.n

    def penetration_for(self, f_n: float) -> float:
        return (self._check_force(f_n) / self.k) ** (1.0 / self.n)

    def _inverse(self, f: np.ndarray) -> np.ndarray:
        return (f / self.k) ** (1.0 / self.n)

    def _law_params(self) -> dict:
        return {"stiffness": self.k, "damping": self.c, "exponent": self.n}
