"""Plug-ins of a scenario: classes named by registered name or import path, and worker processes.

A scenario names its controller, estimator, contact model, identifier and plant
engine by a registered name or by an import path ``"package.module:Class"``
(:func:`resolve_class` puts the scenario file's folder on ``sys.path`` first). User classes
registered in the parent process reach sweep workers through
:func:`plugins_for` and :func:`install_plugins_in_worker`.
"""

from __future__ import annotations

import os
from collections.abc import Iterable

from ..contact import CONTACT_MODELS
from ..control.presets import CONTROLLERS
from ..estimation.base import ESTIMATORS
from ..estimation.identification import IDENTIFIERS
from ..exceptions import ScenarioError, TTCAFError
from ..registry import Registry, extend_import_path, install_plugins, plugin_payload
from ..sim.engine import ENGINES

__all__ = [
    "REGISTRIES",
    "resolve_class",
    "plugin_names",
    "plugins_for",
    "install_plugins_in_worker",
]

#: The pluggable families, by registry kind.
REGISTRIES: dict[str, Registry] = {
    r.kind: r for r in (CONTROLLERS, ESTIMATORS, CONTACT_MODELS, IDENTIFIERS, ENGINES)
}


def resolve_class(registry: Registry, name: str, key: str, file: str | None) -> type:
    """The class of a registered name or import path, or a ScenarioError naming ``key``.

    For an import path (``"module:Class"``) the scenario file's folder and the
    working directory are put on ``sys.path`` (appended, when missing) first: a
    plug-in next to the file imports without ``PYTHONPATH``."""
    if isinstance(name, str) and ":" in name:
        here = [os.path.dirname(os.path.abspath(file))] if file else []
        extend_import_path([*here, os.getcwd()])
    try:
        return registry[name]
    except TTCAFError as exc:
        raise ScenarioError(str(exc), key=key, file=file) from None


def plugin_names(d: dict) -> list[tuple[Registry, list[str]]]:
    """The class names a scenario dict uses, per registry (controller, estimator, contact,
    identifier, engine)."""
    ctype = d.get("controller", {}).get("type", "ttcaf")
    etype = d.get("estimator", {}).get("type")
    if etype is None and ctype in CONTROLLERS:
        etype = CONTROLLERS[ctype].default_estimator
    return [
        (CONTROLLERS, [ctype]),
        (ESTIMATORS, [etype] if etype else []),
        (CONTACT_MODELS, [d.get("environment", {}).get("model", "spring")]),
        (IDENTIFIERS, [d.get("identification", {}).get("model", "none")]),
        (ENGINES, [d.get("simulation", {}).get("engine", "pinocchio")]),
    ]


def plugins_for(scenarios: Iterable[dict]) -> bytes | None:
    """The user classes a set of scenario dicts names, serialised for worker processes.

    None when every class is built in or named by import path. Send the
    result with each task and call :func:`install_plugins_in_worker` there.

    Raises:
        ConfigurationError: A class that cannot reach the workers (the message
            says what to do).
    """
    wanted: dict[str, tuple[Registry, set]] = {}
    for d in scenarios:
        for reg, names in plugin_names(d):
            wanted.setdefault(reg.kind, (reg, set()))[1].update(names)
    return plugin_payload((reg, sorted(names)) for reg, names in wanted.values())


def install_plugins_in_worker(payload: bytes | None) -> None:
    """Register the classes of :func:`plugins_for` (once per payload and process)."""
    install_plugins(payload, REGISTRIES)
