"""Identify a robot's dynamics and joint friction from a free-motion log.

    tau = Y(q, v, a) theta + F(v) phi

``Y`` is Pinocchio's joint torque regressor (10 inertial parameters per body,
:mod:`ttcaf_pin.scenario.calibration`), ``F`` the friction basis of
:class:`~ttcaf_pin.realdata.friction.LogFriction` (offset, viscous, two
sigmoids per joint). The log is first put on the robot's grid
(:func:`~ttcaf_pin.realdata.log.robot_grid`); ``q`` and ``tau`` go through the
same zero-phase low-pass at ``f_fit`` (from the data,
:mod:`ttcaf_pin.realdata.signals`), ``v`` and ``a`` are central differences of
the filtered ``q`` (no lag: the recorded velocity's lag would bias the fit),
filled samples and the filter's edges are left out.

**Prior.** A ridge toward the URDF in column-normalised units,
``min |Y theta - tau|^2 + lambda |theta - theta_0|^2``, ``lambda = ridge
sigma_max^2`` with ``ridge = 1e-8``: only the directions the motion does not
excite (singular values below ``1e-4 sigma_max``) stay at the URDF; a real
difference such as a 0.76 kg hand the URDF has and the robot not is followed.

**Identifiable subspace.** The singular values of the normalised regressor;
``rank`` counts those above ``1e-6 sigma_max`` and ``identifiable`` gives per
parameter the length of its unit vector's projection onto the excited right
singular vectors (1: identified, 0: only the prior). The body masses are not
identifiable one by one on a serial arm; what is, the gravity load the model
predicts, is reported as ``payload_change_kg``: the point mass at the frame
that best explains the change of the gravity torques from the URDF.

**Checks** (:class:`~ttcaf_pin.realdata.log.LogError`, one line): too short
(under ``MIN_SECONDS`` or fewer samples than parameters), too little
excitation (a joint whose motion stays under ``MIN_RANGE`` rad or
``MIN_SPEED`` rad/s RMS), contact in the log (the fitted residual, mapped to a
force at the frame, holds a sustained force: the mean over any
``CONTACT_WINDOW`` s window above ``max(CONTACT_FORCE, 6 x`` its median``)``;
the fit is refitted (up to 4 times) without windows above ``max(2 x`` the
median, ``CONTACT_FORCE / 2)`` first, so that a contact does not hide in the
parameters).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..robot import Robot
from .friction import N_TERMS, LogFriction
from .log import Grid, LogError
from .regressor import filtered_signals, fit_rows, regressor, urdf_theta
from .signals import mass_samples, momentum_noise, observer_gain, pin_q, signal_stats

__all__ = ["LogCalibration", "calibrate_log", "identified_robot", "residual_stats"]

MIN_SECONDS = 2.0
MIN_RANGE = 0.02
MIN_SPEED = 0.01
CONTACT_WINDOW = 0.25
CONTACT_FORCE = 5.0
#: Regressor rows used at most (a stride keeps the fit fast on long logs).
MAX_FIT_SAMPLES = 6000


@dataclass
class LogCalibration:
    """What :func:`calibrate_log` found.

    Attributes:
        theta: Identified inertial parameters (10 per body, Pinocchio order).
        theta_urdf: The URDF's.
        friction: :class:`LogFriction`.
        estimator: The estimator's defaults derived from the log (``velocity``,
            ``velocity_cutoff_hz``, ``gain``, and the noise they came from).
        info: JSON-ready fit report.
        fit: Arrays for figures: ``t``, ``tau`` (filtered measured), ``tau_urdf``,
            ``tau_identified``.
    """

    theta: np.ndarray
    theta_urdf: np.ndarray
    friction: LogFriction
    estimator: dict
    info: dict
    fit: dict = field(repr=False, default_factory=dict)


def identified_robot(robot: Robot, theta: np.ndarray) -> Robot:
    """A copy of ``robot`` with the bodies' inertial parameters set to ``theta``."""
    model = pin.Model(robot.model)
    for j in range(1, model.njoints):
        model.inertias[j] = pin.Inertia.FromDynamicParameters(
            np.asarray(theta[10 * (j - 1) : 10 * j])
        )
    return Robot(
        model,
        robot.visual_model,
        robot.collision_model,
        robot.frame,
        robot.name,
        posture=robot.posture,
        urdf_path=robot.urdf_path,
        package_dirs=robot.package_dirs,
        locked_joints=robot.locked_joints,
    )


