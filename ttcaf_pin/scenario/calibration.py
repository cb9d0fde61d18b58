"""Free-space calibration of the robot's own dynamic parameters (before the task).

The plant may differ from the URDF (:mod:`ttcaf_pin.plant_model`): link masses,
an unknown tool, joint friction. Every sensorless force estimate reads the
contact force out of ``tau - M a - h``, so that difference becomes force
error. :func:`calibrate` runs a short excitation in free space and fits the
parameters the torque is linear in:

    tau = Y(q, v, a) theta + diag(tanh(v / v_eps)) c + diag(v) b

``Y`` is Pinocchio's joint torque regressor (``computeJointTorqueRegressor``;
10 inertial parameters per joint body: mass, first moment, rotational inertia
about the joint origin, so gravity, payload and inertia at once), ``c`` and
``b`` the per-joint Coulomb and viscous friction (``v_eps`` the regularisation
of :mod:`ttcaf_pin.plant_model`, assumed known).

**The phase.** Calibration is a separate phase *before* ``t = 0``: the arm,
away from the surface (the workpiece is not there yet), tracks a multisine
about the task's start pose with a computed-torque law on the URDF model, for
``duration`` seconds at the control rate, with the same plant, integrator and
measurement noise as the run. The task run then starts at ``t = 0`` from the
same state as without calibration, so its metrics window means the same;
the calibration log is kept separately (``calibration.npz``), its summary in
``metrics.json`` under ``calibration``.

**The fit.** Samples use what a real robot has: the torque the plant actually
received (after saturation), the measured ``q`` and ``v`` (noise included).
Per control period ``[t_k, t_k+1]`` the torque is constant (zero-order hold);
the equation is written at the midpoint with ``a = (v_k+1 - v_k) / T``, which
is second-order accurate. With measurement noise both sides are averaged by a
centred moving window (``smoothing`` s) - exact for a linear-in-parameters
equation - so the differentiated noise averages out.

**Identifiability.** Only some combinations of the inertial parameters reach
the torques (the *base parameters*; e.g. on a planar arm nothing about the
out-of-plane inertias, and a link's mass only through combinations with the
links after it). The fit is a ridge regression toward the URDF (prior)
in column-normalised units, ``min |Y theta - tau|^2 + lambda |theta - theta_0|^2``
with ``lambda = ridge * sigma_max^2``: excited combinations follow the data,
unexcited ones stay at the URDF. The numerical rank (singular values above
``1e-6 sigma_max``) is reported. The identified dynamics are exact in the
excited directions; the individual link parameters are not physical truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..contact import ContactModel, Plane
from ..exceptions import ConfigurationError, SimulationDiverged
from ..realdata.fit import identified_robot
from ..robot import Robot
from ..sim.plant import Plant
from ..sim.plant_model import FRICTION_V_EPS, JointFriction

__all__ = ["CalibrationConfig", "Calibration", "calibrate", "excitation", "identify"]


@dataclass
class CalibrationConfig:
    """Settings of the free-space calibration.

    Attributes:
        duration: Excitation time (s), one period of the multisine.
        amplitude: Largest joint excursion from the centre pose (rad or m);
            reduced per joint to stay 10 % inside the joint limits.
        bandwidth: Natural frequency (rad/s) of the computed-torque tracking
            loop of the excitation (on the URDF model).
        ridge: Relative ridge weight toward the URDF prior.
        friction: Identify joint friction (Coulomb and viscous per joint).
        v_eps: Velocity scale (rad/s) of the Coulomb regularisation in the fit.
        smoothing: Moving-average window (s) applied to regressor and torque
            when the measurement is noisy (0: none).
    """

    duration: float = 5.0
    amplitude: float = 0.3
    bandwidth: float = 20.0
    ridge: float = 1e-8
    friction: bool = True
    v_eps: float = FRICTION_V_EPS
    smoothing: float = 0.02

    def __post_init__(self):
        for k in ("duration", "amplitude", "bandwidth", "v_eps"):
            val = getattr(self, k)
            if not (math.isfinite(val) and val > 0):
                raise ConfigurationError(f"calibration.{k} must be > 0, got {val!r}")
        for k in ("ridge", "smoothing"):
            val = getattr(self, k)
            if not (math.isfinite(val) and val >= 0):
                raise ConfigurationError(f"calibration.{k} must be >= 0, got {val!r}")


@dataclass
class Calibration:
    """What :func:`calibrate` found.

    Attributes:
        robot: A :class:`~ttcaf_pin.robot.Robot` on the identified model (same
            joints, frames and geometry as the URDF robot).
        friction: Identified :class:`~ttcaf_pin.plant_model.JointFriction`
            (``None`` when not identified).
        info: JSON-ready summary (identified parameters, fit quality).
        log: Calibration log, arrays: ``t`` (s, negative: before the run),
            measured ``q``, ``v``, applied ``tau``, reference ``q_d``, and the
            fit: ``t_fit``, ``tau_fit`` (measured), ``tau_fit_urdf``,
            ``tau_fit_identified`` (predicted by each model).
    """

    robot: Robot
    friction: JointFriction | None
    info: dict
    log: dict = field(repr=False)


def excitation(robot: Robot, q_c, duration: float, dt: float, amplitude: float):
    """Multisine joint reference about ``q_c``: ``(t, angles, v, a)`` arrays.

    Joint ``i`` follows ``A_i [(1 - cos n1 w t) / n1 - (1 - cos n2 w t) / n2]``
    with ``w = 2 pi / duration``, ``n1 = i + 1``, ``n2 = i + 3``: it starts at
    rest at ``q_c``, is periodic over ``duration``, moves both ways, and no two
    joints share a frequency. ``A_i`` keeps the excursion within ``amplitude``
    and 10 % inside the joint limits; velocities are ``A_i w (sin n1 w t -
    sin n2 w t)``, the same scale on every joint.
    """
    nv = robot.nv
    a_c = robot.angles_from_q(q_c)
    w = 2.0 * math.pi / duration
    t = np.arange(int(round(duration / dt)) + 1) * dt
    ang = np.tile(a_c, (t.size, 1))
    vel = np.zeros((t.size, nv))
    acc = np.zeros((t.size, nv))
    for i in range(nv):
        n1, n2 = i + 1.0, i + 3.0
        lo, hi = robot.lower[i], robot.upper[i]
        room = amplitude
        if math.isfinite(lo) and math.isfinite(hi):
            margin = 0.1 * (hi - lo)
            room = min(room, a_c[i] - lo - margin, hi - margin - a_c[i])
        room = max(room, 0.0)
        A = 0.5 * room / (1.0 / n1 + 1.0 / n2)  # |x| <= A (2/n1 + 2/n2) = room
        ang[:, i] += A * ((1 - np.cos(n1 * w * t)) / n1 - (1 - np.cos(n2 * w * t)) / n2)
        vel[:, i] = A * w * (np.sin(n1 * w * t) - np.sin(n2 * w * t))
        acc[:, i] = A * w * w * (n1 * np.cos(n1 * w * t) - n2 * np.cos(n2 * w * t))
    return t, ang, vel, acc


def _run(robot, plant, cfg, q_c, dt, substeps, integrator, q_noise, v_noise, seed, backend):
    """Track the excitation on the plant; log measured q, v and the applied tau.

    Returns the log and the path it ran on (``"native"``: the compiled loop of
    ``src/excitation.hpp``, the same operations per sample; ``"python"``:
    :func:`_run_python`) and, on the Python path, why.
    """
    t, ang, vel, acc = excitation(robot, q_c, cfg.duration, dt, cfg.amplitude)
    QD = np.array([robot.q_from_angles(a) for a in ang])
    path, why = _excitation_backend(plant, integrator, backend)
    args = (robot, plant, cfg, np.asarray(q_c, dtype=float), dt, substeps, integrator, q_noise,
            v_noise, seed, QD, vel, acc)  # fmt: skip
    Q, V, TAU = (_run_native if path == "native" else _run_python)(*args)
    return {"t": t - cfg.duration, "q": Q, "v": V, "tau": TAU, "q_d": QD}, path, why


def _excitation_backend(plant, integrator, backend) -> tuple[str, str | None]:
    """``(path, reason)`` of the excitation: compiled when the extension is there, the
    plant is the built-in one (its own joint friction, a built-in contact law) and the
    integrator one the compiled plant has; ``backend`` as ``[simulation] backend``."""
    from ..sim import native

    if backend == "python":
        return "python", "backend = 'python'"
    if not native.available():
        why = str(native.unavailable_reason())
    elif type(plant) is not Plant or integrator not in ("rk4", "semi-implicit-euler"):
        why = "a plant or integrator the compiled excitation does not cover"
    elif plant.friction is not None and type(plant.friction) is not JointFriction:
        why = f"plant joint friction {type(plant.friction).__name__}"
    else:
        why = native.plant_support(plant)
    if why is None:
        return "native", None
    if backend == "native":
        raise ConfigurationError(f'backend = "native" does not support the calibration: {why}')
    return "python", why


def _noise(rng, n: int, nv: int, q_noise: float, v_noise: float):
    """The measurement noise of ``n`` samples, drawn in the Python loop's order."""
    NQ, NV = np.empty((n, nv)), np.empty((n, nv))
    for k in range(n):
        NQ[k] = rng.normal(0.0, q_noise, nv)
        NV[k] = rng.normal(0.0, v_noise, nv)
    return NQ, NV


