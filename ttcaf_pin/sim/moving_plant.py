"""The own plant against a moving surface (:class:`~ttcaf_pin.surfaces.motion.MovingSurface`).

:class:`MovingPlant` is :class:`~ttcaf_pin.sim.plant.Plant` with a clock: the
surface is evaluated at the time of every integration stage (RK4: ``t``,
``t + h/2``, ``t + h/2``, ``t + h``; semi-implicit Euler: ``t``), and the
contact law reads the velocity relative to the surface, ``J v - o'(t)``. Its
clock starts at 0 and advances by ``h`` per step, the loop's ``k dt`` at every
control sample (``substeps h = dt``).
"""

from __future__ import annotations

import pinocchio as pin

from ..surfaces.motion import MovingSurface
from .plant import Plant

__all__ = ["MovingPlant"]


class MovingPlant(Plant):
    """:class:`~ttcaf_pin.sim.plant.Plant` whose ``plane`` is a :class:`MovingSurface`."""

    engine = "pinocchio"

    def __init__(self, robot, plane: MovingSurface, contact, model=None, friction=None):
        super().__init__(robot, plane, contact, model=model, friction=friction)
        self._t = 0.0
        self._stages = (0.0,)
        self._stage = 0
        plane.set_time(0.0)

    @property
    def time(self) -> float:
        """The plant's clock (s): the time of the state it was last stepped to."""
        return self._t

    def set_clock(self, t: float) -> None:
        """Set the clock and the surface's time to ``t`` (s): where a compiled run ended."""
        self._t = float(t)
        self.plane.set_time(self._t)

    def contact_force(self, q, v):
        m, d, fid = self.model, self.data, self.fid
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacement(m, d, fid)
        J = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        f, delta, ddot = self.contact.force(self.plane, self._p, J @ v - self.plane.velocity)
        return f, delta, ddot, J

    def acceleration(self, q, v, tau):
        if self._stage < len(self._stages):
            self.plane.set_time(self._stages[self._stage])
            self._stage += 1
        return super().acceleration(q, v, tau)

    def step(self, q, v, tau, h, integrator):
        t = self._t
        if integrator == "rk4":
            self._stages = (t, t + 0.5 * h, t + 0.5 * h, t + h)
        else:
            self._stages = (t,)
        self._stage = 0
        out = super().step(q, v, tau, h, integrator)
        self._t = t + h
        self._stages = ()
        self.plane.set_time(self._t)
        return out

    def advance(self, q, v, tau, h, n, integrator):
        t0 = self._t
        for i in range(n):
            self._t = t0 + i * h  # no drift of the clock over a run
            q, v = self.step(q, v, tau, h, integrator)
        return q, v

    def info(self) -> dict:
        return {"engine": self.engine, "surface_motion": self.plane.info()["motion"]}
