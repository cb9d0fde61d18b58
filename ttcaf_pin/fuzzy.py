"""Old import path of the Takagi-Sugeno fuzzy systems (kept working).

Now :mod:`ttcaf_pin.estimation.fuzzy_system` (sets, inputs, the system) and
:mod:`ttcaf_pin.estimation.fuzzy_rules` (rule tables, the paper's labels).
"""

from .estimation.fuzzy_rules import (
    PAPER_DELTA_LABELS,
    PAPER_FORCE_LABELS,
    PAPER_RATE_LABELS,
    PAPER_RULES,
    RuleTable,
    label_values_evenly,
)
from .estimation.fuzzy_system import FuzzyInput, FuzzySystem, GaussianSet, paper_fuzzy_system

__all__ = [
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
]
