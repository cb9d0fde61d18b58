"""Closed-loop simulation: plant, integrators, sampled control, :class:`Result`.

The plant is ``M(q) a + h(q, v) = tau - J(q)^T f`` (SPEC (1')) through
Pinocchio's ``aba``, with ``f`` the contact model's force at the current
state. The controller is sampled at ``control_rate`` with a zero-order hold;
between samples the plant is integrated with ``substeps`` steps of RK4 or
semi-implicit (symplectic) Euler. The plant has its own Pinocchio ``Data`` so
that it never disturbs the controller's buffers.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .contact import ContactModel, Plane
from .controllers import Controller
from .exceptions import ConfigurationError, SimulationDiverged, UnstableStep
from .robot import Robot

__all__ = [
    "SimulationConfig",
    "Plant",
    "Result",
    "simulate",
    "compute_metrics",
    "plant_step",
    "check_plant_step",
    "tracking_warnings",
    "WARN_PEAK_PCT",
    "WARN_ESTIMATE_PCT",
    "INTEGRATORS",
]

INTEGRATORS = ("rk4", "semi-implicit-euler")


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
    """

    duration: float
    control_rate: float = 1000.0
    integrator: str = "rk4"
    substeps: int | str = "auto"
    q_noise: float = 0.0
    v_noise: float = 0.0
    seed: int = 0
    max_speed: float | None = None
    max_position_error: float = 0.5
    check_step: bool = True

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
        for k in ("q_noise", "v_noise"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigurationError(f"{k} must be >= 0, got {v!r}")

    @property
    def dt(self) -> float:
        return 1.0 / self.control_rate


class Plant:
    """Rigid arm + contact model, integrated with RK4 or semi-implicit Euler."""

    def __init__(self, robot: Robot, plane: Plane, contact: ContactModel):
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.fid = robot.frame_id
        self.plane = plane
        self.contact = contact
        self._plain = robot._all_plain
        pin.framesForwardKinematics(self.model, self.data, pin.neutral(self.model))
        self._p = self.data.oMf[self.fid].translation  # a view, updated in place

    def contact_force(self, q, v):
        """``(f, delta, delta_dot, J)`` at ``(q, v)``: world force the robot applies."""
        m, d, fid = self.model, self.data, self.fid
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacement(m, d, fid)
        J = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        f, delta, ddot = self.contact.force(self.plane, self._p, J @ v)
        return f, delta, ddot, J

    def acceleration(self, q, v, tau) -> np.ndarray:
        """Joint acceleration (nv) of the plant at ``(q, v)`` under ``tau``."""
        f, delta, _, J = self.contact_force(q, v)
        if delta > 0.0:
            tau = tau - f @ J  # f @ J == J^T f, without a strided transpose
        return pin.aba(self.model, self.data, q, v, tau)

    def step(self, q, v, tau, h: float, integrator: str):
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

    def effective_mass(self, q) -> float:
        """Mass (kg) the contact sees along the normal, ``1 / (n^T J M^-1 J^T n)``."""
        m, d = self.model, self.data
        pin.computeMinverse(m, d, q)
        Minv = np.triu(d.Minv) + np.triu(d.Minv, 1).T
        J = pin.computeFrameJacobian(m, d, q, self.fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        n = self.plane.normal
        w = float(n @ J @ Minv @ J.T @ n)
        return 1.0 / w if w > 0 else math.inf


def plant_step(plant: Plant, contact: ContactModel, hints, config: SimulationConfig, q) -> dict:
    """The plant step a run uses: ``{"substeps", "step", "max_step", "m_eff", "probe"}``.

    ``max_step`` (s) is the largest stable step of ``config.integrator`` on the
    contact linearised at twice the deepest reference penetration (``probe``, m,
    margin for overshoot) with the effective mass ``m_eff`` (kg) at ``q``;
    ``substeps="auto"`` takes the fewest steps per control period with
    ``omega h <= 0.3`` (a tenth of the RK4 limit).
    """
    dt = config.dt
    m_eff = plant.effective_mass(q)
    d_probe = max(hints.delta_max * 2.0, 1e-6)
    h_max = contact.max_stable_step(m_eff, d_probe, config.integrator)
    if config.substeps == "auto":
        limit = 2.0 if config.integrator == "semi-implicit-euler" else 2.0 * math.sqrt(2.0)
        h_acc = 0.3 / limit * h_max  # omega h <= 0.3 for an undamped contact
        sub = max(1, math.ceil(dt / h_acc - 1e-9)) if math.isfinite(h_acc) else 1
    else:
        sub = int(config.substeps)
    return {"substeps": sub, "step": dt / sub, "max_step": h_max, "m_eff": m_eff, "probe": d_probe}


def check_plant_step(ps: dict, contact: ContactModel, config: SimulationConfig) -> None:
    """Raise :class:`UnstableStep` when the step of :func:`plant_step` cannot be stable."""
    h, h_max = ps["step"], ps["max_step"]
    if h > h_max:
        need = math.ceil(config.dt / (0.9 * h_max))
        raise UnstableStep(
            f"plant step {h:.3g} s is too large for this contact (effective mass "
            f"{ps['m_eff']:.3g} kg, stiffness {contact.stiffness(ps['probe']):.3g} N/m): the "
            f"largest stable {config.integrator} step is {h_max:.3g} s; use substeps >= {need} "
            f"at control_rate {config.control_rate:g} Hz"
        )


def compute_metrics(t, f_n, f_d_n, f, f_hat, p, p_ref, window) -> dict:
    """SPEC section 3's metrics over ``window = (t0, t1)``.

    ``force_error_peak_pct = 100 max|f_d - f_n| / max f_d`` and
    ``force_error_rms_pct = 100 rms(f_d - f_n) / rms(f_d)`` over the window;
    ``force_estimate_rms_error`` (N) is the RMS norm of ``f_hat - f``;
    ``position_error_peak`` (m) the largest distance of the contact point to
    its reference.
    """
    sel = (t >= window[0] - 1e-12) & (t <= window[1] + 1e-12)
    e_f = f_d_n[sel] - f_n[sel]
    fd = f_d_n[sel]
    peak = float(np.max(np.abs(e_f))) if e_f.size else math.nan
    fmax = float(np.max(np.abs(fd))) if fd.size else math.nan
    rms_fd = float(np.sqrt(np.mean(fd**2))) if fd.size else math.nan
    est = np.linalg.norm(f_hat[sel] - f[sel], axis=1)
    pos = np.linalg.norm(p[sel] - p_ref[sel], axis=1)
    return {
        "force_error_peak_pct": 100.0 * peak / fmax if fmax > 0 else math.nan,
        "force_error_rms_pct": 100.0 * float(np.sqrt(np.mean(e_f**2))) / rms_fd
        if rms_fd > 0
        else math.nan,
        "force_error_peak_N": peak,
        "force_estimate_rms_error": float(np.sqrt(np.mean(est**2))) if est.size else math.nan,
        "position_error_peak": float(np.max(pos)) if pos.size else math.nan,
    }


class Result:
    """A finished run: the log, its metrics, and ways to look at it.

    Arrays (N samples, one per control period, ``t`` in s): ``t``, ``q``
    (Pinocchio), ``q_angles``, ``v``, ``tau``, ``q_d_angles``, ``v_d``, ``e``,
    ``edot``, ``p``, ``p_ref`` (m), ``f``, ``f_hat``, ``f_d`` (N, world),
    ``f_n``, ``f_hat_n``, ``f_d_n`` (normal components, N), ``delta`` (m),
    ``saturated`` (bool). ``metrics`` is the dict written to ``metrics.json``.
    """

    LOG_KEYS = (
        "t", "q", "q_angles", "v", "tau", "q_d_angles", "v_d", "e", "edot",
        "p", "p_ref", "f", "f_hat", "f_d", "f_n", "f_hat_n", "f_d_n", "delta", "saturated",
    )  # fmt: skip

    def __init__(self, name, robot, plane, controller, estimator, log, config, window, extra):
        self.name = name
        self.robot = robot
        self.plane = plane
        self.controller = controller
        self.estimator = estimator
        self.config = config
        self.window = (float(window[0]), float(window[1]))
        for k, val in log.items():
            setattr(self, k, val)
        extra = dict(extra)  # the caller's dict is left alone
        self.metrics = {
            "name": name,
            "controller": controller,
            "estimator": estimator,
            "robot": robot.name,
            "frame": robot.frame,
            **compute_metrics(
                self.t, self.f_n, self.f_d_n, self.f, self.f_hat, self.p, self.p_ref, self.window
            ),
            "window": list(self.window),
            "duration": float(config.duration),
            "control_rate": float(config.control_rate),
            "integrator": config.integrator,
            "substeps": extra.pop("substeps"),
            "saturated_samples": int(np.count_nonzero(self.saturated)),
            **extra,
        }

    # ------------------------------------------------------------ export
    def to_dict(self) -> dict:
        """The metrics (JSON-ready)."""
        return json.loads(json.dumps(self.metrics, default=_json_default))

    def to_npz(self, path) -> Path:
        """Write the log as a compressed ``.npz`` (one array per :attr:`LOG_KEYS`)."""
        path = Path(path)
        np.savez_compressed(path, **{k: getattr(self, k) for k in self.LOG_KEYS})
        return path

    def plot(self) -> dict:
        """Paper-style figures (``matplotlib.figure.Figure`` objects, never shown)."""
        from .plotting import paper_figures

        return paper_figures(self)

    def animation_html(self, fps: float = 30.0) -> str:
        """Self-contained Meshcat HTML replay of the run."""
        from .recording import record_animation

        return record_animation(self, fps=fps)

    def save(self, out_dir, *, figures=True, animation=True, formats=("png",), fps=30.0) -> dict:
        """Write ``metrics.json``, ``log.npz``, figures and ``animation.html`` to ``out_dir``.

        Everything is first written to a staging folder next to ``out_dir``
        and then moved in, ``metrics.json`` last: a failure while saving never
        leaves a ``metrics.json`` that does not belong to the other files.
        Returns ``{"files": [...], "animation_bytes": int | None}``.
        """
        from .plotting import save_figures

        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise ConfigurationError(f"--out {out} exists and is not a folder")
        out.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=".staging-", dir=out))
        info = {"files": [], "animation_bytes": None}
        try:
            self.to_npz(stage / "log.npz")
            if figures:
                figs = self.plot()
                save_figures(figs, stage, formats=formats)
            if animation:
                html = self.animation_html(fps=fps)
                (stage / "animation.html").write_text(html, encoding="utf-8")
                info["animation_bytes"] = len(html.encode("utf-8"))
                self.metrics["animation_bytes"] = info["animation_bytes"]
            (stage / "metrics.json").write_text(
                json.dumps(self.to_dict(), indent=2) + "\n", encoding="utf-8"
            )
            names = sorted(p.name for p in stage.iterdir())
            if (out / "metrics.json").exists():
                os.remove(out / "metrics.json")  # the old result is being replaced
            for name in names:
                if name != "metrics.json":
                    os.replace(stage / name, out / name)
            os.replace(stage / "metrics.json", out / "metrics.json")
            info["files"] = [str(out / n) for n in names]
        finally:
            shutil.rmtree(stage, ignore_errors=True)
        return info

    def summary(self) -> str:
        m = self.metrics
        return (
            f"{self.name} [{self.controller}/{self.estimator}] on {self.robot.name}: "
            f"peak force error {m['force_error_peak_pct']:.3g} %, "
            f"RMS {m['force_error_rms_pct']:.3g} %, "
            f"estimate RMS error {m['force_estimate_rms_error']:.3g} N, "
            f"position error peak {m['position_error_peak']:.3g} m "
            f"(window {m['window'][0]:g}-{m['window'][1]:g} s; "
            f"{m['wall_time_s']:.2f} s wall, {m['real_time_factor']:.1f}x real time)"
        )

    def __repr__(self) -> str:
        return f"<Result {self.name}: {self.controller}/{self.estimator}, {len(self.t)} samples>"


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o)}")


