"""The closed loop: :func:`simulate` (set-up, the sampled loop, the finished run).

The controller is sampled at ``control_rate`` with a zero-order hold; between
samples the plant (:mod:`ttcaf_pin.sim.plant_base`, the engine
:attr:`~ttcaf_pin.sim.config.SimulationConfig.engine` names) is integrated with
``substeps`` steps of RK4 or semi-implicit Euler. The compiled loop
(:mod:`ttcaf_pin.native`) runs it instead when it covers the run.

The loop talks to the controller through the protocol
(:class:`~ttcaf_pin.protocol.BaseController`): ``dt``, ``reset``, ``step``,
``last``, ``name``, ``params``, ``tuning``, ``warnings``, and the documented
capabilities ``task``, ``traj``, ``estimator``, ``identifier`` and
``identified_law`` (the optional ones read with ``getattr``).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..contact import ContactModel, Plane
from ..control import native_step
from ..exceptions import ConfigurationError, SimulationDiverged
from ..protocol import BaseController
from ..robot import Robot
from . import native
from .config import SimulationConfig
from .engine import make_plant
from .metrics import identification_metrics, normal_metrics, window_rms
from .plant_base import BasePlant
from .result import Result
from .run_warnings import controller_warnings, tracking_warnings
from .step_plan import StepPlan, plan_plant_step

__all__ = ["simulate"]


def simulate(
    robot: Robot,
    plane: Plane,
    contact: ContactModel,
    controller: BaseController,
    config: SimulationConfig,
    q0: ArrayLike,
    v0: ArrayLike | None = None,
    *,
    name: str = "run",
    window: tuple[float, float] | None = None,
    progress: bool = False,
    plant_model: pin.Model | None = None,
    friction: Any = None,
) -> Result:
    """Run the closed loop and return the :class:`Result`.

    Args:
        robot: The arm (shared with the controller; the plant has its own data).
        plane: The true surface.
        contact: The true contact model.
        controller: Any :class:`~ttcaf_pin.protocol.BaseController` (a built-in law,
            a :class:`~ttcaf_pin.watchdog.Watchdog`, your own) built on the same
            robot; its ``dt`` must match ``config.control_rate``. The log is
            read from its :attr:`~ttcaf_pin.protocol.BaseController.last` record.
        config: Duration, rates, integrator, noise.
        q0: Initial Pinocchio configuration (nq).
        v0: Initial velocity (nv, rad/s or m/s); default zero.
        window: Metrics window ``(t0, t1)``; default ``[T/2, T]``.
        progress: Show a tqdm bar on a terminal for runs over about a second.
        plant_model: The simulated arm when it is not ``robot.model`` (see
            :class:`~ttcaf_pin.sim.plant.Plant`); the controller never sees it.
        friction: Joint friction of the simulated arm (see
            :class:`~ttcaf_pin.sim.plant.Plant`); auto substeps also resolve its fastest
            decay (``h rate <= 1``).

    Raises:
        UnstableStep: The plant step cannot be stable for this contact.
        SimulationDiverged: Non-finite or runaway state (says when).

    Three steps: the set-up (plant, plant step, log, ``reset``), the sampled
    loop, the metrics and warnings of the finished log.
    """
    run = _set_up(robot, plane, contact, controller, config, q0, v0, plant_model, friction)
    bar = None if run.native_loop is not None else _progress(run.n_steps, progress)
    t_wall = time.perf_counter()
    try:
        if run.native_loop is not None:
            _run_native(run, config)
        else:
            _run_loop(run, controller, config, bar)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t_wall
    return _finish(run, controller, plane, contact, config, name, window, wall)


@dataclass
class _Run:
    """A run between its set-up and its metrics: the plant, the state, the log."""

    robot: Robot
    plant: BasePlant
    step: StepPlan
    q: np.ndarray
    v: np.ndarray
    n_steps: int
    every: int
    log: dict
    max_speed: float
    phased: bool
    id_log: dict | None = None
    id_rec: Any = None
    backend: str = "python"
    backend_reason: str | None = None
    native_loop: Any = None  # a native.NativeLoop when the compiled loop runs it


def _set_up(robot, plane, contact, controller, config, q0, v0, plant_model, friction) -> _Run:
    """Check the controller against the config, build the plant, allocate the log, reset."""
    dt = config.dt
    if abs(controller.dt - dt) > 1e-12:
        raise ConfigurationError(
            f"controller period {controller.dt} s does not match "
            f"control_rate {config.control_rate} Hz"
        )
    q = np.asarray(q0, dtype=float).copy()
    plant = make_plant(
        robot, plane, contact, config, controller.task, q, model=plant_model, friction=friction
    )
    v = np.zeros(robot.nv) if v0 is None else np.asarray(v0, dtype=float).copy()
    sp = plan_plant_step(robot, plane, contact, controller.task, config, q, plant=plant)
    n_steps = int(round(config.duration / dt))
    every = int(config.log_every)
    N = n_steps // every + 1  # logged samples: k = 0, every, 2 every, ...
    nq, nv = robot.nq, robot.nv
    log = {
        "t": np.arange(N) * (dt * every),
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
    max_speed = config.max_speed
    if max_speed is None:
        vl = np.asarray(robot.model.velocityLimit, dtype=float)
        vl = vl[np.isfinite(vl) & (vl > 0)]
        max_speed = 10.0 * float(vl.max()) if vl.size else 1e3
    phased = getattr(controller.task, "phase_metrics", None) is not None  # approach first
    run = _Run(robot, plant, sp, q, v, n_steps, every, log, max_speed, phased)
    controller.reset(0.0, q, v)
    # Online identification (issue 11): its estimates, one row per sample.
    ident = getattr(controller, "identifier", None)
    if ident is not None and ident.active:
        run.id_log, run.id_rec = ident.recorder(N)
        run.id_log["delta_c"] = np.zeros(N)
    # The compiled loop (ttcaf_pin.native) when it covers the run.
    run.backend, run.backend_reason = native.choose_backend(
        config.backend, controller, plant, contact, config
    )
    if run.backend == "native":
        run.native_loop = native.NativeLoop(controller, plant, n_steps + 1)
    elif config.backend != "python":  # the Python loop: its controller may step compiled
        run.backend_reason = native.python_loop_reason(run.backend_reason, controller)
    return run


def _run_loop(run: _Run, controller: BaseController, config: SimulationConfig, bar=None) -> None:
    """The sampled loop: contact force, measurement, ``controller.step``, log, plant.

    Reads the controller's :class:`~ttcaf_pin.protocol.StepRecord` (``controller.last``)
    after each step; writes the rows of ``run.log``.

    Raises:
        SimulationDiverged: Non-finite or runaway state (says when).
    """
    robot, plant, log = run.robot, run.plant, run.log
    dt, nv = config.dt, robot.nv
    n_steps, every = run.n_steps, run.every
    sub, h, integ = run.step.substeps, run.step.h, config.integrator
    q, v = run.q, run.v
    rng = np.random.default_rng(config.seed)
    noisy = config.q_noise > 0 or config.v_noise > 0
    from ..realdata.measurement import measurement_model

    meas = measurement_model(config.measurement)  # None: exact (or Gaussian) measurement
    if meas is not None:
        meas.start(nv, dt, rng)
    max_speed, max_perr = run.max_speed, config.max_position_error
    lim = robot.effort_limit
    lim_finite = bool(np.any(np.isfinite(lim)))
    lim_min = float(np.min(lim))
    phased, task = run.phased, controller.task
    P_ref = None if phased else controller.traj.p
    k_ref_last = -1 if P_ref is None else len(P_ref) - 1  # a run may outlast its plan
    id_rec = run.id_rec
    L_dc = run.id_log["delta_c"] if id_rec is not None else None
    L_q, L_v, L_tau, L_qd, L_vd = log["q"], log["v"], log["tau"], log["q_d"], log["v_d"]
    L_e, L_ed, L_p, L_f, L_fh = log["e"], log["edot"], log["p"], log["f"], log["f_hat"]
    L_delta, L_sat = log["delta"], log["saturated"]
    j = 0  # next log row
    # A diverging loop overflows before the checks below catch it: no numpy warnings.
    old_err = np.seterr(over="ignore", invalid="ignore")
    # backend = "python" is the reference end to end: its controller steps in Python too;
    # otherwise the controller takes its own path (Controller.step_backend: compiled when
    # its per-step form covers it, native.python_loop_reason says which in metrics.json).
    restore = native_step.python_steps(controller) if config.backend == "python" else _noop
    try:
        for k in range(n_steps + 1):
            t = k * dt
            f, delta, _, _ = plant.contact_force(q, v)
            p_k = plant.point
            if k % 10 == 0:
                pe = p_k - (task.p_ref if phased else P_ref[min(k, k_ref_last)])  # as compiled
                pe = math.sqrt(float(pe @ pe))
                if pe > max_perr:
                    raise SimulationDiverged(
                        t,
                        f"the contact point is {pe:.3g} m from its reference "
                        f"(limit {max_perr:g} m)",
                    )
            if meas is not None:
                qm, vm = meas.measure(robot, q, v)
            elif noisy:
                qm = robot.integrate(q, rng.normal(0.0, config.q_noise, nv))
                vm = v + rng.normal(0.0, config.v_noise, nv)
            else:
                qm, vm = q, v
            tau = controller.step(t, qm, vm, f)
            rec = controller.last
            sat = rec.saturated
            if lim_finite and float(np.abs(tau).max()) > lim_min:
                # The actuators saturate whatever the controller asks (URDF efforts).
                over = np.abs(tau) > lim
                if over.any():
                    tau = np.clip(tau, -lim, lim)
                    sat = True
            if k % every == 0:
                L_q[j], L_v[j], L_tau[j] = q, v, tau
                L_qd[j], L_vd[j] = rec.q_d, rec.v_d
                L_e[j], L_ed[j] = rec.e, rec.edot
                L_f[j], L_fh[j], L_delta[j] = f, rec.f_hat, delta
                L_sat[j] = sat
                L_p[j] = p_k
                if id_rec is not None:
                    id_rec(j)
                    L_dc[j] = rec.delta_c
                j += 1
            if k == n_steps:
                break
            q, v = plant.advance(q, v, tau, h, sub, integ)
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
        np.seterr(**old_err)
        restore()  # the controller's own choice again
    run.q, run.v = q, v


def _noop() -> None:
    return None


def _run_native(run: _Run, config: SimulationConfig) -> None:
    """The same loop as :func:`_run_loop`, compiled (:class:`~ttcaf_pin.native.NativeLoop`):
    it writes the rows of ``run.log`` and raises the same :class:`SimulationDiverged`."""
    from ..realdata.measurement import measurement_model

    n, nv = run.n_steps, run.robot.nv
    meas = measurement_model(config.measurement)  # None: exact (or Gaussian) measurement
    if meas is None:
        noise, spec = native.measurement_noise(config, n + 1, nv), None
    else:  # its random numbers: the Python loop's stream, drawn upfront in its order
        rng = np.random.default_rng(config.seed)
        noise, spec = None, meas.native_spec(run.robot, config.dt, n + 1, rng)
    old_err = np.seterr(over="ignore", invalid="ignore")
    try:
        run.native_loop.run(
            run.q, run.v, n, run.every, run.step.h, run.step.substeps, config.integrator,
            run.max_speed, config.max_position_error, noise, run.log, run.id_log, spec,
        )  # fmt: skip
    finally:
        np.seterr(**old_err)


def _finish(run, controller, plane, contact, config, name, window, wall) -> Result:
    """Derived log columns, the metrics window, the metrics and the warnings."""
    robot, log, plant, T = run.robot, run.log, run.plant, config.duration
    n = plane.normal
    task = controller.task
    log["q_angles"] = robot.angles_from_qs(log["q"])
    log["q_d_angles"] = robot.angles_from_qs(log["q_d"])
    ts = log["t"]
    if hasattr(task, "points"):  # one array pass (a TaskReference)
        log["f_d"], log["p_ref"] = task.desired_forces(ts), task.points(ts)
    else:  # a task with phases (approach): sample by sample
        log["f_d"] = np.array([task.desired_force(t) for t in ts])
        log["p_ref"] = np.array([task.point(t)[0] for t in ts])
    geo = plane.along(ts) if hasattr(plane, "along") else plane  # a moving surface: at t
    if isinstance(plane, Plane) or isinstance(getattr(plane, "base", None), Plane):  # (moving)
        log["f_n"] = -(log["f"] @ n)
        log["f_hat_n"] = -(log["f_hat"] @ n)
        log["f_d_n"] = -(log["f_d"] @ n)
    else:  # a curved surface: normal components along the true local normal at the contact
        N = geo.normals(log["p"])
        log["f_n"] = -np.einsum("ij,ij->i", log["f"], N)
        log["f_hat_n"] = -np.einsum("ij,ij->i", log["f_hat"], N)
        log["f_d_n"] = -np.einsum("ij,ij->i", log["f_d"], task.normals(ts))
    # the tangential part (friction) of the force and of its estimate (issue 23)
    N_true = geo.normals(log["p"])
    f_t = log["f"] + log["f_n"][:, None] * N_true
    fh_t = log["f_hat"] + log["f_hat_n"][:, None] * N_true
    del log["q_d"]
    window = (T / 2.0, T) if window is None else window
    phase_warnings = []
    if run.phased:  # the window excludes the approach; impact metrics
        window, more, phase_warnings = task.phase_metrics(log, window)
    estimator = getattr(controller, "estimator", None)
    extra = {
        "wall_time_s": wall,
        "real_time_factor": T / wall if wall > 0 else math.inf,
        "effective_mass_kg": run.step.m_eff,
        "substeps": run.step.substeps,
        "plant_step_s": run.step.h,
        "log_every": run.every,
        "engine": plant.engine,
        "engine_params": plant.info(),
        "backend": run.backend,
        "surface": plane.info() if hasattr(plane, "info") else {"shape": "plane"},
        "force_tangential_estimate_rms_N": window_rms(ts, fh_t - f_t, window),
        "contact_model": contact.name,
        "contact_params": contact.params(),
        "controller_params": controller.params(),
        "estimator_params": {} if estimator is None else estimator.params(),
        "tuning": controller.tuning(),
    }
    if run.backend_reason is not None:
        extra["backend_reason"] = run.backend_reason
    if run.id_rec is not None:
        log.update(run.id_log)
        extra["identification"] = identification_metrics(controller, run.id_log)
        normal = normal_metrics(n, log, window)  # an unknown surface (belief.shape)
        if normal is not None:
            extra["surface"] = {**extra["surface"], **normal}
            # f_d is asked along the surface's normal, whatever the initial guess's tilt
            log["f_d_n"] = -(log["f_d"] @ task.plane.normal)
    if run.phased:
        extra.update(more)
    result = Result(
        name,
        robot,
        plane,
        controller.name,
        "none" if estimator is None else estimator.name,
        log,
        config,
        window,
        extra,
    )
    warnings = result.metrics.setdefault("warnings", [])
    warnings.extend(phase_warnings)
    warnings.extend(tracking_warnings(result))
    warnings.extend(controller_warnings(controller))
    return result


def _progress(total: int, enabled):
    """A tqdm bar of ``total`` steps on a terminal (``enabled = "always"``: anywhere), or None."""
    if not enabled or (enabled != "always" and not sys.stderr.isatty()):
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return None
    # delay: a bar appears only for runs longer than about a second
    return tqdm(total=total, unit="step", delay=1.0, mininterval=0.25, leave=False)
