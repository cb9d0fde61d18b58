"""How to run the closed loop: :class:`SimulationConfig` (durations in s, rates in Hz).

The ``[simulation]`` table of a scenario; :func:`~ttcaf_pin.sim.loop.simulate`
reads it, and so do the plant step planner and the engines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import ConfigurationError
from . import native
from .engine import ENGINES, resolve_engine
from .plant_base import INTEGRATORS

__all__ = ["SimulationConfig", "ENGINES"]


@dataclass
class SimulationConfig:
    """How to run the closed loop.

    Attributes:
        duration: Simulated time (s).
        control_rate: Controller sampling rate (Hz); zero-order hold between samples.
        integrator: ``"rk4"`` or ``"semi-implicit-euler"``.
        substeps: Plant steps per control period, or ``"auto"`` (default): the
            fewest steps with ``omega h <= 0.3`` on the stiffest contact the
            task reaches (``omega = sqrt(k / m_eff)``), i.e. a tenth of the
            RK4 stability limit ``2.83``, for accuracy as well as stability.
        q_noise, v_noise: Standard deviation of the seeded Gaussian noise on the
            measured ``q`` (rad or m) and ``v`` (rad/s or m/s).
        seed: Seed of the measurement noise.
        max_speed: A joint speed above this (rad/s) is a divergence; default
            ``None``: 10 x the largest URDF velocity limit (1000 rad/s if none).
        max_position_error: A contact point farther than this (m) from its
            reference is a divergence (a run-away loop that the torque limits
            keep from going non-finite).
        check_step: Refuse a plant step that cannot be stable on the contact.
        log_every: Keep every ``log_every``-th control sample in the log (1: all).
            The loop still runs every sample; the metrics are computed on the
            kept samples. Long runs use it to bound the log's memory.
        engine: The plant engine: a name registered in
            :data:`~ttcaf_pin.sim.engine.ENGINES` (``"pinocchio"``, ``"mujoco"`` or a
            user engine of :func:`~ttcaf_pin.sim.engine.register_engine`) or an import
            path ``"package.module:Class"`` of an :class:`~ttcaf_pin.sim.engine.Engine`.
        mujoco_contact: MuJoCo's contact (``engine = "mujoco"``): ``"calibrated"``
            (soft contact matched to the contact law), ``"native"`` (the
            ``mujoco_*`` parameters below) or ``"law"`` (the contact law applied
            as a force); see :mod:`ttcaf_pin.sim.mujoco_plant`.
        mujoco_solref, mujoco_solimp, mujoco_friction, mujoco_condim: MuJoCo's
            ``solref`` (2), ``solimp`` (5), ``friction`` (1 to 5 numbers) and
            ``condim`` (1, 3, 4, 6) of ``"native"``; ``None``: MuJoCo's default.
        backend: Who runs the closed loop, one of :data:`~ttcaf_pin.native.BACKENDS`:
            ``"auto"`` (default) the compiled loop when it covers the run, else
            Python; ``"native"`` the compiled loop or a :class:`ConfigurationError`
            naming what it does not cover; ``"python"`` the reference loop.
    """

    duration: float
    control_rate: float = 1000.0
    integrator: str = "rk4"
    substeps: int | str = "auto"
    q_noise: float = 0.0
    v_noise: float = 0.0
    seed: int = 0
    measurement: str = "exact"
    max_speed: float | None = None
    max_position_error: float = 0.5
    check_step: bool = True
    log_every: int = 1
    engine: str = "pinocchio"
    mujoco_contact: str = "calibrated"
    mujoco_solref: tuple | None = None
    mujoco_solimp: tuple | None = None
    mujoco_friction: tuple | None = None
    mujoco_condim: int | None = None
    backend: str = "auto"

    def __post_init__(self):
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ConfigurationError(f"duration must be > 0 s, got {self.duration!r}")
        if not (math.isfinite(self.control_rate) and self.control_rate > 0):
            raise ConfigurationError(f"control_rate must be > 0 Hz, got {self.control_rate!r}")
        if self.integrator not in INTEGRATORS:
            raise ConfigurationError(
                f"unknown integrator {self.integrator!r}; valid: {', '.join(INTEGRATORS)}"
            )
        if self.substeps == "auto":
            pass
        elif isinstance(self.substeps, bool) or not isinstance(self.substeps, int | np.integer):
            raise ConfigurationError(
                f"substeps must be an integer >= 1 or 'auto', got {self.substeps!r}"
            )
        elif self.substeps < 1:
            raise ConfigurationError(f"substeps must be an integer >= 1, got {self.substeps!r}")
        if (
            isinstance(self.log_every, bool)
            or not isinstance(self.log_every, int | np.integer)
            or self.log_every < 1
        ):
            raise ConfigurationError(f"log_every must be an integer >= 1, got {self.log_every!r}")
        for k in ("q_noise", "v_noise"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigurationError(f"{k} must be >= 0, got {v!r}")
        from ..realdata.measurement import measurement_model

        measurement_model(self.measurement)  # "exact" | "realistic" (ttcaf_pin.realdata)
        self._check_engine()
        if self.backend not in native.BACKENDS:
            raise ConfigurationError(
                f"unknown backend {self.backend!r}; valid: {', '.join(native.BACKENDS)}"
            )

    def _check_engine(self) -> None:
        resolve_engine(self.engine)  # a registered name or an import path
        contacts = ("calibrated", "native", "law")
        if self.mujoco_contact not in contacts:
            raise ConfigurationError(
                f"unknown mujoco_contact {self.mujoco_contact!r}; valid: {', '.join(contacts)}"
            )
        for k, sizes in (("mujoco_solref", (2,)), ("mujoco_solimp", (3, 5)),
                         ("mujoco_friction", (1, 2, 3, 4, 5))):  # fmt: skip
            val = getattr(self, k)
            if val is None:
                continue
            arr = np.asarray(val, dtype=float).reshape(-1)
            if arr.size not in sizes or not np.all(np.isfinite(arr)):
                raise ConfigurationError(
                    f"{k} must be {' or '.join(map(str, sizes))} finite numbers, got {val!r}"
                )
            if k == "mujoco_friction" and np.any(arr < 0):
                raise ConfigurationError(f"{k} must be >= 0, got {val!r}")
            setattr(self, k, tuple(float(x) for x in arr))
        if self.mujoco_condim is not None and self.mujoco_condim not in (1, 3, 4, 6):
            raise ConfigurationError(
                f"mujoco_condim must be 1, 3, 4 or 6, got {self.mujoco_condim!r}"
            )

    @property
    def dt(self) -> float:
        return 1.0 / self.control_rate
