"""The registered controllers: :data:`CONTROLLERS`, and the built-in presets of the law.

Each preset is :class:`~.law.Controller` with a choice of terms (class flags): the
estimator's feed-forward ``J^T f_hat``, the ``rho r`` term, an outer force loop and its
gain ``k_f`` (1/s), the default estimator.

* ``ttcaf`` (the paper): feed-forward of an estimator (adaptive fuzzy by default) and the
  ``rho r`` term of Theorem 2.2, saturated (Remark 2.3). Force tracking comes from the
  reference penetration.
* ``no-force`` (paper Fig. 5): the inner law alone.
* ``sensor`` (paper Fig. 6): feed-forward of the measured force.
* ``spr``, ``ttc``, ``ttca`` (docs/theory.md, *Baselines*): a position-controlled arm (no
  feed-forward) whose reference is pushed along the surface normal by an outer force loop
  fed by a force signal (sensor by default, any estimator on request).
* ``ttcaf-fb`` (beyond the paper): TTCAF plus a TTC outer loop on its own estimate
  ``f_hat``: force feedback without a sensor.
"""

from __future__ import annotations

from typing import Any, TypeVar

from ..protocol import BaseController
from ..registry import Registry
from ..robot import Robot
from ..task.spec import TaskReference
from ..task.trajectory import JointTrajectory
from .law import Controller

__all__ = [
    "CONTROLLERS",
    "register_controller",
    "make_controller",
    "available_controllers",
    "default_estimator_of",
    "TTCAF",
    "NoForce",
    "SensorFeedforward",
    "SPR",
    "TTC",
    "TTCA",
    "TTCAFFeedback",
]


#: Controllers by registry name (a :class:`~ttcaf_pin.registry.Registry`).
CONTROLLERS: Registry[BaseController] = Registry("controller", BaseController)

_K = TypeVar("_K", bound=type)


def register_controller(cls: _K | None = None, *, replace: bool = False) -> Any:
    """Class decorator: make a controller class available by its ``name``.

    ``@register_controller`` or ``@register_controller(replace=True)`` (to
    replace a name registered by another class, e.g. ``"ttcaf"``, on purpose).
    Extra constructor parameters of the class (keyword arguments after
    ``robot, task, trajectory``) can be set from a scenario's ``[controller]``
    table.

    Raises:
        ConfigurationError: Not a concrete :class:`~ttcaf_pin.protocol.BaseController`
            subclass (a :class:`Controller` or your own), no ``name``, or
            the name is taken by another class and ``replace`` is False.
    """
    return CONTROLLERS.register(cls, replace=replace)


@register_controller
class TTCAF(Controller):
    """The paper's TTCAF: ``J^T f_hat`` feed-forward of an adaptive fuzzy estimate + ``rho r``."""

    name = "ttcaf"
    default_estimator = "fuzzy"
    feedforward = True
    rho_term = True


@register_controller
class NoForce(Controller):
    """Inner tracking law alone: no force information (paper Fig. 5)."""

    name = "no-force"
    default_estimator = "none"


@register_controller
class SensorFeedforward(Controller):
    """Inner tracking law + ``J^T f`` of a force sensor (paper Fig. 6)."""

    name = "sensor"
    default_estimator = "sensor"
    feedforward = True


@register_controller
class SPR(Controller):
    """Force set-point regulator: integral force feedback on a position-controlled arm."""

    name = "spr"
    default_estimator = "sensor"
    default_loop = "spr"


@register_controller
class TTC(Controller):
    """Force trajectory tracking: ``c0 fd_dot`` feed-forward + integral force feedback."""

    name = "ttc"
    default_estimator = "sensor"
    default_loop = "ttc"


@register_controller
class TTCA(Controller):
    """Adaptive force trajectory tracking: TTC with an adapted compliance ``c_hat``."""

    name = "ttca"
    default_estimator = "sensor"
    default_loop = "ttca"


@register_controller
class TTCAFFeedback(Controller):
    """TTCAF plus a TTC outer loop on its own estimate: sensorless force feedback."""

    name = "ttcaf-fb"
    default_estimator = "fuzzy"
    feedforward = True
    rho_term = True
    default_loop = "ttc"
    # The estimate lags the true force (it is learnt through the tracking
    # error), so the loop on it must be slower than the estimator: on the
    # paper preset k_f = 20 gives 15 % peak error, k_f = 2 gives 0.8 %.
    default_k_f = 2.0


def default_estimator_of(controller: str) -> str | None:
    """The registry name of a registered controller's default estimator (``None``:
    no controller of that name)."""
    cls = CONTROLLERS.get(controller)
    return None if cls is None else cls.default_estimator


def available_controllers() -> list[str]:
    """Registered controller names."""
    return list(CONTROLLERS)


def make_controller(
    name: str,
    robot: Robot,
    task: TaskReference,
    trajectory: JointTrajectory,
    **kwargs: Any,
) -> Controller:
    """Build a controller by registry name (``ttcaf``, ``no-force``, ``sensor``, ...)
    or import path (``"package.module:Class"``).

    Raises:
        UnknownName: Unknown name (lists the registered ones).
        ConfigurationError: A keyword the class does not take (lists the valid ones).
    """
    return CONTROLLERS.build(name, robot, task, trajectory, **kwargs)