def _progress(total: int, enabled: bool):
    if not enabled or not sys.stderr.isatty():
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return None
    # delay: a bar appears only for runs longer than about a second
    return tqdm(total=total, unit="step", delay=1.0, mininterval=0.25, leave=False)


def simulate(
    robot: Robot,
    plane: Plane,
    contact: ContactModel,
    controller: Controller,
    config: SimulationConfig,
    q0,
    v0=None,
    *,
    name: str = "run",
    window=None,
    progress: bool = False,
) -> Result:
    """Run the closed loop and return the :class:`Result`.

    Args:
        robot: The arm (shared with the controller; the plant has its own data).
        plane: The true surface.
        contact: The true contact model.
        controller: A controller built on the same robot; its trajectory sets
            the sample period, which must match ``config.control_rate``.
        config: Duration, rates, integrator, noise.
        q0, v0: Initial Pinocchio configuration and velocity.
        window: Metrics window ``(t0, t1)``; default ``[T/2, T]``.
        progress: Show a tqdm bar on a terminal for runs over about a second.

    Raises:
        UnstableStep: The plant step cannot be stable for this contact.
        SimulationDiverged: Non-finite or runaway state (says when).
    """
    T = config.duration
    dt = config.dt
    if abs(controller.dt - dt) > 1e-12:
        raise ConfigurationError(
            f"controller period {controller.dt} s does not match "
            f"control_rate {config.control_rate} Hz"
        )
    plant = Plant(robot, plane, contact)
    q = np.asarray(q0, dtype=float).copy()
    v = np.zeros(robot.nv) if v0 is None else np.asarray(v0, dtype=float).copy()
    hints = controller.task.hints(T)
    ps = plant_step(plant, contact, hints, config, q)
    m_eff = ps["m_eff"]
    sub, h = ps["substeps"], ps["step"]
    if config.check_step:
        check_plant_step(ps, contact, config)
    n_steps = int(round(T / dt))
    N = n_steps + 1
    nq, nv = robot.nq, robot.nv
    log = {
        "t": np.arange(N) * dt,
        "q": np.zeros((N, nq)),
        "v": np.zeros((N, nv)),
        "tau": np.zeros((N, nv)),
        "q_d": np.zeros((N, nq)),
        "v_d": np.zeros((N, nv)),
        "e": np.zeros((N, nv)),
        "edot": np.zeros((N, nv)),
        "p": np.zeros((N, 3)),
        "f": np.zeros((N, 3)),
        "f_hat": np.zeros((N, 3)),
        "delta": np.zeros(N),
        "saturated": np.zeros(N, dtype=bool),
    }
    rng = np.random.default_rng(config.seed)
    noisy = config.q_noise > 0 or config.v_noise > 0
    controller.reset(0.0, q, v)
    bar = _progress(n_steps, progress)
    t_wall = time.perf_counter()
    integ = config.integrator
    max_speed = config.max_speed
    if max_speed is None:
        vl = np.asarray(robot.model.velocityLimit, dtype=float)
        vl = vl[np.isfinite(vl) & (vl > 0)]
        max_speed = 10.0 * float(vl.max()) if vl.size else 1e3
    max_perr = config.max_position_error
    lim = robot.effort_limit
    lim_finite = bool(np.any(np.isfinite(lim)))
    lim_min = float(np.min(lim))
    P_ref = controller.traj.p
    L_q, L_v, L_tau, L_qd, L_vd = log["q"], log["v"], log["tau"], log["q_d"], log["v_d"]
    L_e, L_ed, L_p, L_f, L_fh = log["e"], log["edot"], log["p"], log["f"], log["f_hat"]
    L_delta, L_sat = log["delta"], log["saturated"]
    try:
        for k in range(N):
            t = k * dt
            f, delta, _, _ = plant.contact_force(q, v)
            L_p[k] = p_k = plant.data.oMf[plant.fid].translation
            if k % 10 == 0:
                pe = p_k - P_ref[k]
                pe = math.sqrt(float(pe @ pe))
                if pe > max_perr:
                    raise SimulationDiverged(
                        t,
                        f"the contact point is {pe:.3g} m from its reference "
                        f"(limit {max_perr:g} m)",
                    )
            if noisy:
                qm = robot.integrate(q, rng.normal(0.0, config.q_noise, nv))
                vm = v + rng.normal(0.0, config.v_noise, nv)
            else:
                qm, vm = q, v
            tau = controller.step(t, qm, vm, f)
            sat = controller.saturated
            if lim_finite and float(np.abs(tau).max()) > lim_min:
                # The actuators saturate whatever the controller asks (URDF efforts).
                over = np.abs(tau) > lim
                if over.any():
                    tau = np.clip(tau, -lim, lim)
                    sat = True
            L_q[k], L_v[k], L_tau[k] = q, v, tau
            L_qd[k], L_vd[k] = controller.q_d, controller.v_d
            L_e[k], L_ed[k] = controller.e, controller.edot
            L_f[k], L_fh[k], L_delta[k] = f, controller.f_hat, delta
            L_sat[k] = sat
            if k == n_steps:
                break
            for _ in range(sub):
                q, v = plant.step(q, v, tau, h, integ)
            if not (np.all(np.isfinite(v)) and np.all(np.isfinite(q))):
                raise SimulationDiverged(t + dt, "the state became non-finite")
            vmax = float(np.max(np.abs(v)))
            if vmax > max_speed:
                raise SimulationDiverged(
                    t + dt, f"joint speed {vmax:.3g} rad/s exceeds {max_speed:g} rad/s"
                )
            if bar is not None and k % 500 == 0:
                bar.update(500 if k else 0)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t_wall

    n = plane.normal
    task = controller.task
    log["q_angles"] = np.array([robot.angles_from_q(x) for x in L_q])
    log["q_d_angles"] = np.array([robot.angles_from_q(x) for x in L_qd])
    log["f_d"] = np.array([task.desired_force(t) for t in log["t"]])
    log["p_ref"] = np.array([task.point(t)[0] for t in log["t"]])
    log["f_n"] = -(log["f"] @ n)
    log["f_hat_n"] = -(log["f_hat"] @ n)
    log["f_d_n"] = -(log["f_d"] @ n)
    del log["q_d"]
    window = (T / 2.0, T) if window is None else window
    extra = {
        "wall_time_s": wall,
        "real_time_factor": T / wall if wall > 0 else math.inf,
        "effective_mass_kg": m_eff,
        "substeps": sub,
        "plant_step_s": h,
        "contact_model": contact.name,
        "contact_params": contact.params(),
        "controller_params": controller.params(),
        "estimator_params": controller.estimator.params(),
        "tuning": controller.tuning(),
    }
    result = Result(
        name,
        robot,
        plane,
        controller.name,
        controller.estimator.name,
        log,
        config,
        window,
        extra,
    )
    result.metrics.setdefault("warnings", []).extend(tracking_warnings(result))
    return result


