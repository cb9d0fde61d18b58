"""ttcaf-pin: sensorless force/position control of any URDF arm (TTCAF), on Pinocchio.

The names a user needs are here; the submodules hold the rest::

    import ttcaf_pin as tp

    result = tp.paper_scenario().run()                  # the paper's simulation
    robot = tp.load_robot("ur5")                        # any arm, by name or URDF path
    ctrl = tp.make_controller("ttcaf", robot, task, trajectory, estimator="momentum")
"""

from .contact import (
    CONTACT_MODELS,
    ContactModel,
    Friction,
    HuntCrossley,
    KelvinVoigt,
    Plane,
    Spring,
    available_contact_models,
    make_contact_model,
    register_contact_model,
)
from .control.gains import Gains
from .control.law import Controller
from .control.presets import (
    CONTROLLERS,
    available_controllers,
    make_controller,
    register_controller,
)
from .control.watchdog import Watchdog
from .estimation.base import (
    ESTIMATORS,
    ForceEstimator,
    TaskHints,
    available_estimators,
    make_estimator,
    register_estimator,
)
from .estimation.fuzzy import FuzzyEstimator
from .estimation.identification import (
    IDENTIFIERS,
    ContactIdentifier,
    available_identifiers,
    make_identifier,
    register_identifier,
)
from .estimation.momentum import MomentumObserver
from .estimation.sensor import NoEstimator, SensorEstimator
from .exceptions import (
    ConfigurationError,
    FrameNotFound,
    InvalidSample,
    NotReady,
    ReferenceEnded,
    RobotNotFound,
    RunWarning,
    ScenarioError,
    SimulationDiverged,
    TTCAFError,
    UnknownName,
    UnreachablePath,
    UnstableStep,
    URDFError,
)
from .paths.force import ForceProfile
from .paths.line import CosinePath
from .protocol import BaseController, StepRecord
from .registry import Registry
from .robot import Robot, RobotTerms, available_robots, load_robot
from .scenario import Scenario, load_scenario, paper_scenario
from .sim.config import SimulationConfig
from .sim.engine import ENGINES, Engine, register_engine
from .sim.loop import simulate
from .sim.plant import Plant
from .sim.result import Result
from .task.ik import inverse_kinematics
from .task.planner import plan_joint_reference
from .task.spec import TaskReference
from .task.streaming import StreamingTrajectory, joint_reference
from .task.trajectory import JointTrajectory

#: The package version (the one place it is written; pyproject reads it).
__version__ = "0.1.0"

__all__ = [
    # robots
    "Robot",
    "RobotTerms",
    "available_robots",
    "load_robot",
    # scenarios and simulation
    "Scenario",
    "load_scenario",
    "paper_scenario",
    "simulate",
    "SimulationConfig",
    "Plant",
    "Result",
    # plant engines
    "Engine",
    "register_engine",
    "ENGINES",
    # references
    "CosinePath",
    "ForceProfile",
    "TaskReference",
    "JointTrajectory",
    "StreamingTrajectory",
    "inverse_kinematics",
    "plan_joint_reference",
    "joint_reference",
    # controllers
    "BaseController",
    "StepRecord",
    "Watchdog",
    "Controller",
    "Gains",
    "make_controller",
    "register_controller",
    "available_controllers",
    "CONTROLLERS",
    # contact
    "Plane",
    "Friction",
    "ContactModel",
    "Spring",
    "KelvinVoigt",
    "HuntCrossley",
    "make_contact_model",
    "register_contact_model",
    "available_contact_models",
    "CONTACT_MODELS",
    # estimators
    "ForceEstimator",
    "FuzzyEstimator",
    "MomentumObserver",
    "SensorEstimator",
    "NoEstimator",
    "TaskHints",
    "make_estimator",
    "register_estimator",
    "available_estimators",
    "ESTIMATORS",
    # contact identification
    "ContactIdentifier",
    "make_identifier",
    "register_identifier",
    "available_identifiers",
    "IDENTIFIERS",
    "Registry",
    # errors
    "TTCAFError",
    "ConfigurationError",
    "ScenarioError",
    "UnknownName",
    "RobotNotFound",
    "FrameNotFound",
    "URDFError",
    "UnreachablePath",
    "UnstableStep",
    "SimulationDiverged",
    "InvalidSample",
    "ReferenceEnded",
    "NotReady",
    "RunWarning",
    "__version__",
]
