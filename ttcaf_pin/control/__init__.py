"""Control: the built-in force/position laws, one concept per module.

* :mod:`~.gains`: the gain rules (:class:`Gains`);
* :mod:`~.terms`: the terms the law is built from (inner tracking law, the estimator's
  feed-forward, ``rho r``, an outer loop's reference shift, effort clipping), each with its
  parameters, record fields and compiled export;
* :mod:`~.force_loop`: the outer force loops (:class:`ForceLoop`);
* :mod:`~.law`: :class:`Controller`, the law from its terms;
* :mod:`~.presets`: the registered controllers (``ttcaf``, ``no-force``, ...) and the registry;
* :mod:`~.identified`, :mod:`~.stiff_contact`, :mod:`~.ik_corrector`: the identified law, its
  stiff-contact gains and the Newton IK corrector of the reference;
* :mod:`~.watchdog`: :class:`Watchdog`, a safe hold around any controller;
* :mod:`~.native_step`, :mod:`~.native_spec`, :mod:`~.native_estimators`: the compiled
  robot-loop step and what the compiled law reads, by capability.
"""

from .force_loop import ForceLoop
from .gains import KAPPA_T, LAM_RATIO, LAM_T_MAX, Gains
from .identified import IdentifiedLaw
from .ik_corrector import NormalCorrection
from .law import Controller
from .presets import (
    CONTROLLERS,
    SPR,
    TTC,
    TTCA,
    TTCAF,
    NoForce,
    SensorFeedforward,
    TTCAFFeedback,
    available_controllers,
    default_estimator_of,
    make_controller,
    register_controller,
)
from .stiff_contact import NormalForceGains, force_law_gains, normal_axis
from .terms import (
    EffortLimit,
    EstimatorFeedforward,
    JointFrictionTerm,
    LoopShift,
    ModelTorque,
    RhoTerm,
    TrackingLaw,
)
from .watchdog import HOLD_REASONS, HOLDS, Watchdog

__all__ = [
    "KAPPA_T",
    "LAM_RATIO",
    "LAM_T_MAX",
    "Gains",
    "ForceLoop",
    "NormalForceGains",
    "normal_axis",
    "force_law_gains",
    "Controller",
    "TTCAF",
    "NoForce",
    "SensorFeedforward",
    "SPR",
    "TTC",
    "TTCA",
    "TTCAFFeedback",
    "CONTROLLERS",
    "register_controller",
    "make_controller",
    "available_controllers",
    "default_estimator_of",
    "IdentifiedLaw",
    "NormalCorrection",
    "TrackingLaw",
    "EstimatorFeedforward",
    "RhoTerm",
    "LoopShift",
    "ModelTorque",
    "JointFrictionTerm",
    "EffortLimit",
    "Watchdog",
    "HOLDS",
    "HOLD_REASONS",
]
