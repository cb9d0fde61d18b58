"""The plant :attr:`~ttcaf_pin.sim.config.SimulationConfig.engine` names: :func:`make_plant`.

``"pinocchio"``: the own :class:`~ttcaf_pin.sim.plant.Plant` (a
:class:`~ttcaf_pin.sim.moving_plant.MovingPlant` on a moving surface);
``"mujoco"``: :class:`~ttcaf_pin.sim.mujoco_plant.MujocoPlant` (extra
``ttcaf-pin[mujoco]``, imported only when asked for). All are
:class:`~ttcaf_pin.sim.plant_base.BasePlant`.
"""

from __future__ import annotations

import pinocchio as pin

from ..contact import ContactModel, Plane
from ..exceptions import ConfigurationError
from ..robot import Robot
from .config import SimulationConfig
from .moving_plant import MovingPlant
from .plant import Plant
from .plant_base import BasePlant

__all__ = ["make_plant"]


def make_plant(
    robot: Robot,
    plane: Plane,
    contact: ContactModel,
    config: SimulationConfig,
    task=None,
    q0=None,
    *,
    model: pin.Model | None = None,
    friction=None,
) -> BasePlant:
    """The plant :attr:`SimulationConfig.engine` names.

    ``task`` (a :class:`~ttcaf_pin.reference.TaskReference`) gives MuJoCo's
    calibrated contact its operating point, the mean desired force; ``q0`` is
    added to MuJoCo's load check. ``model`` and ``friction``: the simulated
    arm when it is not the URDF (see :class:`~ttcaf_pin.sim.plant.Plant`); MuJoCo takes the model,
    not (yet) the joint friction.
    """
    if config.engine == "pinocchio":
        if hasattr(plane, "set_time"):  # a moving surface (issue 23): the plant has a clock
            return MovingPlant(robot, plane, contact, model=model, friction=friction)
        return Plant(robot, plane, contact, model=model, friction=friction)
    if hasattr(plane, "set_time"):
        raise ConfigurationError('a moving surface runs on engine = "pinocchio" only')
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
        plane,
        contact,
        model,
        mode=config.mujoco_contact,
        f_op=f_op,
        native=native,
        integrator=config.integrator,
        check_configurations=() if q0 is None else (q0,),
    )
