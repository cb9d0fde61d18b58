"""The plant engines (registry :data:`ENGINES`) and :func:`make_plant`, the plant a
:attr:`~ttcaf_pin.sim.config.SimulationConfig.engine` names.

An engine is an :class:`Engine` subclass: a ``name`` and a
:meth:`Engine.make_plant` that builds a :class:`~ttcaf_pin.sim.plant_base.BasePlant`.
The built-ins: ``"pinocchio"`` (:class:`PinocchioEngine`, the own
:class:`~ttcaf_pin.sim.plant.Plant`; a :class:`~ttcaf_pin.sim.moving_plant.MovingPlant`
on a moving surface) and ``"mujoco"`` (:class:`MujocoEngine`,
:class:`~ttcaf_pin.sim.mujoco_plant.MujocoPlant`: extra ``ttcaf-pin[mujoco]``,
imported only when asked for). A user engine registers with :func:`register_engine`
(``tp.register_engine``); a scenario names it in ``[simulation] engine``, by its
registered name or by an import path ``"package.module:Class"``. The compiled
simulation loop runs the built-in ``"pinocchio"`` engine and the built-in
``"mujoco"`` one when its plant needs no Python per sample
(``MujocoPlant.native_support``); any other runs on the Python loop, its controller
on the compiled step when that covers it (``metrics.json`` ``backend_reason`` names
both).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar, TypeVar

import pinocchio as pin

from ..contact import ContactModel, Plane
from ..exceptions import ConfigurationError, TTCAFError
from ..registry import Registry
from ..robot import Robot
from .moving_plant import MovingPlant
from .plant import Plant
from .plant_base import BasePlant

__all__ = [
    "Engine",
    "PinocchioEngine",
    "MujocoEngine",
    "ENGINES",
    "register_engine",
    "resolve_engine",
    "make_plant",
    "moving_surface_refusal",
]


class Engine(ABC):
    """Base of every plant engine (registry :data:`ENGINES`).

    Subclass it, set ``name`` and implement :meth:`make_plant`; register the class with
    :func:`register_engine`, or name it by import path ``"package.module:Class"``. It is
    built without arguments, once per plant.

    Attributes:
        name: The registry name (``[simulation] engine``).
        moving_surfaces: Whether :meth:`make_plant` runs a moving surface
            (``[surface.motion]``, a surface with ``set_time``); when False such a
            scenario is refused before the run.
    """

    name: ClassVar[str] = ""
    moving_surfaces: ClassVar[bool] = False

    @abstractmethod
    def make_plant(
        self,
        robot: Robot,
        surface: Plane,
        contact: ContactModel,
        config: Any,
        task: Any = None,
        q0: Any = None,
        *,
        model: pin.Model | None = None,
        friction: Any = None,
    ) -> BasePlant:
        """The plant of one run.

        Args:
            robot: The arm (the controller's model).
            surface: The true surface (a :class:`~ttcaf_pin.contact.Plane` or any
                :class:`~ttcaf_pin.surfaces.Surface`).
            contact: The true contact law.
            config: The run's :class:`~ttcaf_pin.sim.config.SimulationConfig`.
            task: The :class:`~ttcaf_pin.reference.TaskReference` (may be None).
            q0: The initial configuration (may be None).
            model: The simulated arm when it is not the URDF (see
                :class:`~ttcaf_pin.sim.plant.Plant`).
            friction: The plant's joint friction (``[plant.joint_friction]``), or None.
        """

    def check_surface(self, surface) -> None:
        """Refuse (:class:`ConfigurationError`) a surface this engine cannot simulate.

        Called on the static surface of a scenario before any planning; the default
        accepts every surface.
        """
        return None


#: Plant engines by registry name (a :class:`~ttcaf_pin.registry.Registry`).
ENGINES: Registry[Engine] = Registry("engine", Engine)

_E = TypeVar("_E", bound=type)


def register_engine(cls: _E | None = None, *, replace: bool = False) -> Any:
    """Class decorator: add an :class:`Engine` subclass to :data:`ENGINES`.

    ``@register_engine`` or ``@register_engine(replace=True)`` (to replace a name
    registered by another class on purpose).

    Raises:
        ConfigurationError: Not a concrete subclass, no ``name``, or the name is
            taken by another class and ``replace`` is False.
    """
    return ENGINES.register(cls, replace=replace)


def resolve_engine(name: str) -> type[Engine]:
    """The engine class of a registered name or an import path ``"package.module:Class"``.

    Raises:
        ConfigurationError: Unknown name (``unknown engine ...; valid: ...``), an
            import path that cannot be imported, or not to a concrete :class:`Engine`.
    """
    if not isinstance(name, str) or (":" not in name and name not in ENGINES):
        raise ConfigurationError(f"unknown engine {name!r}; valid: {', '.join(ENGINES)}")
    try:
        return ENGINES[name]
    except ConfigurationError:
        raise
    except TTCAFError as exc:  # an import path that does not import (UnknownName)
        raise ConfigurationError(str(exc)) from None


@register_engine
class PinocchioEngine(Engine):
    """The library's own plant: :class:`~ttcaf_pin.sim.plant.Plant`, a
    :class:`~ttcaf_pin.sim.moving_plant.MovingPlant` on a moving surface."""

    name: ClassVar[str] = "pinocchio"
    moving_surfaces: ClassVar[bool] = True

    def make_plant(
        self, robot, surface, contact, config, task=None, q0=None, *, model=None, friction=None
    ) -> BasePlant:
        if hasattr(surface, "set_time"):  # a moving surface (issue 23): the plant has a clock
            return MovingPlant(robot, surface, contact, model=model, friction=friction)
        return Plant(robot, surface, contact, model=model, friction=friction)


@register_engine
class MujocoEngine(Engine):
    """MuJoCo as the plant: :class:`~ttcaf_pin.sim.mujoco_plant.MujocoPlant` (the
    ``mujoco_*`` keys of :class:`~ttcaf_pin.sim.config.SimulationConfig`)."""

    name: ClassVar[str] = "mujoco"

    def check_surface(self, surface) -> None:
        from .mujoco_surfaces import check_surface

        check_surface(surface)

    def make_plant(
        self, robot, surface, contact, config, task=None, q0=None, *, model=None, friction=None
    ) -> BasePlant:
        if friction:
            raise ConfigurationError(
                'plant joint friction is not supported with engine = "mujoco" yet; '
                "use the pinocchio engine or drop [plant.joint_friction]"
            )
        from .mujoco_plant import MujocoPlant

        f_op = 1.0
        if task is not None:
            f_op = float(task.force.offset) or float(task.hints(config.duration).f_max) or 1.0
        native = {
            "solref": config.mujoco_solref,
            "solimp": config.mujoco_solimp,
            "friction": config.mujoco_friction,
            "condim": config.mujoco_condim,
        }
        return MujocoPlant(
            robot,
            surface,
            contact,
            model,
            mode=config.mujoco_contact,
            f_op=f_op,
            native=native,
            integrator=config.integrator,
            check_configurations=() if q0 is None else (q0,),
        )


def make_plant(
    robot: Robot,
    plane: Plane,
    contact: ContactModel,
    config: Any,
    task=None,
    q0=None,
    *,
    model: pin.Model | None = None,
    friction=None,
) -> BasePlant:
    """The plant :attr:`SimulationConfig.engine <ttcaf_pin.sim.config.SimulationConfig.engine>`
    names (``config``: a :class:`~ttcaf_pin.sim.config.SimulationConfig`).

    ``task`` (a :class:`~ttcaf_pin.reference.TaskReference`) gives MuJoCo's
    calibrated contact its operating point, the mean desired force; ``q0`` is
    added to MuJoCo's load check. ``model`` and ``friction``: the simulated
    arm when it is not the URDF (see :class:`~ttcaf_pin.sim.plant.Plant`); MuJoCo takes the model,
    not (yet) the joint friction.

    Raises:
        ConfigurationError: An unknown engine, a moving surface on an engine without
            ``moving_surfaces``, or what the engine refuses.
    """
    cls = resolve_engine(config.engine)
    if hasattr(plane, "set_time") and not cls.moving_surfaces:
        raise ConfigurationError(moving_surface_refusal(config.engine))
    plant = cls().make_plant(
        robot, plane, contact, config, task, q0, model=model, friction=friction
    )
    if not isinstance(plant, BasePlant):
        raise ConfigurationError(
            f"engine {config.engine!r} built a {type(plant).__name__}, not a BasePlant"
        )
    return plant


def moving_surface_refusal(engine: str) -> str:
    """The message refusing a moving surface on ``engine`` (one without ``moving_surfaces``)."""
    if engine == "mujoco":
        return 'a moving surface runs on engine = "pinocchio" only'
    return (
        f'a moving surface runs on engine = "pinocchio" (or an engine with '
        f"moving_surfaces = True), not on {engine!r}"
    )
