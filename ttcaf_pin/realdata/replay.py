"""Run a sensorless estimator over a log, causally, sample by sample.

The loop is the live loop's: at every robot sample the velocity source
(:class:`~ttcaf_pin.realdata.signals.VelocitySource`) gives ``v``, the robot's
terms are computed at ``(q, v)`` and the estimator's ``update`` gets the
torque applied over the previous period. In a log that torque is the measured
link-side ``tau`` minus the identified friction and offset (a robot's joint
torque sensors read what drives the links). A sample the log lost is not
invented: the next ``update`` integrates over the whole gap (the estimator's
period is the time since the last sample), with the last torque held.

Defaults when no gain or velocity is given: those stored in the calibration
(measured on its log); without a calibration, the same rule on the first
``PROBE_SECONDS`` of this log against the URDF model (a short free-motion
stretch at the start of a run).
"""

from __future__ import annotations

import math

import numpy as np

from ..estimation.base import make_estimator
from ..robot import Robot
from .friction import N_TERMS, LogFriction
from .log import Grid
from .regressor import filtered_signals, fit_rows, regressor, urdf_theta
from .signals import (
    VelocitySource,
    mass_samples,
    momentum_noise,
    observer_gain,
    pin_q,
    signal_stats,
)

__all__ = ["estimate_log", "probe_defaults", "PROBE_SECONDS"]

#: Length of the free-motion stretch at the start of a log used without a calibration.
PROBE_SECONDS = 3.0


def _slice(grid: Grid, n: int) -> Grid:
    return Grid(grid.T, grid.t[:n], grid.q[:n], grid.v[:n], grid.tau[:n], grid.filled[:n],
                grid.stamps[:n], grid.stats)  # fmt: skip


def probe_defaults(robot: Robot, grid: Grid, friction: LogFriction | None = None) -> dict:
    """The velocity source and observer gain from the first :data:`PROBE_SECONDS` of ``grid``."""
    n = min(len(grid), int(round(PROBE_SECONDS / grid.T)))
    g = _slice(grid, n)
    sig = signal_stats(g)
    f_fit = sig["fit_cutoff_hz"]
    qf, vf, af, tf = filtered_signals(g, f_fit)
    ks = fit_rows(g, f_fit, 2000)
    nv = robot.nv
    fr = friction or LogFriction(np.zeros((nv, N_TERMS)), (1.0, 10.0))
    Y = regressor(robot, qf, vf, af, ks, fr.scales)
    x = np.concatenate([urdf_theta(robot), fr.coeffs.reshape(-1)])
    sigma_model = np.sqrt(np.mean((Y @ x - tf[ks]) ** 2, axis=0))
    vel = sig["velocity"]
    best = None
    masses = mass_samples(robot, g, vel["use"])
    for mode, st in vel["sources"].items():
        smv = momentum_noise(masses, st["_values"], vel["reference"])
        K, j = observer_gain(sigma_model, smv, g.T)
        if best is None or K > best["gain"]:
            best = {
                "velocity": mode,
                "velocity_cutoff_hz": sig["crossover_hz"] if mode == "filtered" else None,
                "gain": K,
                "limiting_joint": j + 1,
                "velocity_lag_ms": st["lag_ms"],
                "velocity_noise_rad_s": st["error_rms"],
                "model_residual_Nm": sigma_model.tolist(),
            }
    best["gain_rule"] = (
        f"min_j sigma_model,j / sigma_Mv,j on the first {n * g.T:.3g} s (at most 0.5 / T)"
    )
    return best


def estimate_log(
    robot: Robot,
    grid: Grid,
    *,
    friction: LogFriction | None = None,
    estimator: str = "momentum",
    gain: float | None = None,
    velocity: str | None = None,
    defaults: dict | None = None,
    warmup: float = 1.0,
) -> tuple[dict, dict]:
    """Estimate the force at ``robot.frame`` over the log; returns ``(arrays, metrics)``.

    ``arrays``: ``t`` (s, robot time from the first sample), ``stamps`` (the
    host's), ``f_hat`` (N x 3, N, world), ``tau_ext`` (N x nv, N m: the
    observer's residual; ``-J^T f_hat`` for other estimators). ``metrics``:
    ``force_rms_N``, ``force_peak_N`` and ``force_mean_N`` after ``warmup``
    seconds, and how the estimator was set up (velocity, gain, noise).
    """
    d = dict(defaults or {})
    if not d:
        d = probe_defaults(robot, grid, friction)
    mode = velocity or d["velocity"]
    cutoff = d.get("velocity_cutoff_hz") if mode == "filtered" else None
    if mode == "filtered" and not cutoff:
        cutoff = signal_stats(_slice(grid, min(len(grid), int(PROBE_SECONDS / grid.T))))[
            "crossover_hz"
        ]
    src = VelocitySource(mode, grid.T, cutoff)
    params = {}
    K = gain if gain is not None else d.get("gain")
    if estimator == "momentum" and K is not None:
        params["gain"] = float(K)
    est = make_estimator(estimator, **params)
    if est.needs_measurement:
        from .log import LogError

        raise LogError(
            f"estimator {estimator!r} needs a force sensor; a log holds t, q, v, tau "
            "(use a sensorless one: momentum)"
        )
    from ..contact import Plane

    q0 = pin_q(robot, grid.q[0])
    plane = Plane(robot.frame_position(q0) + np.array([0.0, 0.0, -1e3]), [0.0, 0.0, 1.0])
    est.reset(robot, plane, grid.T, q0, grid.v[0])
    nv = robot.nv
    keep = np.flatnonzero(~grid.filled)
    F = np.zeros((keep.size, 3))
    TE = np.zeros((keep.size, nv))
    tau_prev = np.zeros(nv)
    zeros = np.zeros(nv)
    prev = None
    for i, k in enumerate(keep):
        n = 1 if prev is None else int(k - prev)
        v = src.step(grid.q[k], grid.v[k], n)  # joint angles: differences are velocities
        terms = robot.compute(pin_q(robot, grid.q[k]), v)
        est.dt = n * grid.T  # the time since the last sample (the log may have lost some)
        F[i] = est.update(grid.t[k] - grid.t[0], terms, v, zeros, tau_prev, None)
        res = getattr(est, "residual", None)
        TE[i] = res if res is not None and np.size(res) == nv else -terms.J.T @ F[i]
        tau_prev = grid.tau[k] - (friction.torque(v) if friction is not None else 0.0)
        prev = k
    t = grid.t[keep] - grid.t[0]
    w = t >= warmup
    nrm = np.linalg.norm(F, axis=1)
    metrics = {
        "estimator": estimator,
        "frame": robot.frame,
        "samples": int(keep.size),
        "warmup_s": warmup,
        "force_rms_N": float(np.sqrt(np.mean(nrm[w] ** 2))) if w.any() else math.nan,
        "force_peak_N": float(nrm[w].max()) if w.any() else math.nan,
        "force_mean_N": F[w].mean(axis=0).tolist() if w.any() else [math.nan] * 3,
        "velocity": src.describe(),
        "tuning": est.tuned(),
        "defaults": d,
        "calibrated": friction is not None,
        "grid": grid.stats,
    }
    return {"t": t, "stamps": grid.stamps[keep], "f_hat": F, "tau_ext": TE}, metrics