def _check_excitation(grid: Grid, vf: np.ndarray, path: str) -> None:
    dur = len(grid) * grid.T
    if dur < MIN_SECONDS:
        raise LogError(
            f"{path}: too short to identify: {dur:.3g} s of samples (at least {MIN_SECONDS:g} s)"
        )
    rng = np.ptp(grid.q, axis=0)
    spd = np.sqrt(np.mean(vf**2, axis=0))
    still = [i + 1 for i in range(grid.nv) if rng[i] < MIN_RANGE or spd[i] < MIN_SPEED]
    if still:
        j = still[0] - 1
        raise LogError(
            f"{path}: too little excitation to identify: joint(s) {', '.join(map(str, still))} "
            f"barely move (joint {j + 1}: range {rng[j]:.3g} rad, speed {spd[j]:.3g} rad/s RMS; "
            f"needs >= {MIN_RANGE:g} rad and >= {MIN_SPEED:g} rad/s)"
        )


def _payload_change(robot: Robot, ident: Robot, qs: np.ndarray) -> float:
    """Point mass at the frame (kg) that best explains ``g_identified - g_urdf`` on the poses."""
    gvec = np.asarray(robot.model.gravity.linear)
    num = den = 0.0
    for q in (pin_q(robot, a) for a in qs):
        dg = pin.computeGeneralizedGravity(ident.model, ident.data, q).copy()
        dg -= pin.computeGeneralizedGravity(robot.model, robot.data, q)
        pin.computeJointJacobians(robot.model, robot.data, q)
        pin.updateFramePlacements(robot.model, robot.data)
        J = pin.getFrameJacobian(robot.model, robot.data, robot.frame_id, pin.LOCAL_WORLD_ALIGNED)[
            :3
        ]
        u = -J.T @ gvec  # the gravity torque of 1 kg at the frame
        num += float(u @ dg)
        den += float(u @ u)
    return num / den if den > 0 else 0.0


def _force_of(robot: Robot, qs: np.ndarray, res: np.ndarray) -> np.ndarray:
    """|f| of the residual torques through the 3-D force map at the frame."""
    out = np.empty(len(qs))
    for i, (a, r) in enumerate(zip(qs, res)):
        q = pin_q(robot, a)
        pin.computeJointJacobians(robot.model, robot.data, q)
        pin.updateFramePlacements(robot.model, robot.data)
        J = pin.getFrameJacobian(robot.model, robot.data, robot.frame_id, pin.LOCAL_WORLD_ALIGNED)[
            :3
        ]
        out[i] = np.linalg.norm(np.linalg.solve(J @ J.T + 1e-6 * np.eye(3), J @ r))
    return out


def _window_force(robot, grid, qf, ks, res) -> np.ndarray:
    """Per fit row, the mean residual force at the frame over ``CONTACT_WINDOW`` s around it."""
    f = _force_of(robot, qf[ks], res)
    w = max(1, int(round(CONTACT_WINDOW / (grid.T * max(1, ks[1] - ks[0] if ks.size > 1 else 1)))))
    return np.convolve(f, np.ones(w) / w, "same") if f.size >= w else f


