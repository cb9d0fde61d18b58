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

Modules: :mod:`~ttcaf_pin.contact.model` (the :class:`ContactModel` base),
:mod:`~ttcaf_pin.contact.laws` (the built-ins), :mod:`~ttcaf_pin.contact.friction`,
:mod:`~ttcaf_pin.contact.registry`; :class:`Plane` is
:class:`ttcaf_pin.surfaces.Plane` (the surface family's plane).
"""

from __future__ import annotations

# the errors and the surface family (the old module's namespace had them)
from ..exceptions import ConfigurationError, UnknownName  # noqa: F401
from ..sim.integrators import INTEGRATORS
from ..surfaces.base import Plane, Surface  # noqa: F401
from ..surfaces.registry import SURFACES  # noqa: F401
from .friction import Friction
from .laws import HuntCrossley, KelvinVoigt, Spring
from .model import ContactModel
from .registry import (
    CONTACT_MODELS,
    available_contact_models,
    make_contact_model,
    register_contact_model,
)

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
