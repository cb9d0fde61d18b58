"""Scenario files (TOML) <-> objects, and the paper preset.

A :class:`Scenario` is one contact task: robot, surface, environment, path and
force profile, controller, estimator, simulation settings. The TOML file of
docs/scenario.md, the Python API and the CLI are three views of it:

    sc = Scenario.from_toml("wall.toml")        # or paper_scenario(), or Scenario(...)
    result = sc.run()                            # a simulation.Result
    sc.to_toml()                                 # back to text

Validation is strict: an unknown or misspelled key, a wrong type, a
non-finite number, a non-positive physical parameter, a zero normal or an
unknown name raises :class:`~ttcaf_pin.exceptions.ScenarioError` naming the key
and the file.

``surface.normal`` is normalised when the scenario is built: any non-zero
vector pointing to the free side is accepted (``[0, -1, 3]`` is a slope) and
the stored scenario keeps what was written. :class:`~ttcaf_pin.contact.Plane`
itself, the Python object, insists on a unit normal.

The modules: :mod:`~ttcaf_pin.scenario.schema` (the keys and their docs),
:mod:`~ttcaf_pin.scenario.tomlio` (TOML text), :mod:`~ttcaf_pin.scenario.plugins`
(classes by name or import path, worker processes),
:mod:`~ttcaf_pin.scenario.validate`, :mod:`~ttcaf_pin.scenario.build` (the
objects of a run, :class:`Built`), :mod:`~ttcaf_pin.scenario.run`,
:mod:`~ttcaf_pin.scenario.core` (:class:`Scenario`),
:mod:`~ttcaf_pin.scenario.presets` (the paper's); and the steps around a run:
:mod:`~ttcaf_pin.scenario.preflight`, :mod:`~ttcaf_pin.scenario.calibration`,
:mod:`~ttcaf_pin.scenario.compare` (imported on use).
"""

from __future__ import annotations

from .build import Built
from .core import Scenario
from .plugins import REGISTRIES, install_plugins_in_worker, plugins_for
from .presets import PAPER_TOML, load_scenario, paper_scenario
from .schema import IDENTIFIED_CONTROLLERS, KEY_DOCS, OPEN_SECTIONS, SCHEMA
from .tomlio import read_toml, set_dotted
from .validate import ScenarioUnreachablePath, ScenarioURDFError

__all__ = [
    "Scenario",
    "paper_scenario",
    "PAPER_TOML",
    "load_scenario",
    "SCHEMA",
    "KEY_DOCS",
    "REGISTRIES",
    "ScenarioUnreachablePath",
    "ScenarioURDFError",
    "plugins_for",
    "install_plugins_in_worker",
    "read_toml",
    "set_dotted",
    "Built",
    "OPEN_SECTIONS",
    "IDENTIFIED_CONTROLLERS",
]
