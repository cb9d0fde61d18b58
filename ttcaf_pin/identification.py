"""Old import path of the contact identification (kept working).

Now the package :mod:`ttcaf_pin.estimation.identification` (the interface and registry in
:mod:`~ttcaf_pin.estimation.identification.base`, the fit in
:mod:`~ttcaf_pin.estimation.identification.fit`).
"""

from .estimation.identification import (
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

__all__ = [
    "RecursiveLeastSquares",
    "MatchedMomentumSource",
    "ContactIdentifier",
    "NoIdentifier",
    "BasisIdentifier",
    "LinearIdentifier",
    "HuntCrossleyIdentifier",
    "AutoIdentifier",
    "IDENTIFIERS",
    "SOURCES",
    "LAWS",
    "FEEDFORWARDS",
    "register_identifier",
    "make_identifier",
    "resolve_identifier",
    "available_identifiers",
    "linear_basis",
    "hunt_crossley_basis",
]
