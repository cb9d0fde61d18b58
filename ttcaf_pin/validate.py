"""Checks of user-given parameters: one implementation of each check, one wording.

Every check takes the ``owner`` (who is being configured, e.g. ``"spring"`` or
``"momentum observer"``; may be empty), the parameter ``name`` and its
``value``, returns the value converted (a float, or a float array) and raises
:class:`~ttcaf_pin.exceptions.ConfigurationError` otherwise, with the message

    ``"{owner}: {name} must be <the valid set>, got {value!r}"``

so that a message always says what was wrong, where, and what is accepted.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from .exceptions import ConfigurationError

__all__ = ["finite", "positive", "nonnegative", "at_least", "vector3", "choice"]


def _fail(owner: str, name: str, what: str, value, shown: str | None = None) -> ConfigurationError:
    where = f"{owner}: " if owner else ""
    return ConfigurationError(f"{where}{name} must be {what}, got {shown or repr(value)}")


def _number(owner: str, name: str, value) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise _fail(owner, name, "a number", value) from None


def finite(owner: str, name: str, value) -> float:
    """``value`` as a finite float."""
    x = _number(owner, name, value)
    if not math.isfinite(x):
        raise _fail(owner, name, "finite", value)
    return x


def at_least(owner: str, name: str, value, lo: float, strict: bool = False) -> float:
    """``value`` as a finite float ``>= lo`` (``> lo`` when ``strict``)."""
    x = _number(owner, name, value)
    if not (math.isfinite(x) and (x > lo if strict else x >= lo)):
        raise _fail(owner, name, f"finite and {'>' if strict else '>='} {lo:g}", value)
    return x


def positive(owner: str, name: str, value) -> float:
    """``value`` as a finite float ``> 0``."""
    return at_least(owner, name, value, 0.0, strict=True)


def nonnegative(owner: str, name: str, value) -> float:
    """``value`` as a finite float ``>= 0``."""
    return at_least(owner, name, value, 0.0, strict=False)


def vector3(owner: str, name: str, value) -> np.ndarray:
    """``value`` as a new float array of 3 finite numbers (any shape of 3 elements)."""
    try:
        a = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise _fail(owner, name, "3 finite numbers", value) from None
    if a.size != 3:
        raise _fail(owner, name, "3 finite numbers", value, f"{a.size}: {value!r}")
    if not np.all(np.isfinite(a)):
        raise _fail(owner, name, "3 finite numbers", value)
    return a


def choice(owner: str, name: str, value, valid: Iterable[str]):
    """``value`` itself when it is one of ``valid``."""
    valid = tuple(valid)
    if value not in valid:
        raise _fail(owner, name, f"one of {', '.join(valid)}", value)
    return value
