"""Old import path of the closed-loop simulation, split in :mod:`ttcaf_pin.sim` (kept working).

Every public name the module had, from where it lives now: the plant base
(:mod:`~ttcaf_pin.sim.plant_base`), the own plant (:mod:`~ttcaf_pin.sim.plant`),
the engine choice (:mod:`~ttcaf_pin.sim.engine`), the configuration
(:mod:`~ttcaf_pin.sim.config`), the metrics (:mod:`~ttcaf_pin.sim.metrics`),
the result (:mod:`~ttcaf_pin.sim.result`), the plant step
(:mod:`~ttcaf_pin.sim.step_plan`), the loop (:mod:`~ttcaf_pin.sim.loop`) and
the warnings of a run (:mod:`~ttcaf_pin.sim.run_warnings`).
"""

from .sim.config import ENGINES, SimulationConfig
from .sim.engine import Engine, make_plant, register_engine
from .sim.loop import simulate
from .sim.metrics import compute_metrics, identification_metrics
from .sim.plant import Plant
from .sim.plant_base import INTEGRATORS, BasePlant
from .sim.result import Result
from .sim.run_warnings import WARN_ESTIMATE_PCT, WARN_PEAK_PCT, tracking_warnings
from .sim.step_plan import StepPlan, plan_plant_step

__all__ = [
    "SimulationConfig",
    "BasePlant",
    "Plant",
    "make_plant",
    "Result",
    "StepPlan",
    "plan_plant_step",
    "simulate",
    "compute_metrics",
    "identification_metrics",
    "INTEGRATORS",
    "ENGINES",
    "Engine",
    "register_engine",
    "tracking_warnings",
    "WARN_PEAK_PCT",
    "WARN_ESTIMATE_PCT",
]
