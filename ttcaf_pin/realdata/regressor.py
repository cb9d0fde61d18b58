"""The joint-torque regressor of a robot log: filtered signals, the rows a fit uses, ``[Y | F]``.

``tau = Y(q, v, a) theta + F(v) phi``: ``Y`` is Pinocchio's joint torque
regressor (10 inertial parameters per body), ``F`` the friction basis of
:class:`~ttcaf_pin.realdata.friction.LogFriction`. Shared by the fit
(:mod:`~ttcaf_pin.realdata.fit`) and the replay's probe
(:mod:`~ttcaf_pin.realdata.replay`).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..robot import Robot
from .friction import N_TERMS, LogFriction
from .log import Grid
from .signals import pin_q, zero_phase

__all__ = ["urdf_theta", "filtered_signals", "fit_rows", "regressor"]


def urdf_theta(robot: Robot) -> np.ndarray:
    """The URDF's inertial parameters (10 per body, Pinocchio order)."""
    m = robot.model
    return np.concatenate([m.inertias[j].toDynamicParameters() for j in range(1, m.njoints)])


def filtered_signals(grid: Grid, f_fit: float):
    """``q``, ``v``, ``a`` and ``tau`` through the zero-phase low-pass at ``f_fit`` [Hz]
    (``v`` and ``a``: central differences of the filtered ``q``)."""
    qf = zero_phase(grid.q, f_fit, grid.T)
    vf = np.gradient(qf, grid.T, axis=0)
    af = np.gradient(vf, grid.T, axis=0)
    return qf, vf, af, zero_phase(grid.tau, f_fit, grid.T)


def fit_rows(grid: Grid, f_fit: float, max_rows: int) -> np.ndarray:
    """Samples the fit uses: not filled, not next to a filled one, away from the filter's edges."""
    near = np.convolve(grid.filled.astype(float), np.ones(5), "same") > 0
    edge = int(min(len(grid) // 10, round(1.0 / (f_fit * grid.T))))
    ks = np.arange(edge, len(grid) - edge)
    ks = ks[~near[ks]]
    return ks[:: max(1, ks.size // max_rows)]


def regressor(robot: Robot, qf, vf, af, ks, scales) -> np.ndarray:
    """``[Y(q, v, a) | F(v)]`` at the samples ``ks``: shape ``(len(ks), nv, n_params)``
    (the inertial parameters, then the friction terms per joint)."""
    m, d = robot.model, robot.model.createData()
    nv = robot.nv
    n_in = 10 * (m.njoints - 1)
    Y = np.zeros((ks.size, nv, n_in + N_TERMS * nv))
    idx = np.arange(nv)
    for i, k in enumerate(ks):
        Y[i, :, :n_in] = pin.computeJointTorqueRegressor(m, d, pin_q(robot, qf[k]), vf[k], af[k])
    B = LogFriction.basis(vf[ks], scales)  # (N, nv, 4)
    for c in range(N_TERMS):
        Y[:, idx, n_in + N_TERMS * idx + c] = B[:, :, c]
    return Y
