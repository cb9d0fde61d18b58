"""The joint reference sampled at the control period: ``q_d, qdot_d, qddot_d`` (rad, s)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import ReferenceEnded

__all__ = ["JointTrajectory"]


@dataclass
class JointTrajectory:
    """Joint reference sampled at the control period.

    Attributes:
        dt: Sample period (s). Sample ``k`` is at ``t = k dt``.
        q: (N, nq) Pinocchio configurations.
        v: (N, nv) joint velocities.
        a: (N, nv) joint accelerations.
        p: (N, 3) reference contact points (world, m).
    """

    dt: float
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    p: np.ndarray

    def __len__(self) -> int:
        return self.q.shape[0]

    def index(self, t: float) -> int:
        """Index of the sample a controller uses at time ``t`` (s): the nearest one.

        Raises:
            ReferenceEnded: ``t`` is outside the reference (nothing is clamped).
        """
        x = t * (1.0 / self.dt) + 0.5
        k = int(x)
        if x < 0 or k >= len(self):
            raise ReferenceEnded(
                f"t = {t:.6g} s is outside the joint reference, which covers "
                f"[0, {(len(self) - 1) * self.dt:.6g}] s"
            )
        return k