def _run_native(robot, plant, cfg, q_c, dt, substeps, integrator, q_noise, v_noise, seed,
                QD, vel, acc):  # fmt: skip
    """The compiled twin of :func:`_run_python` (same operations per sample)."""
    from ..compiled import load
    from ..sim import native

    N, nv = QD.shape[0], robot.nv
    wn = cfg.bandwidth
    rng = np.random.default_rng(seed + 7919)
    if q_noise > 0 or v_noise > 0:
        NQ, NV = _noise(rng, N, nv, q_noise, v_noise)
    else:
        NQ = NV = np.zeros((0, nv))
    exc = load().Excitation(robot.model, plant.model, native.plant_spec(plant, robot),
                            bool(robot.all_plain), integrator == "rk4")  # fmt: skip
    Q, V, TAU, bad = exc.run(QD, np.ascontiguousarray(vel), np.ascontiguousarray(acc), wn * wn,
                             2.0 * wn, np.asarray(robot.effort_limit, dtype=float), NQ, NV,
                             q_c, dt, int(substeps))  # fmt: skip
    if bad >= 0:
        raise SimulationDiverged(
            (bad + 1) * dt - cfg.duration, "the calibration excitation became non-finite"
        )
    return Q, V, TAU


def _run_python(robot, plant, cfg, q_c, dt, substeps, integrator, q_noise, v_noise, seed,
                QD, vel, acc):  # fmt: skip
    """The excitation on the Python path: the readable reference of the compiled loop."""
    N = QD.shape[0]
    nv = robot.nv
    Q = np.zeros((N, robot.nq))
    V = np.zeros((N, nv))
    TAU = np.zeros((N, nv))
    wn = cfg.bandwidth
    kp, kd = wn * wn, 2.0 * wn
    lim = robot.effort_limit
    rng = np.random.default_rng(seed + 7919)
    noisy = q_noise > 0 or v_noise > 0
    q, v = q_c.copy(), np.zeros(nv)
    h = dt / substeps
    for k in range(N):
        if noisy:
            qm = robot.integrate(q, rng.normal(0.0, q_noise, nv))
            vm = v + rng.normal(0.0, v_noise, nv)
        else:
            qm, vm = q, v
        terms = robot.compute(qm, vm)
        e = robot.difference(qm, QD[k])
        u = acc[k] + kd * (vel[k] - vm) + kp * e
        tau = terms.M @ u + terms.h
        tau = np.clip(tau, -lim, lim)
        Q[k], V[k], TAU[k] = qm, vm, tau
        if k == N - 1:
            break
        for _ in range(substeps):
            q, v = plant.step(q, v, tau, h, integrator)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise SimulationDiverged(
                (k + 1) * dt - cfg.duration, "the calibration excitation became non-finite"
            )
    return Q, V, TAU


