"""The registry of contact laws: the built-ins by name, and user laws."""

from __future__ import annotations

from typing import Any, TypeVar

from ..registry import Registry
from .laws import HuntCrossley, KelvinVoigt, Spring
from .model import ContactModel

__all__ = [
    "CONTACT_MODELS",
    "register_contact_model",
    "make_contact_model",
    "available_contact_models",
]

#: Contact models by registry name (a :class:`~ttcaf_pin.registry.Registry`).
CONTACT_MODELS: Registry[ContactModel] = Registry("contact model", ContactModel)

_C = TypeVar("_C", bound=type)


def register_contact_model(cls: _C | None = None, *, replace: bool = False) -> Any:
    """Class decorator: add a :class:`ContactModel` subclass to :data:`CONTACT_MODELS`.

    ``@register_contact_model`` or ``@register_contact_model(replace=True)``
    (to replace a name registered by another class on purpose).

    Raises:
        ConfigurationError: Not a concrete subclass, no ``name``, or the name is
            taken by another class and ``replace`` is False.
    """
    return CONTACT_MODELS.register(cls, replace=replace)


def make_contact_model(name: str, **params: Any) -> ContactModel:
    """Build a registered contact model by name.

    Example: ``make_contact_model("spring", stiffness=86.9)``.

    ``friction`` may be a :class:`Friction`, a number (``mu``; 0 means none)
    or a dict of Friction parameters.

    Raises:
        UnknownName: Unknown ``name`` (lists the registered ones).
        ConfigurationError: Unknown or missing parameter (lists the valid ones),
            or an invalid value.
    """
    return CONTACT_MODELS.build(name, **params)


def available_contact_models() -> list[str]:
    """Registered contact model names."""
    return list(CONTACT_MODELS)


CONTACT_MODELS.register(Spring)
CONTACT_MODELS.register(KelvinVoigt)
CONTACT_MODELS.register(HuntCrossley)