def _check_contact(robot, grid, qf, ks, res, path, inl) -> dict:
    c = _window_force(robot, grid, qf, ks, res)
    med = float(np.median(c[inl]))
    thr = max(CONTACT_FORCE, 6.0 * med)
    k = int(np.argmax(c))
    if c[k] > thr:
        t0 = grid.t[ks[k]] - grid.t[0]
        raise LogError(
            f"{path}: the log has contact (or a load change) in it: a sustained {c[k]:.3g} N "
            f"at the "
            f"frame {robot.frame!r} near t = {t0:.3g} s from the start (free motion reads "
            f"{med:.3g} N; limit {thr:.3g} N); calibrate needs free motion"
        )
    return {"residual_force_median_N": med, "residual_force_peak_window_N": float(c[k])}


def residual_stats(robot, grid, theta, friction, f_fit) -> np.ndarray:
    """Per joint RMS (N m) of filtered measured torque minus the model's, on the grid."""
    qf, vf, af, tf = filtered_signals(grid, f_fit)
    ks = fit_rows(grid, f_fit, MAX_FIT_SAMPLES)
    Y = regressor(robot, qf, vf, af, ks, friction.scales)
    x = np.concatenate([theta, friction.coeffs.reshape(-1)])
    return np.sqrt(np.mean((Y @ x - tf[ks]) ** 2, axis=0))


def _solve(Y, y, theta0, ridge):
    """Ridge toward ``theta0`` in column-normalised units: ``(theta, s, Vt, live, rank)``."""
    scale = np.linalg.norm(Y, axis=0)
    live = scale > 1e-9 * max(float(scale.max()), 1e-300)
    Ys = Y[:, live] / scale[live]
    G = Ys.T @ Ys
    w, V = np.linalg.eigh(G)  # G = V diag(s^2) V^T: V holds the right singular vectors of Ys
    order = np.argsort(w)[::-1]
    s = np.sqrt(np.maximum(w[order], 0.0))
    Vt = V[:, order].T
    rank = int(np.count_nonzero(s > 1e-6 * s[0]))
    lam = ridge * float(s[0]) ** 2
    x0 = theta0[live] * scale[live]
    A = G + lam * np.eye(Ys.shape[1])
    x = x0 + np.linalg.solve(A, Ys.T @ (y - Ys @ x0))
    th = theta0.copy()
    th[live] = x / scale[live]
    return th, s, Vt, live, rank