def _smooth(x: np.ndarray, w: int) -> np.ndarray:
    """Centred moving average over ``w`` rows (valid part only)."""
    if w <= 1:
        return x
    c = np.cumsum(np.vstack([np.zeros((1,) + x.shape[1:]), x]), axis=0)
    return (c[w:] - c[:-w]) / w


def _regressor(robot: Robot, log: dict, cfg: CalibrationConfig, dt: float, smooth: int):
    """Stacked ``(Y, tau)``, one block of nv rows per control period (midpoint form)."""
    m = robot.model
    d = m.createData()
    Q, V, TAU = log["q"], log["v"], log["tau"]
    N = len(Q) - 1
    nv = robot.nv
    n_in = 10 * (m.njoints - 1)
    n_fr = 2 * nv if cfg.friction else 0
    Y = np.zeros((N, nv, n_in + n_fr))
    for k in range(N):
        qm = robot.integrate(Q[k], 0.5 * robot.difference(Q[k], Q[k + 1]))
        vm = 0.5 * (V[k] + V[k + 1])
        am = (V[k + 1] - V[k]) / dt
        Y[k, :, :n_in] = pin.computeJointTorqueRegressor(m, d, qm, vm, am)
        if n_fr:
            idx = np.arange(nv)
            Y[k, idx, n_in + idx] = np.tanh(vm / cfg.v_eps)
            Y[k, idx, n_in + nv + idx] = vm
    tau = TAU[:N].copy()
    Y = _smooth(Y, smooth)
    tau = _smooth(tau, smooth)
    return Y.reshape(-1, n_in + n_fr), tau.reshape(-1), n_in


