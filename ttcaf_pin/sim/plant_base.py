"""The plant base: what the closed loop needs from a simulated robot and its contact.

Every engine implements :class:`BasePlant` (the library's own plant
:class:`~ttcaf_pin.sim.plant.Plant`, its moving-surface variant
:class:`~ttcaf_pin.sim.moving_plant.MovingPlant`, MuJoCo's
:class:`~ttcaf_pin.sim.mujoco_plant.MujocoPlant`) and the loop
(:func:`~ttcaf_pin.sim.loop.simulate`) calls only its methods. Nothing here
imports the loop or an engine.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

__all__ = ["INTEGRATORS", "BasePlant"]

#: Integrators a plant steps with (:attr:`~ttcaf_pin.sim.config.SimulationConfig.integrator`).
INTEGRATORS = ("rk4", "semi-implicit-euler")


class BasePlant(ABC):
    """What :func:`~ttcaf_pin.sim.loop.simulate` needs from a plant (the simulated robot
    and its contact).

    The loop calls :meth:`contact_force` once per control sample (then reads
    :attr:`point`), :meth:`advance` once per control period, and
    :meth:`effective_mass` once before the run; :meth:`info` goes into the
    metrics as ``engine_params``.
    """

    engine = ""

    @abstractmethod
    def contact_force(self, q, v):
        """``(f, delta, delta_dot, J)`` at ``(q, v)``: world force the robot applies (N),
        penetration (m), its rate (m/s), linear contact Jacobian (3 x nv)."""

    @property
    @abstractmethod
    def point(self) -> np.ndarray:
        """Contact point (m, world) at the last :meth:`contact_force`."""

    @abstractmethod
    def step(self, q, v, tau, h: float, integrator: str):
        """Advance ``(q, v)`` by ``h`` seconds under constant ``tau``; returns ``(q, v)``."""

    def advance(self, q, v, tau, h: float, n: int, integrator: str):
        """``n`` steps of :meth:`step` (one control period under the held ``tau``)."""
        for _ in range(n):
            q, v = self.step(q, v, tau, h, integrator)
        return q, v

    @abstractmethod
    def effective_mass(self, q) -> float:
        """Mass (kg) the contact sees along the normal."""

    def info(self) -> dict:
        """Engine description for the metrics."""
        return {"engine": self.engine}
