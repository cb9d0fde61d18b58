"""Old import path of the force estimators (kept working): see :mod:`ttcaf_pin.estimation`.

The interface and registry are in :mod:`ttcaf_pin.estimation.base`, the estimators in
:mod:`~ttcaf_pin.estimation.fuzzy`, :mod:`~ttcaf_pin.estimation.momentum`,
:mod:`~ttcaf_pin.estimation.sensor` and :mod:`~ttcaf_pin.estimation.corrected`.
"""

from .estimation.base import (
    ESTIMATORS,
    ForceEstimator,
    TaskHints,
    available_estimators,
    make_estimator,
    register_estimator,
)
from .estimation.fuzzy import (  # noqa: F401 - the constants were public, not in __all__
    DEFAULT_ADAPTATION,
    DEFAULT_BOUND_RATIO,
    PAPER_GAIN_RATIO,
    FuzzyEstimator,
)
from .estimation.momentum import MomentumObserver
from .estimation.sensor import NoEstimator, SensorEstimator

__all__ = [
    "TaskHints",
    "ForceEstimator",
    "FuzzyEstimator",
    "MomentumObserver",
    "SensorEstimator",
    "NoEstimator",
    "ESTIMATORS",
    "register_estimator",
    "make_estimator",
    "available_estimators",
]