def identify(robot: Robot, log: dict, cfg: CalibrationConfig, dt: float, noisy: bool):
    """Ridge least squares toward the URDF.

    Returns ``(theta, theta0, n_in, stats, fit)``: identified and URDF
    parameters, the number of inertial ones, fit statistics, and the fitted
    torques (``t_fit``, ``tau_fit``, ``tau_fit_urdf``, ``tau_fit_identified``).
    """
    smooth = max(1, int(round(cfg.smoothing / dt))) if noisy else 1
    Y, tau, n_in = _regressor(robot, log, cfg, dt, smooth)
    m = robot.model
    theta0 = np.concatenate(
        [m.inertias[j].toDynamicParameters() for j in range(1, m.njoints)]
        + [np.zeros(Y.shape[1] - n_in)]
    )
    scale = np.linalg.norm(Y, axis=0)
    live = scale > 1e-9 * max(float(scale.max()), 1e-300)
    Ys = Y[:, live] / scale[live]
    s = np.linalg.svd(Ys, compute_uv=False)
    lam = cfg.ridge * float(s[0]) ** 2
    rank = int(np.count_nonzero(s > 1e-6 * s[0]))
    x0 = theta0[live] * scale[live]
    # min |Ys x - tau|^2 + lam |x - x0|^2  <=>  (Ys^T Ys + lam I) (x - x0) = Ys^T (tau - Ys x0)
    A = Ys.T @ Ys + lam * np.eye(Ys.shape[1])
    x = x0 + np.linalg.solve(A, Ys.T @ (tau - Ys @ x0))
    theta = theta0.copy()
    theta[live] = x / scale[live]
    nv = robot.nv
    fit = {  # what was fitted (midpoints, smoothed): measured and predicted torques
        "t_fit": log["t"][:-1][: Y.shape[0] // nv] + 0.5 * dt + 0.5 * (smooth - 1) * dt,
        "tau_fit": tau.reshape(-1, nv),
        "tau_fit_urdf": (Y @ theta0).reshape(-1, nv),
        "tau_fit_identified": (Y @ theta).reshape(-1, nv),
    }
    rms = lambda th: float(np.sqrt(np.mean((Y @ th - tau) ** 2)))  # noqa: E731
    stats = {
        "samples": int(Y.shape[0] // robot.nv),
        "parameters": int(Y.shape[1]),
        "excited_parameters": int(np.count_nonzero(live)),
        "rank": rank,
        "condition": float(s[0] / s[rank - 1]) if rank else math.inf,
        "torque_rms_urdf": rms(theta0),
        "torque_rms_identified": rms(theta),
        "smoothing_samples": smooth,
    }
    return theta, theta0, n_in, stats, fit


def calibrate(
    robot: Robot,
    contact: ContactModel,
    q_c,
    *,
    dt: float,
    config: CalibrationConfig | None = None,
    plant_model=None,
    friction=None,
    integrator: str = "rk4",
    q_noise: float = 0.0,
    v_noise: float = 0.0,
    seed: int = 0,
    backend: str = "auto",
) -> Calibration:
    """Excite the plant in free space about ``q_c``, fit, return the identified model.

    Args:
        robot: The URDF robot (the controller's belief).
        contact: The task's contact model (only for the plant object; the
            surface is out of reach during calibration).
        q_c: Centre pose of the excitation (Pinocchio ``q``), e.g. the start pose.
        dt: Control period (s).
        config: :class:`CalibrationConfig`.
        plant_model, friction: The simulated arm (see :class:`~ttcaf_pin.simulation.Plant`).
        integrator, q_noise, v_noise, seed: As in the run.
        backend: ``"auto"`` (the compiled excitation when it covers the plant, else
            Python), ``"native"`` (required) or ``"python"``; as ``[simulation] backend``.
            ``info["backend"]`` says which ran (and ``info["backend_reason"]`` why Python).
    """
    cfg = config or CalibrationConfig()
    far = Plane(robot.frame_position(q_c) + np.array([0.0, 0.0, -1e3]), [0.0, 0.0, 1.0])
    plant = Plant(robot, far, contact, model=plant_model, friction=friction)
    q_c = np.asarray(q_c, dtype=float)
    # free space: resolve the friction's decay (h rate <= 1), at least 2 steps
    substeps = max(2, math.ceil(dt * plant.friction_rate(q_c) - 1e-9))
    log, path, why = _run(
        robot, plant, cfg, q_c, dt, substeps, integrator, q_noise, v_noise, seed, backend
    )
    noisy = q_noise > 0 or v_noise > 0
    theta, theta0, n_in, stats, fit = identify(robot, log, cfg, dt, noisy)
    log.update(fit)
    ident = identified_robot(robot, theta)
    names = [ident.model.names[j] for j in range(1, ident.model.njoints)]
    fr = None
    info = {
        "phase": "before t = 0, free space, separate log",
        "duration": cfg.duration,
        "amplitude": cfg.amplitude,
        "substeps": substeps,
        "backend": path,
        **({"backend_reason": why} if why else {}),
        **stats,
        "body_mass_urdf": {n: float(theta0[10 * i]) for i, n in enumerate(names)},
        "body_mass_identified": {n: float(theta[10 * i]) for i, n in enumerate(names)},
    }
    j_tool = robot.model.frames[robot.frame_id].parentJoint
    dth = theta[10 * (j_tool - 1) : 10 * j_tool] - theta0[10 * (j_tool - 1) : 10 * j_tool]
    info["tool_body_mass_change_kg"] = float(dth[0])
    if cfg.friction:
        nv = robot.nv
        c_hat = theta[n_in : n_in + nv]
        b_hat = theta[n_in + nv :]
        info["coulomb_identified"] = c_hat.tolist()
        info["viscous_identified"] = b_hat.tolist()
        fr = JointFriction(np.maximum(c_hat, 0.0), np.maximum(b_hat, 0.0), nv, cfg.v_eps)
        if not fr:
            fr = None
    return Calibration(robot=ident, friction=fr, info=info, log=log)
