"""Joint friction identified from a log: offset, viscous and two sigmoid terms.

Per joint ``i`` (N m, ``v`` in rad/s):

    tau_f,i(v) = o_i + b_i v + c_i tanh(v / s_1) + d_i tanh(v / s_2)

``o_i`` is the torque sensor's offset (and any constant torque the model does
not know), ``b_i`` the viscous term, ``c_i tanh(v / s_1)`` a smoothed Coulomb
term and ``d_i tanh(v / s_2)`` a wider sigmoid; with ``d_i < 0`` the pair
falls from ``c_i + d_i`` toward ``c_i`` above ``s_2`` (a Stribeck-like dip),
with ``d_i > 0`` it rises. The model is linear in its coefficients, so it is
fitted together with the inertial parameters. The scales are set from the
data: ``s_1`` three times the estimator's velocity noise (the Coulomb term
must not switch on noise at rest), ``s_2 = 10 s_1``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["LogFriction", "N_TERMS"]

#: Coefficients per joint: offset, viscous, tanh(v/s1), tanh(v/s2).
N_TERMS = 4


class LogFriction:
    """Joint friction and torque offsets (see the module doc).

    Args:
        coeffs: ``(nv, 4)`` coefficients ``o, b, c, d`` (N m, N m s/rad, N m, N m).
        scales: ``(s_1, s_2)`` (rad/s), > 0.
    """

    def __init__(self, coeffs, scales):
        self.coeffs = np.asarray(coeffs, dtype=float).reshape(-1, N_TERMS)
        self.scales = np.asarray(scales, dtype=float).reshape(2)

    @property
    def nv(self) -> int:
        return self.coeffs.shape[0]

    @staticmethod
    def basis(v: np.ndarray, scales) -> np.ndarray:
        """``(..., nv, 4)`` basis values at velocities ``v`` (``(..., nv)``)."""
        v = np.asarray(v, dtype=float)
        s1, s2 = float(scales[0]), float(scales[1])
        return np.stack([np.ones_like(v), v, np.tanh(v / s1), np.tanh(v / s2)], axis=-1)

    def torque(self, v: np.ndarray) -> np.ndarray:
        """Friction torque plus offset (N m) at velocity ``v`` (``(nv,)`` or ``(N, nv)``)."""
        return np.einsum("...jk,jk->...j", self.basis(v, self.scales), self.coeffs)

    def without_offset(self) -> LogFriction:
        """The friction alone: a torque sensor's offset is in what it reads, not in what the
        joint needs (what a controller's feed-forward uses)."""
        c = self.coeffs.copy()
        c[:, 0] = 0.0
        return LogFriction(c, self.scales)

    def params(self) -> dict:
        return self.to_dict()

    def to_dict(self) -> dict:
        c = self.coeffs
        return {
            "offset_Nm": c[:, 0].tolist(),
            "viscous_Nms": c[:, 1].tolist(),
            "coulomb_Nm": c[:, 2].tolist(),
            "sigmoid_Nm": c[:, 3].tolist(),
            "scales_rad_s": self.scales.tolist(),
        }
