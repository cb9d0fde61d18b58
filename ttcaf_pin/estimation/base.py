"""The force-estimator interface: task hints, the :class:`ForceEstimator` base, its registry.

Every estimator returns ``f_hat`` (3,), world axes: the estimate of the force
**the robot applies to the environment** (convention (1') of docs/theory.md,
``M a + h = tau - J^T f``), once per control sample. A user estimator
subclasses :class:`ForceEstimator`, sets ``name``, implements
:meth:`~ForceEstimator.update` (and extends :meth:`~ForceEstimator.reset`) and
registers with :func:`register_estimator`; the built-in ones are listed in
:mod:`ttcaf_pin.estimation`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from ..contact import Plane
from ..exceptions import ConfigurationError
from ..registry import Registry
from ..robot import Robot, RobotTerms
from ..validate import nonnegative, positive

__all__ = [
    "TaskHints",
    "ForceEstimator",
    "ESTIMATORS",
    "register_estimator",
    "make_estimator",
    "available_estimators",
]


@dataclass
class TaskHints:
    """What the task tells an estimator about expected magnitudes.

    Attributes:
        f_max: Largest desired normal force (N).
        delta_max: Largest reference penetration (m).
        delta_dot_max: Largest ``|reference penetration rate|`` (m/s).
        speed_max: Largest tangential speed of the reference path (m/s);
            0 when unknown (used only by a tangential fuzzy estimate).
        stiffness: Believed contact stiffness ``d f_n / d delta`` at ``delta_max`` (N/m).
        damping: Believed contact damping ``d f_n / d delta_dot`` there (N s/m).
        contact_inertia: Operational-space inertia of the arm along the normal at the
            start, ``Lambda_c = 1 / (n^T J M^-1 J^T n)`` (kg).
        loop_rate: Rate at which the inner law damps a contact-space speed error
            along the normal, ``kappa_c = Lambda_c n^T J M^-1 K M^-1 J^T n`` (1/s;
            ``kappa`` for ``K = kappa M``).
        lam: The inner law's ``Lambda`` along the normal (1/s).

    The last five are 0 when unknown; a controller fills them in at reset.
    """

    f_max: float
    delta_max: float
    delta_dot_max: float
    speed_max: float = 0.0
    stiffness: float = 0.0
    damping: float = 0.0
    contact_inertia: float = 0.0
    loop_rate: float = 0.0
    lam: float = 0.0

    def __post_init__(self):
        for name in (
            "f_max",
            "delta_max",
            "delta_dot_max",
            "speed_max",
            "stiffness",
            "damping",
            "contact_inertia",
            "loop_rate",
            "lam",
        ):
            setattr(self, name, nonnegative("TaskHints", name, getattr(self, name)))


class ForceEstimator(ABC):
    """Base of every force estimator.

    Life cycle: :meth:`reset` once before a run, then :meth:`update` once
    per control sample. ``f_hat`` holds the last estimate (3,), N, world.
    """

    #: Registry name.
    name: ClassVar[str] = ""
    #: True when :meth:`update` needs ``f_measured`` (a force sensor).
    needs_measurement: ClassVar[bool] = False

    def __init__(self):
        self.f_hat = np.zeros(3)
        self.robot: Robot | None = None
        self.plane: Plane | None = None
        self.dt: float = 0.0
        self.hints: TaskHints | None = None

    def reset(
        self,
        robot: Robot,
        plane: Plane,
        dt: float,
        q: ArrayLike,
        v: ArrayLike,
        hints: TaskHints | None = None,
    ) -> None:
        """Prepare for a run; called once before the first sample.

        Args:
            robot: The arm (model the estimator may use).
            plane: The contact surface (believed geometry).
            dt: Control period (s), > 0.
            q: Initial configuration (Pinocchio ``q``).
            v: Initial velocity (nv).
            hints: Expected magnitudes of the task (optional).
        """
        self.robot = robot
        self.plane = plane
        self.dt = positive(type(self).__name__, "dt", dt)
        self.hints = hints
        self.f_hat = np.zeros(3)

    @abstractmethod
    def update(
        self,
        t: float,
        terms: RobotTerms,
        v: np.ndarray,
        r: np.ndarray,
        tau_prev: np.ndarray,
        f_measured: np.ndarray | None,
    ) -> np.ndarray:
        """Estimate the contact force at this sample, then advance the internal state by ``dt``.

        Args:
            t: Sample time (s).
            terms: Robot terms at the measured state (``robot.compute(q, v)``
                already called: ``M``, ``h``, ``Mdot``, ``J``, ``p``, ``pdot`` valid).
            v: Measured joint velocity (nv).
            r: ``e_dot + Lambda e`` of the controller (nv).
            tau_prev: Torque applied over the previous period (nv); zeros at
                the first sample.
            f_measured: Measured contact force (3,) or ``None``.

        Returns:
            ``f_hat`` (3,), N, world axes (an internal buffer: copy it to keep it).
        """

    def params(self) -> dict:
        """Constructor arguments (``make_estimator(e.name, **e.params())`` rebuilds it)."""
        return {}

    def get_state(self) -> np.ndarray:
        """The internal state carried from one sample to the next, as a flat copy.

        Together with :meth:`set_state` this lets a caller evaluate the sampled
        loop's one-period map (``ttcaf_pin.check`` linearises it by finite
        differences). Stateless estimators return an empty array; a user
        estimator with memory should override both.
        """
        return np.zeros(0)

    def set_state(self, x) -> None:
        """Restore a state returned by :meth:`get_state` (after :meth:`reset`)."""
        if np.asarray(x).size:
            raise ConfigurationError(
                f"{type(self).__name__} keeps no state between samples; got {np.asarray(x).size} "
                "values (override get_state and set_state in an estimator with memory)"
            )

    def tuned(self) -> dict:
        """The values actually used after :meth:`reset`, with the quantities they
        were derived from (what ``metrics.json`` reports as ``tuning``)."""
        return {}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.params().items())
        return f"{type(self).__name__}({args})"


# ------------------------------------------------------------------- registry
#: Force estimators by registry name (a :class:`~ttcaf_pin.registry.Registry`).
ESTIMATORS: Registry[ForceEstimator] = Registry("estimator", ForceEstimator)

_E = TypeVar("_E", bound=type)


def register_estimator(cls: _E | None = None, *, replace: bool = False) -> Any:
    """Class decorator: add a :class:`ForceEstimator` subclass to :data:`ESTIMATORS`.

    ``@register_estimator`` or ``@register_estimator(replace=True)`` (to
    replace a name registered by another class on purpose).

    Raises:
        ConfigurationError: Not a concrete subclass, no ``name``, or the name is
            taken by another class and ``replace`` is False.
    """
    return ESTIMATORS.register(cls, replace=replace)


def make_estimator(name: str, **params: Any) -> ForceEstimator:
    """Build a registered estimator by name, e.g. ``make_estimator("momentum", gain=50.0)``.

    Raises:
        UnknownName: Unknown ``name`` (lists the registered ones).
        ConfigurationError: Unknown parameter (lists the valid ones) or invalid value.
    """
    return ESTIMATORS.build(name, **params)


def available_estimators() -> list[str]:
    """Registered estimator names."""
    return list(ESTIMATORS)
