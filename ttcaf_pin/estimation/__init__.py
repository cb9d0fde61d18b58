"""Estimation: contact-force estimators and online contact identifiers.

Every force estimator returns ``f_hat`` (3,), world axes: the estimate of the
force **the robot applies to the environment** (convention (1') of
docs/theory.md, ``M a + h = tau - J^T f``), once per control sample. Built-ins,
by registry name (:data:`ESTIMATORS`):

- ``"fuzzy"``: :class:`FuzzyEstimator` (:mod:`.fuzzy`), the paper's adaptive
  fuzzy estimator (docs/theory.md). Needs the contact plane (its inputs are the
  penetration and its rate) and the controller's ``r``; exact ``M``, ``h``,
  ``J`` are what its Lyapunov argument assumes, but it uses only ``J``. Its
  Takagi-Sugeno system is :mod:`.fuzzy_system`, its rule table :mod:`.fuzzy_rules`.
- ``"momentum"``: :class:`MomentumObserver` (:mod:`.momentum`), the generalised
  momentum observer (docs/theory.md). Needs the model (``M``, ``h``, ``Mdot``,
  ``J``) and the applied torque; not the plane, not ``r``.
- ``"momentum-corrected"``: :class:`CorrectedMomentumObserver` (:mod:`.corrected`),
  the momentum observer with an online fit of the robot-model error.
- ``"sensor"``: :class:`SensorEstimator` (:mod:`.sensor`), a (noisy, biased,
  low-passed) force sensor: needs the measured force.
- ``"none"``: :class:`NoEstimator` (:mod:`.sensor`), always zero.

A user estimator subclasses :class:`ForceEstimator` (:mod:`.base`), sets
``name``, implements :meth:`~ForceEstimator.update` (and extends
:meth:`~ForceEstimator.reset`) and registers with :func:`register_estimator`.

Contact identifiers (:mod:`.identification`, registry :data:`IDENTIFIERS`) fit
the contact law online (``none``, ``linear``, ``hunt-crossley``, ``auto``);
``track`` (:mod:`.tracking`) follows a moving surface. A user identifier
subclasses :class:`ContactIdentifier` and registers with
:func:`register_identifier`; :func:`resolve_identifier` looks a class up by
registered name or import path ``"package.module:Class"``.

Importing this package fills both registries (in this order: the estimators
``fuzzy``, ``momentum``, ``sensor``, ``none``, ``momentum-corrected``; the
identifiers ``none``, ``linear``, ``hunt-crossley``, ``auto``, ``track``).
"""

from .base import (
    ESTIMATORS,
    ForceEstimator,
    TaskHints,
    available_estimators,
    make_estimator,
    register_estimator,
)
from .fuzzy import DEFAULT_ADAPTATION, DEFAULT_BOUND_RATIO, PAPER_GAIN_RATIO, FuzzyEstimator
from .fuzzy_rules import (
    PAPER_DELTA_LABELS,
    PAPER_FORCE_LABELS,
    PAPER_RATE_LABELS,
    PAPER_RULES,
    RuleTable,
    label_values_evenly,
)
from .fuzzy_system import FuzzyInput, FuzzySystem, GaussianSet, paper_fuzzy_system
from .momentum import MomentumObserver
from .sensor import NoEstimator, SensorEstimator

# isort: split
# the registries list names in registration order: the corrected observer fifth,
# the identifiers after the estimators, "track" last (as before the split)
from .corrected import CorrectedMomentumObserver

# isort: split
from .identification import (
    FEEDFORWARDS,
    IDENTIFIERS,
    LAWS,
    SOURCES,
    AutoIdentifier,
    BasisIdentifier,
    ContactIdentifier,
    HuntCrossleyIdentifier,
    LinearIdentifier,
    MatchedMomentumSource,
    NoIdentifier,
    RecursiveLeastSquares,
    available_identifiers,
    hunt_crossley_basis,
    linear_basis,
    make_identifier,
    register_identifier,
    resolve_identifier,
)
from .tracking import SurfaceTracker

__all__ = [
    # estimators
    "TaskHints",
    "ForceEstimator",
    "FuzzyEstimator",
    "MomentumObserver",
    "CorrectedMomentumObserver",
    "SensorEstimator",
    "NoEstimator",
    "ESTIMATORS",
    "register_estimator",
    "make_estimator",
    "available_estimators",
    "PAPER_GAIN_RATIO",
    "DEFAULT_ADAPTATION",
    "DEFAULT_BOUND_RATIO",
    # fuzzy systems
    "GaussianSet",
    "FuzzyInput",
    "FuzzySystem",
    "RuleTable",
    "PAPER_RULES",
    "PAPER_DELTA_LABELS",
    "PAPER_RATE_LABELS",
    "PAPER_FORCE_LABELS",
    "label_values_evenly",
    "paper_fuzzy_system",
    # identifiers
    "ContactIdentifier",
    "NoIdentifier",
    "BasisIdentifier",
    "LinearIdentifier",
    "HuntCrossleyIdentifier",
    "AutoIdentifier",
    "SurfaceTracker",
    "IDENTIFIERS",
    "SOURCES",
    "LAWS",
    "FEEDFORWARDS",
    "register_identifier",
    "make_identifier",
    "resolve_identifier",
    "available_identifiers",
    "RecursiveLeastSquares",
    "MatchedMomentumSource",
    "linear_basis",
    "hunt_crossley_basis",
]
