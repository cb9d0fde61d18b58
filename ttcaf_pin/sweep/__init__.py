"""Parameter sweeps: many scenario variants, run as independent tasks.

A sweep file names a base scenario and the values of some of its keys::

    base = "wall.toml"                       # scenario file (relative to this file) or "paper"
    mode = "product"                         # every combination; "zip": i-th value of each axis
    [set]                                    # optional: fixed overrides for every variant
    duration = 5.0
    [axes]                                   # any scenario key, dotted
    "environment.stiffness" = [43.45, 86.9, 173.8]
    "controller.type" = ["ttcaf", "ttca", "spr"]
    "simulation.seed" = { range = [0, 20] }  # or { linspace = [start, stop, num] }

Every variant is validated as a scenario before anything runs. The tasks go
through one :class:`concurrent.futures.Executor`-shaped interface: a local
process pool (default), a Dask cluster (``executor="dask"``, optional
dependency ``ttcaf-pin[dask]``), the calling process (``"serial"``), or any
executor you pass. A failing variant is recorded with its error and never
stops the sweep. With ``out``, each finished variant is stored in
``out/variants/<hash>.json`` (hash of its canonical scenario dict), so a rerun
skips what is done; ``sweep.csv``, ``sweep.md`` and ``sweep.png`` are written
at the end.

Rules:

* When a variant's ``controller.type`` differs from the base's and no
  ``estimator.*`` key is swept or set: if the new controller's default
  estimator is the estimator of the base (its ``estimator.type``, or the base
  controller's default), the variant keeps the base's ``[estimator]`` table
  (the paper's adaptation gain stays with the fuzzy estimator, as in
  :func:`~ttcaf_pin.scenario.paper_scenario`); otherwise it uses the new
  controller's default estimator with its default settings.
* When a variant has measurement noise (``simulation.q_noise`` or
  ``v_noise`` > 0) and ``simulation.seed`` is neither an axis, nor set, nor in
  the base file, its seed is a stable hash of the variant: reproducible, and
  independent between variants.
* A ``robot.urdf`` / ``robot.package_dirs`` path relative to the base
  scenario file is made absolute (workers need the same file system).

The package's modules: :mod:`~ttcaf_pin.sweep.spec` (the sweep file and its
variants), :mod:`~ttcaf_pin.sweep.executors` (where the tasks run),
:mod:`~ttcaf_pin.sweep.run` (:func:`run_sweep`, the result cache),
:mod:`~ttcaf_pin.sweep.report` (table, markdown, figure) and
:mod:`~ttcaf_pin.sweep.cli` (``ttcaf-pin sweep``).
"""

from __future__ import annotations

from .cli import MAX_VARIANTS, run_sweep_cli
from .executors import SerialExecutor
from .report import PLOT_METRIC, TIMING_METRICS, SweepTable, sweep_figure
from .run import run_sweep, run_variant
from .spec import MODES, SWEEP_KEYS, SweepSpec, Variant, canonical_json, load_sweep, variant_hash

__all__ = [
    "SweepSpec",
    "Variant",
    "SweepTable",
    "SerialExecutor",
    "run_sweep",
    "run_variant",
    "variant_hash",
    "sweep_figure",
    "run_sweep_cli",
    "canonical_json",
    "load_sweep",
    "SWEEP_KEYS",
    "MODES",
    "PLOT_METRIC",
    "MAX_VARIANTS",
    "TIMING_METRICS",
]
