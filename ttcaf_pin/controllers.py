"""Old import path of the controllers, now the sub-package :mod:`ttcaf_pin.control` (kept working).

Every public name this module had, from where it lives now: :mod:`~ttcaf_pin.control.gains`,
:mod:`~ttcaf_pin.control.force_loop`, :mod:`~ttcaf_pin.control.law`,
:mod:`~ttcaf_pin.control.presets`, :mod:`~ttcaf_pin.control.stiff_contact`.
"""

from .control.force_loop import ForceLoop
from .control.gains import KAPPA_T, LAM_RATIO, LAM_T_MAX, Gains
from .control.law import Controller
from .control.presets import (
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
from .control.stiff_contact import NormalForceGains, force_law_gains, normal_axis
from .control.stiff_contact import normal_loop_matrix as _normal_loop_matrix  # noqa: F401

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
]
