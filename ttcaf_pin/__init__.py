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
from .controllers import (
    CONTROLLERS,
    Controller,
    Gains,
    available_controllers,
    make_controller,
    register_controller,
)
from .estimators import (
    ESTIMATORS,
    ForceEstimator,
    FuzzyEstimator,
    MomentumObserver,
    NoEstimator,
    SensorEstimator,
    TaskHints,
    available_estimators,
    make_estimator,
    register_estimator,
)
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
from .protocol import BaseController, StepRecord
from .reference import (
    CosinePath,
    ForceProfile,
    JointTrajectory,
    StreamingTrajectory,
    TaskReference,
    inverse_kinematics,
    joint_reference,
    plan_joint_reference,
)
from .registry import Registry
from .robot import Robot, RobotTerms, available_robots, load_robot
from .scenario import Scenario, load_scenario, paper_scenario
from .simulation import Plant, Result, SimulationConfig, simulate
from .watchdog import Watchdog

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
