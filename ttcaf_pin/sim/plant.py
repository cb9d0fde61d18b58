"""The library's own plant: the rigid arm through Pinocchio's ``aba`` plus the contact law.

The plant is ``M(q) a + h(q, v) = tau - J(q)^T f`` (convention (1'), docs/theory.md)
with ``f`` the contact model's force (N, world) at the current state, integrated
with RK4 or semi-implicit (symplectic) Euler steps of ``h`` seconds. It has its
own Pinocchio ``Data``, so it never disturbs the controller's buffers.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..contact import ContactModel, Plane
from ..exceptions import ConfigurationError
from ..robot import Robot
from .plant_base import INTEGRATORS, BasePlant

__all__ = ["Plant"]


class Plant(BasePlant):
    """Rigid arm + contact model, integrated with RK4 or semi-implicit Euler.

    ``model`` (default ``robot.model``) is the arm actually simulated, e.g. a
    perturbed copy from :mod:`ttcaf_pin.sim.plant_model` (same joints and frames);
    ``friction`` (a :class:`~ttcaf_pin.sim.plant_model.JointFriction` or ``None``)
    is subtracted from the applied torque: ``M a + h = tau - J^T f - tau_f(v)``.
    """

    engine = "pinocchio"

    def __init__(
        self, robot: Robot, plane: Plane, contact: ContactModel, model=None, friction=None
    ):
        self.robot = robot
        self.model = robot.model if model is None else model
        self.data = self.model.createData()
        self.friction = friction if friction else None
        self.fid = robot.frame_id
        self.plane = plane
        self.contact = contact
        self._plain = robot.all_plain
        pin.framesForwardKinematics(self.model, self.data, pin.neutral(self.model))
        self._p = self.data.oMf[self.fid].translation  # a view, updated in place

    @property
    def point(self) -> np.ndarray:
        """Contact point (m, world) at the last :meth:`contact_force` (a view)."""
        return self._p

    def contact_force(
        self, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, float, float, np.ndarray]:
        """``(f, delta, delta_dot, J)`` at ``(q, v)``: world force the robot applies."""
        m, d, fid = self.model, self.data, self.fid
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacement(m, d, fid)
        J = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        f, delta, ddot = self.contact.force(self.plane, self._p, J @ v)
        return f, delta, ddot, J

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint acceleration (nv) of the plant at ``(q, v)`` under ``tau``."""
        f, delta, _, J = self.contact_force(q, v)
        if delta > 0.0:
            tau = tau - f @ J  # f @ J == J^T f, without a strided transpose
        if self.friction is not None:
            tau = tau - self.friction.torque(v)
        return pin.aba(self.model, self.data, q, v, tau)

    def step(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float, integrator: str
    ) -> tuple[np.ndarray, np.ndarray]:
        """Advance ``(q, v)`` by ``h`` seconds under constant ``tau``."""
        if integrator == "rk4":
            acc, plain, hh = self.acceleration, self._plain, 0.5 * h
            a1 = acc(q, v, tau)
            v2 = v + hh * a1
            q2 = q + hh * v if plain else pin.integrate(self.model, q, hh * v)
            a2 = acc(q2, v2, tau)
            v3 = v + hh * a2
            q3 = q + hh * v2 if plain else pin.integrate(self.model, q, hh * v2)
            a3 = acc(q3, v3, tau)
            v4 = v + h * a3
            q4 = q + h * v3 if plain else pin.integrate(self.model, q, h * v3)
            a4 = acc(q4, v4, tau)
            # x + h/6 (k1 + 2 k2 + 2 k3 + k4), with few temporaries
            v2 += v3
            v2 *= 2.0
            v2 += v
            v2 += v4
            v2 *= h / 6.0
            a2 += a3
            a2 *= 2.0
            a2 += a1
            a2 += a4
            a2 *= h / 6.0
            a2 += v
            q_new = q + v2 if plain else pin.integrate(self.model, q, v2)
            return q_new, a2
        if integrator != "semi-implicit-euler":
            raise ConfigurationError(
                f"unknown integrator {integrator!r}; valid: {', '.join(INTEGRATORS)}"
            )
        a = self.acceleration(q, v, tau)
        v_new = v + h * a
        q_new = q + h * v_new if self._plain else pin.integrate(self.model, q, h * v_new)
        return q_new, v_new

    def friction_rate(self, q) -> float:
        """Fastest decay rate (1/s) of the joint friction at ``q`` (0 without friction)."""
        if self.friction is None:
            return 0.0
        Minv = pin.computeMinverse(self.model, self.data, q)
        return self.friction.max_rate(np.triu(Minv) + np.triu(Minv, 1).T)

    def effective_mass(self, q: np.ndarray) -> float:
        """Mass (kg) the contact sees along the normal, ``1 / (n^T J M^-1 J^T n)``."""
        m, d = self.model, self.data
        pin.computeMinverse(m, d, q)
        Minv = np.triu(d.Minv) + np.triu(d.Minv, 1).T
        J = pin.computeFrameJacobian(m, d, q, self.fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        n = self.plane.normal
        w = float(n @ J @ Minv @ J.T @ n)
        return 1.0 / w if w > 0 else math.inf