#: A run whose peak force error (over the metrics window) exceeds this is reported (%).
WARN_PEAK_PCT = 5.0
#: ... and one whose RMS estimate error exceeds this share of the largest desired force (%).
WARN_ESTIMATE_PCT = 10.0


def tracking_warnings(result: Result) -> list[str]:
    """Warnings of a finished run that does not do what was asked (exit code stays 0).

    A peak force error above :data:`WARN_PEAK_PCT`; an estimate whose RMS
    distance to the plant's force exceeds :data:`WARN_ESTIMATE_PCT` of the
    largest desired force (both over the metrics window; sensor-free
    estimators only); a saturated arm (any sample, whole run).
    """
    m = result.metrics
    out = []
    peak = m["force_error_peak_pct"]
    t0, t1 = result.window
    if not math.isfinite(peak) or peak > WARN_PEAK_PCT:
        out.append(
            f"the run does not track: peak force error {peak:.3g} % over [{t0:g}, {t1:g}] s "
            f"(above {WARN_PEAK_PCT:g} %)"
        )
    sel = (result.t >= t0 - 1e-12) & (result.t <= t1 + 1e-12)
    fd_max = float(np.max(np.abs(result.f_d_n[sel]))) if sel.any() else 0.0
    est = m["force_estimate_rms_error"]
    if (
        result.estimator not in ("none", "sensor")
        and fd_max > 0
        and (not math.isfinite(est) or est > WARN_ESTIMATE_PCT / 100.0 * fd_max)
    ):
        out.append(
            f"the force estimate is far from the plant's force: RMS error {est:.3g} N "
            f"({100.0 * est / fd_max:.3g} % of the largest desired force {fd_max:.3g} N)"
        )
    n_sat = m["saturated_samples"]
    if n_sat:
        out.append(
            f"the arm saturated: {n_sat} of {len(result.t)} samples hit a joint effort limit"
        )
    return out
