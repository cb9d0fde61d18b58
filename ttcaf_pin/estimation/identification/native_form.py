"""What decides the compiled form of the built-in identifiers (``linear``, ``hunt-crossley``,
``auto``).

The compiled loop (``src/identification.hpp``) computes :class:`~.fit.BasisIdentifier`'s
update, law, inverse, trust test and estimates. An identifier has that compiled form when
it is a :class:`~.fit.BasisIdentifier` that keeps the math (a subclass overriding one of
:data:`COMPILED_METHODS` or fitting a basis of its own runs in Python, with a reason that
names it), with a built-in believed contact law (:data:`BELIEFS`).
:meth:`BasisIdentifier.native_spec <.fit.BasisIdentifier.native_spec>` exports its settings
and carried state after ``reset`` (with its least squares' and source's ``native_state()``),
:meth:`~.fit.BasisIdentifier.native_write_back` takes the state back.
"""

from __future__ import annotations

from typing import Any

from ...contact import HuntCrossley, KelvinVoigt, Spring

__all__ = [
    "COMPILED_METHODS",
    "BASIS_KINDS",
    "BELIEFS",
    "SOURCE_KINDS",
    "overrides",
    "native_belief",
]

#: The methods whose math the compiled identifier reproduces.
COMPILED_METHODS = (
    "update",
    "force",
    "slope",
    "inverse",
    "surface",
    "regressor",
    "estimates",
    "recorder",
    "operating_point",
    "move_prior",
    "_check_trust",
    "_clamped",
    "_force",
    "_slope",
    "_damping",
    "_prior",
)
#: The compiled loop's code of each basis.
BASIS_KINDS = {"linear": 0, "hunt-crossley": 1}
#: Believed laws with ``F(d, 0) > 0`` exactly for ``d > 0`` (the compiled contact gate).
BELIEFS = (Spring, KelvinVoigt, HuntCrossley)
#: The compiled loop's code of each force source.
SOURCE_KINDS = {"momentum": 0, "fuzzy": 1, "sensor": 2}


def overrides(ident: Any, base: type) -> list[str]:
    """The names of :data:`COMPILED_METHODS` that ``type(ident)`` does not take from ``base``."""
    cls = type(ident)
    return [m for m in COMPILED_METHODS if getattr(cls, m) is not getattr(base, m)]


def native_belief(belief: Any) -> dict:
    """The compiled form of a built-in believed law (:data:`BELIEFS`): its code (0 spring,
    1 Kelvin-Voigt, 2 Hunt-Crossley), ``k`` (N/m or N/m^n), ``b`` (N s/m), ``n``, ``1.5 c``."""
    return {
        "belief_kind": BELIEFS.index(type(belief)),
        "belief_k": float(belief.k),
        "belief_b": float(getattr(belief, "b", 0.0)),
        "belief_exponent": float(getattr(belief, "n", 1.0)),
        "belief_c15": 1.5 * float(getattr(belief, "c", 0.0)),
    }