def _choose_cutoff(robot, grid, sig, scales, theta0, ridge, path):
    """The fit's cutoff: candidates ``f_cross / 2^k`` (k = 0..3, >= 0.5 Hz) and the signal-band
    rule; each fitted on the first 70 % of the log, scored by the momentum observer's false
    force on the last 30 % (free motion the fit did not see), at the gain the rule derives."""
    from .replay import estimate_log

    fx = sig["crossover_hz"]
    cands = sorted(
        {round(c, 6) for c in [fx / 2**k for k in range(4)] + [sig["fit_cutoff_hz"]] if c >= 0.5}
    )
    n_tr = int(0.7 * len(grid))
    n_in = 10 * (robot.model.njoints - 1)
    nv = robot.nv
    train, test = _sub(grid, 0, n_tr), _sub(grid, n_tr, len(grid))
    if len(test) * grid.T < 1.0 or len(cands) < 2:
        return sig["fit_cutoff_hz"], {}
    vel = sig["velocity"]
    masses = mass_samples(robot, grid, vel["use"])
    scores = {}
    for fc in cands:
        qf, vf, af, tf = filtered_signals(train, fc)
        ks = fit_rows(train, fc, MAX_FIT_SAMPLES // 2)
        if ks.size * nv < 2 * theta0.size:
            continue
        Y3 = regressor(robot, qf, vf, af, ks, scales)
        th = _solve(Y3.reshape(-1, theta0.size), tf[ks].reshape(-1), theta0, ridge)[0]
        sm = np.sqrt(np.mean((Y3 @ th - tf[ks]) ** 2, axis=0))
        ident = identified_robot(robot, th[:n_in])
        best = None
        for mode, st in vel["sources"].items():
            smv = momentum_noise(masses, st["_values"], vel["reference"])
            K = observer_gain(sm, smv, grid.T)[0]
            if best is None or K > best[1]:
                best = (mode, K)
        d = {"velocity": best[0], "velocity_cutoff_hz": fx, "gain": best[1]}
        fr = LogFriction(th[n_in:].reshape(nv, N_TERMS), scales)
        warm = min(1.0, 0.3 * len(test) * grid.T)
        m = estimate_log(ident, test, friction=fr, defaults=d, warmup=warm)[1]
        scores[f"{fc:.4g}"] = {"force_rms_N": m["force_rms_N"], "gain": best[1]}
    if not scores:
        return sig["fit_cutoff_hz"], {}
    best_fc = min(scores, key=lambda k: scores[k]["force_rms_N"])
    return float(best_fc), scores


def _sub(grid: Grid, a: int, b: int) -> Grid:
    return Grid(grid.T, grid.t[a:b], grid.q[a:b], grid.v[a:b], grid.tau[a:b], grid.filled[a:b],
                grid.stamps[a:b], grid.stats)  # fmt: skip


def calibrate_log(
    robot: Robot, grid: Grid, *, ridge: float = 1e-8, path: str = ""
) -> LogCalibration:
    """Fit inertial parameters and friction to a free-motion log on its grid (module doc)."""
    nv = robot.nv
    if grid.nv != nv:
        raise LogError(f"{path}: the log has {grid.nv} joints, the robot {nv}")
    sig = signal_stats(grid)
    f_fit = sig["fit_cutoff_hz"]
    qf, vf, af, tf = filtered_signals(grid, f_fit)
    _check_excitation(grid, vf, path)
    vel = sig["velocity"]
    # the friction's sigmoid scale from the velocity noise of the best causal source
    best_err = min(s["error_rms"] for s in vel["sources"].values())
    s1 = max(3.0 * best_err, 1e-3)
    scales = (s1, 10.0 * s1)
    n_in = 10 * (robot.model.njoints - 1)
    n_par = n_in + N_TERMS * nv
    theta0 = np.concatenate([urdf_theta(robot), np.zeros(N_TERMS * nv)])
    f_fit, cv = _choose_cutoff(robot, grid, sig, scales, theta0, ridge, path)
    qf, vf, af, tf = filtered_signals(grid, f_fit)
    ks = fit_rows(grid, f_fit, MAX_FIT_SAMPLES)
    if ks.size * nv < 2 * n_par:
        raise LogError(
            f"{path}: too short to identify: {ks.size} usable samples for {n_par} parameters"
        )
    Y3 = regressor(robot, qf, vf, af, ks, scales)
    Y = Y3.reshape(-1, n_par)
    y = tf[ks].reshape(-1)
    th, s, Vt, live, rank = _solve(Y, y, theta0, ridge)
    # a trimmed refit: windows whose residual force stands out (contact) are left out, so that
    # a contact cannot hide in the parameters; the check below then sees it whole
    inl = np.ones(ks.size, dtype=bool)
    for _ in range(4):
        c = _window_force(robot, grid, qf, ks, (Y @ th - y).reshape(-1, nv))
        out = c > max(2.0 * float(np.median(c[inl])), 0.5 * CONTACT_FORCE)
        if not out.any() or out.mean() > 0.5 or np.array_equal(~out, inl):
            break
        inl = ~out
        rows = np.repeat(inl, nv)
        th = _solve(Y[rows], y[rows], theta0, ridge)[0]
    excited = Vt[s > 1e-4 * s[0]]
    ident_frac = np.zeros(n_par)
    ident_frac[live] = np.linalg.norm(excited, axis=0)
    res3 = (Y @ th - y).reshape(-1, nv)
    res0 = (Y @ theta0 - y).reshape(-1, nv)  # URDF, no friction
    contact = _check_contact(robot, grid, qf, ks, res3, path, inl)
    friction = LogFriction(th[n_in:].reshape(nv, N_TERMS), scales)
    theta = th[:n_in]
    ident = identified_robot(robot, theta)
    sigma_model = np.sqrt(np.mean(res3**2, axis=0))
    masses = mass_samples(ident, grid, vel["use"])
    # the estimator's velocity and gain: the source that allows the fastest observer
    choice = {}
    for mode, st in vel["sources"].items():
        smv = momentum_noise(masses, st["_values"], vel["reference"])
        K, j = observer_gain(sigma_model, smv, grid.T)
        choice[mode] = {"gain": K, "limiting_joint": j + 1, "momentum_noise_Nms": smv.tolist()}
    mode = max(choice, key=lambda m: choice[m]["gain"])
    estimator = {
        "velocity": mode,
        "velocity_cutoff_hz": sig["crossover_hz"] if mode == "filtered" else None,
        "gain": choice[mode]["gain"],
        "gain_rule": "min_j sigma_model,j / sigma_Mv,j (at most 0.5 / T)",
        "model_residual_Nm": sigma_model.tolist(),
        "velocity_lag_ms": vel["sources"][mode]["lag_ms"],
        "velocity_noise_rad_s": vel["sources"][mode]["error_rms"],
        "candidates": {
            m: {
                "gain": choice[m]["gain"],
                "limiting_joint": choice[m]["limiting_joint"],
                "lag_ms": vel["sources"][m]["lag_ms"],
                "error_rms_rad_s": vel["sources"][m]["error_rms"],
            }
            for m in choice
        },
    }
    idx_q = ks[:: max(1, ks.size // 300)]
    names = [robot.model.names[j] for j in range(1, robot.model.njoints)]
    raw = np.sqrt(np.mean((Y3 @ th - grid.tau[ks]) ** 2, axis=0))
    info = {
        "samples": int(len(grid)),
        "fit_samples": int(ks.size),
        "duration_s": float(len(grid) * grid.T),
        "grid": grid.stats,
        "signals": {
            "crossover_hz": sig["crossover_hz"],
            "signal_band_hz": sig["signal_band_hz"],
            "fit_cutoff_hz": f_fit,
            "fit_cutoff_validation": cv,
            "q_noise_rad": sig["q_noise_rad"],
            "tau_noise_Nm": sig["tau_noise_Nm"],
            "velocity": {
                m: {k: v for k, v in st.items() if not k.startswith("_")}
                for m, st in vel["sources"].items()
            },
        },
        "parameters": int(n_par),
        "rank": rank,
        "condition": float(s[0] / s[rank - 1]) if rank else math.inf,
        "identified_parameters": int(np.count_nonzero(ident_frac > 0.99)),
        "prior_only_parameters": int(np.count_nonzero(ident_frac < 0.01)),
        "torque_rms_urdf_Nm": np.sqrt(np.mean(res0**2, axis=0)).tolist(),
        "torque_rms_Nm": sigma_model.tolist(),
        "torque_rms_unfiltered_Nm": raw.tolist(),
        "torque_rms_total_Nm": float(np.sqrt(np.mean(res3**2))),
        "torque_rms_total_urdf_Nm": float(np.sqrt(np.mean(res0**2))),
        "payload_change_kg": _payload_change(robot, ident, qf[idx_q]),
        "body_mass_urdf_kg": {n: float(theta0[10 * i]) for i, n in enumerate(names)},
        "body_mass_identified_kg": {n: float(theta[10 * i]) for i, n in enumerate(names)},
        "friction": friction.to_dict(),
        "estimator": estimator,
        **contact,
    }
    fit = {
        "t": grid.t[ks] - grid.t[0],
        "tau": tf[ks],
        "tau_urdf": (Y3 @ theta0),
        "tau_identified": (Y3 @ th),
        "identifiable": ident_frac,
        "singular_values": s,
    }
    return LogCalibration(theta, theta0[:n_in], friction, estimator, info, fit)
