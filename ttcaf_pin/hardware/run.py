"""A scenario on a robot: ``ttcaf-pin run FILE.toml`` with a ``[hardware]`` table.

The same scenario file, the same controller, the same outputs as in
simulation; only the plant is the robot behind a
:class:`~ttcaf_pin.hardware.backend.RobotBackend`. The run has three phases:

1. **Move to the start.** From wherever the arm is, a quintic joint-space
   move to the task's initial configuration at a bounded joint speed
   (``hardware.move_speed``), under a joint PD, then a short hold.
2. **The task.** The scenario's controller (with its approach into contact
   when ``task.approach`` is set) runs in the backend's loop: ``reset`` once,
   then ``step`` once per robot sample. A sample that arrives late by ``k``
   periods (missed samples) advances the controller by ``k`` periods with the
   newest measurement and the torque the robot held meanwhile (the observers
   integrate over the real elapsed time; the law's discretisation stays the
   one it was built for).
3. **Stop.** At the end, on Ctrl-C, a limit breach or a robot error, the
   robot leaves torque control; what was logged so far is written.

The robot's conventions are applied: a robot that compensates gravity
receives ``tau - g(q)`` (the model's ``g``); every command is clamped to the
torque-rate limit (``hardware.torque_rate_limit``, the smaller of it and 95 %
of the robot's own) and the joints' effort limits. The momentum observer is told
the torque the robot applied (the clamped command plus the model's
gravity), never a force or torque measurement: the estimate is sensorless.

On hardware ``log.npz`` also holds ``t_monotonic`` (the host's
``time.monotonic()`` at each sample) and ``t_robot`` (the robot's clock);
``f`` and ``f_n`` are the estimate (there is no true force);
``metrics.json`` gains ``loop`` (``rate_hz``, ``missed``, ``step_us_p50``,
``step_us_p99``, ``clamped``) and ``hardware``.
"""

from __future__ import annotations

import dataclasses
import gc
import math
import signal
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..control.watchdog import Watchdog
from ..exceptions import InvalidSample, ScenarioError, TTCAFError
from ..sim.result import Result
from .backend import BACKENDS, RobotBackend
from .safety import RobotStopped, TorqueRateLimiter, check_limits

__all__ = ["run_on_hardware", "HardwareResult", "HARDWARE_DEFAULTS"]

#: Defaults of the ``[hardware]`` keys (``None``: derived from the arm, see the key reference).
HARDWARE_DEFAULTS = {
    "backend": "franka",
    "address": "127.0.0.1",
    "torque_rate_limit": 1000.0,
    "force_limit": 30.0,
    "speed_limit": None,  # half the smallest URDF velocity limit
    "move_speed": None,  # a tenth of the smallest URDF velocity limit
    "timeout": 0.05,
    "command_delay": None,  # the backend's
}

#: Natural frequency (rad/s) and damping ratio of the joint PD of the move to the start.
MOVE_OMEGA, MOVE_ZETA = 10.0, 1.0
#: Hold at the start before the task begins (s).
SETTLE_TIME = 0.5
#: Share of the robot's own torque-rate limit the clamp may use.
RATE_MARGIN = 0.95
#: A reflex within this many samples of the start is cleared and the start retried once.
RETRY_SAMPLES = 200
#: Largest number of periods one late sample may advance the controller by.
MAX_CATCH_UP = 20


class HardwareResult(Result):
    """A :class:`~ttcaf_pin.simulation.Result` whose log also holds the robot's clocks."""

    LOG_KEYS = Result.LOG_KEYS + ("t_monotonic", "t_robot", "tau_sent")
    #: The log's ``f`` is the estimate (figures draw no "true" force).
    has_true_force = False


def _limit_vector(values, n: int, fallback: float) -> np.ndarray:
    a = np.asarray(values, dtype=float).reshape(-1)
    if a.size != n:
        a = np.full(n, fallback)
    return np.where(np.isfinite(a) & (a > 0), a, fallback)


class _Interrupt:
    """SIGINT -> a flag the loop checks each sample (the loop stops the robot itself)."""

    def __init__(self):
        self.hit = False
        self._old = None

    def __enter__(self):
        def handler(signum, frame):
            self.hit = True

        try:
            self._old = signal.signal(signal.SIGINT, handler)
        except ValueError:  # not the main thread: Ctrl-C stays a KeyboardInterrupt
            self._old = None
        return self

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)


#: SCHED_FIFO priority of the control loop when the host allows it (libfranka's
#: ``RealtimeConfig.kEnforce`` uses the highest; one lower leaves room for the robot's own).
RT_PRIORITY = 40


class _Realtime:
    """Run the loop under ``SCHED_FIFO`` while inside, when the host permits it.

    The robot's loop is a real-time loop (libfranka enforces real-time
    scheduling by default): without it a loaded host deschedules the process
    for tens of milliseconds and the robot holds a stale torque meanwhile. On
    a host that refuses (no privilege, another OS) the loop runs as it is and
    ``active`` stays ``False`` (reported in ``metrics.json``).
    """

    def __init__(self):
        self.active = False
        self._old = None

    def __enter__(self):
        import os

        try:
            self._old = (os.sched_getscheduler(0), os.sched_getparam(0))
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(RT_PRIORITY))
            self.active = True
        except (AttributeError, OSError):
            self.active = False
        return self

    def __exit__(self, *exc):
        import os

        if self.active and self._old is not None:
            try:
                os.sched_setscheduler(0, *self._old)
            except OSError:
                pass


class _Loop:
    """The state of one hardware run (buffers, counters, the backend)."""

    def __init__(self, backend: RobotBackend, robot, hw: dict, n_max: int):
        self.backend = backend
        self.robot = robot
        conv = backend.conventions
        self.period = float(conv.period)
        self.gravity_compensated = bool(conv.gravity_compensated)
        # a margin under the robot's own limit: a rate exactly at it is already a reflex
        rate = min(float(hw["torque_rate_limit"]), RATE_MARGIN * float(conv.torque_rate_limit))
        self.rate_limit = rate
        vl = _limit_vector(robot.model.velocityLimit, robot.nv, 1.0)
        self.speed_limit = (
            np.full(robot.nv, float(hw["speed_limit"])) if hw.get("speed_limit") else 0.5 * vl
        )
        self.move_speed = float(hw["move_speed"]) if hw.get("move_speed") else 0.1 * vl.min()
        self.force_limit = float(hw["force_limit"])
        self.timeout = float(hw["timeout"])
        cd = hw.get("command_delay")
        self.command_delay = int(conv.command_delay if cd is None else cd)
        self.effort = _limit_vector(robot.effort_limit, robot.nv, np.inf)
        self.data = robot.model.createData()
        self.interrupt = None
        self.limiter = None
        self.realtime = False
        self.stale = 0
        nq, nv = robot.nq, robot.nv
        self.n = 0
        self.log = {
            "t": np.zeros(n_max),
            "t_monotonic": np.zeros(n_max),
            "t_robot": np.zeros(n_max),
            "q": np.zeros((n_max, nq)),
            "v": np.zeros((n_max, nv)),
            "tau": np.zeros((n_max, nv)),
            "tau_sent": np.zeros((n_max, nv)),
            "q_d": np.zeros((n_max, nq)),
            "v_d": np.zeros((n_max, nv)),
            "e": np.zeros((n_max, nv)),
            "edot": np.zeros((n_max, nv)),
            "p": np.zeros((n_max, 3)),
            "f_hat": np.zeros((n_max, 3)),
            "delta": np.zeros(n_max),
            "saturated": np.zeros(n_max, dtype=bool),
        }
        self.step_us: list[float] = []
        self.missed = 0
        self.samples = 0
        self.retries: list[str] = []
        self.move_log: dict[str, list] = {"t_monotonic": [], "t_robot": [], "q": [], "v": [],
                                          "tau_sent": []}  # fmt: skip

    # ------------------------------------------------------------ helpers
    def g(self, q) -> np.ndarray:
        return pin.computeGeneralizedGravity(self.robot.model, self.data, q).copy()

    def read(self, t_run):
        if self.interrupt is not None and self.interrupt.hit:
            raise RobotStopped("interrupted (Ctrl-C)", t_run)
        try:
            s = self.backend.read()
        except KeyboardInterrupt:
            raise RobotStopped("interrupted (Ctrl-C)", t_run) from None
        except Exception as exc:
            raise RobotStopped(f"robot error: {type(exc).__name__}: {exc}", t_run) from None
        return s

    def send(self, tau_full: np.ndarray, q) -> tuple[np.ndarray, np.ndarray]:
        """Clamp and send; returns (the command sent, the torque applied per the model)."""
        tau_full = np.clip(tau_full, -self.effort, self.effort)
        g = self.g(q) if self.gravity_compensated else 0.0
        cmd = self.limiter(tau_full - g)
        try:
            self.backend.write(cmd)
        except Exception as exc:
            raise RobotStopped(f"robot error: {type(exc).__name__}: {exc}") from None
        return cmd, cmd + g

    # ------------------------------------------------------------ phase 1
    def move_to(self, robot, q_goal_angles, s0):
        """Quintic joint move from the state ``s0`` to ``q_goal_angles``, then a hold."""
        q_a = np.asarray(s0.q, dtype=float)
        dq = np.asarray(q_goal_angles, dtype=float) - q_a
        T = max(1.875 * float(np.max(np.abs(dq))) / self.move_speed, 0.5)
        q_pin = robot.q_from_angles(q_goal_angles)
        M = pin.crba(robot.model, self.data, q_pin)
        m = np.diag(M).copy()
        kp, kd = MOVE_OMEGA**2 * m, 2.0 * MOVE_ZETA * MOVE_OMEGA * m
        t0 = s0.t
        s = s0
        while True:
            tau_ref = s.t - t0
            if tau_ref > T + SETTLE_TIME:
                return s
            x = min(tau_ref / T, 1.0)
            h = 10 * x**3 - 15 * x**4 + 6 * x**5
            hd = (30 * x**2 - 60 * x**3 + 30 * x**4) / T if x < 1.0 else 0.0
            q_r, v_r = q_a + h * dq, hd * dq
            qp = robot.q_from_angles(s.q)
            tau = kp * (q_r - s.q) + kd * (v_r - s.v) + self.g(qp)
            check_limits(s.v, self.speed_limit, np.zeros(3), math.inf, robot.joint_names, None)
            cmd, _ = self.send(tau, qp)
            ml = self.move_log
            ml["t_monotonic"].append(time.monotonic())
            ml["t_robot"].append(s.t)
            ml["q"].append(np.array(s.q))
            ml["v"].append(np.array(s.v))
            ml["tau_sent"].append(cmd)
            s = self.read(None)

    def send_held(self) -> None:
        """Send the command the robot holds again (a stale sample gets no new answer)."""
        try:
            self.backend.write(self.limiter.prev.copy())
        except Exception as exc:
            raise RobotStopped(f"robot error: {type(exc).__name__}: {exc}") from None

    def _applied_now(self, q) -> np.ndarray:
        """The torque acting now per the model: the last command plus gravity."""
        g = self.g(q) if self.gravity_compensated else 0.0
        return self.limiter.prev + g

    # ------------------------------------------------------------ phase 2
    def task(self, ctrl, s, duration: float):
        robot, log = self.robot, self.log
        n_max = len(log["t"])
        t_robot0 = s.t
        k_run = 0  # periods since the task's start
        q = robot.q_from_angles(s.q)
        ctrl.reset(0.0, q, s.v)
        tau_applied = None
        delay = self.command_delay
        pending = [self._applied_now(q)] * delay  # the answers not yet acting
        t_prev = s.t
        late = 0.0
        prev = s
        while True:
            tic = time.perf_counter()
            k = 1 if self.n == 0 else int(round((s.t - t_prev) / self.period))
            t_prev = s.t
            stale = self.n > 0 and _stale(s, prev)
            if self.n > 0 and not stale:
                if k < 1:  # the same sample again: nothing to advance
                    k = 1
                self.missed += k - 1
                late = late + (k - 1) * self.period if k > 1 else 0.0
                if late > self.timeout:
                    msg = (f"missed deadline: {late * 1e3:.3g} ms of robot samples missed in a "
                           f"row (hardware.timeout = {self.timeout:g} s)")  # fmt: skip
                    raise RobotStopped(msg, k_run * self.period)
                k = min(k, MAX_CATCH_UP)
            if stale:
                # the same state again while the arm moves (a simulator whose physics
                # stalled while its stream went on): no new information and no time
                # elapsed for the arm; hold the command and do not advance the controller
                self.stale += 1
                late += self.period
                if late > self.timeout:
                    msg = (f"missed deadline: {late * 1e3:.3g} ms without a new robot state "
                           f"(hardware.timeout = {self.timeout:g} s)")  # fmt: skip
                    raise RobotStopped(msg, k_run * self.period)
                self.send_held()
                s = self.read(k_run * self.period)
                self.samples += 1
                continue
            prev = s
            q = robot.q_from_angles(s.q)
            v = np.asarray(s.v, dtype=float)
            for _ in range(k if self.n > 0 else 1):
                if self.n > 0:
                    k_run += 1
                t = k_run * self.period
                if t > duration + 1e-9:
                    return
                try:
                    tau = ctrl.step(t, q, v, dt=self.period, tau_measured=tau_applied)
                except InvalidSample as exc:
                    raise RobotStopped(f"watchdog: {exc}", t) from None
            rec = ctrl.last
            check_limits(v, self.speed_limit, rec.f_hat, self.force_limit, robot.joint_names, t)
            cmd, applied = self.send(np.asarray(tau, dtype=float), q)
            if delay:  # the torque behind the next sample: the answer ``delay`` samples back
                pending.append(applied)
                tau_applied = pending.pop(0)
            else:
                tau_applied = applied
            j = self.n
            if j < n_max:
                log["t"][j] = t
                log["t_monotonic"][j] = time.monotonic()
                log["t_robot"][j] = s.t - t_robot0
                log["q"][j] = q
                log["v"][j] = v
                log["tau"][j] = tau_applied
                log["tau_sent"][j] = cmd
                log["q_d"][j] = rec.q_d
                log["v_d"][j] = rec.v_d
                log["e"][j] = rec.e
                log["edot"][j] = rec.edot
                log["p"][j] = robot.frame_pose(q).translation
                log["f_hat"][j] = rec.f_hat
                log["delta"][j] = rec.delta_c
                log["saturated"][j] = rec.saturated
                self.n += 1
            self.step_us.append((time.perf_counter() - tic) * 1e6)
            s = self.read(t)
            self.samples += 1


def _stale(s, prev) -> bool:
    """``True`` when sample ``s`` repeats ``prev`` exactly while the arm moves (no new state)."""
    v = np.asarray(s.v)
    return bool(
        np.any(v != 0.0) and np.array_equal(s.q, prev.q) and np.array_equal(v, np.asarray(prev.v))
    )


def _robot_urdf(sc, backend, out: Path):
    """The scenario with ``robot.urdf`` set to the backend's URDF when it names no model."""
    if "model" in sc.robot or "urdf" in sc.robot:
        return sc
    text = backend.urdf()
    if text is None:
        raise RobotStopped(
            f"robot.model / robot.urdf not given and the {backend.name!r} backend serves no "
            "model: give one in [robot]"
        )
    path = out / "robot.urdf"
    path.write_text(text, encoding="utf-8")
    return sc.replace(**{"robot.urdf": str(path.resolve())})


def _check_urdf_file(sc) -> None:
    """Raise a :class:`ScenarioError` on ``robot.urdf`` when it names no file."""
    if "urdf" not in sc.robot:
        return
    path = Path(sc.resolve_path(sc.robot["urdf"]))
    if not path.is_file():
        raise ScenarioError(f"URDF file not found: {path} (the arm's URDF, a path relative "
                            "to the scenario file)", key="robot.urdf", file=sc.file)  # fmt: skip


def _result(sc, b, loop: _Loop, stopped: RobotStopped | None, hw: dict) -> HardwareResult:
    robot, task = b["robot"], b["task"]
    n = loop.n
    log = {k: v[:n].copy() for k, v in loop.log.items()}
    log["f"] = log["f_hat"].copy()  # no true force on a robot: the estimate
    log["q_angles"] = robot.angles_from_qs(log["q"]) if n else np.zeros((0, robot.nv))
    log["q_d_angles"] = robot.angles_from_qs(log["q_d"]) if n else np.zeros((0, robot.nv))
    ts = log["t"]
    log["f_d"] = np.array([task.desired_force(t) for t in ts]).reshape(n, 3)
    log["p_ref"] = np.array([task.point(t)[0] for t in ts]).reshape(n, 3)
    nrm = b["plane"].normal
    log["f_n"] = -(log["f"] @ nrm)
    log["f_hat_n"] = -(log["f_hat"] @ nrm)
    log["f_d_n"] = -(log["f_d"] @ nrm)
    del log["q_d"]
    T = sc.duration
    end = float(ts[-1]) if n else 0.0
    window = tuple(sc.window) if sc.window else (T / 2.0, T)
    if stopped is not None:
        window = (min(window[0], end), max(min(window[1], end), min(window[0], end) + 1e-9))
    phase_warnings, more = [], {}
    if getattr(task, "phase_metrics", None) is not None and n > 1:
        try:
            window, more, phase_warnings = task.phase_metrics(log, window)
        except (TTCAFError, ValueError, IndexError):
            pass
    wall = float(log["t_monotonic"][-1] - log["t_monotonic"][0]) if n > 1 else 0.0
    us = np.asarray(loop.step_us) if loop.step_us else np.zeros(1)
    ctrl = b["controller"]
    est = getattr(ctrl, "estimator", None)
    extra = {
        "substeps": 1,
        "engine": f"hardware:{loop.backend.name}",
        "wall_time_s": wall,
        "real_time_factor": end / wall if wall > 0 else 0.0,
        "loop": {
            "rate_hz": (n - 1) / wall if wall > 0 else 0.0,
            "missed": int(loop.missed),
            "samples": int(loop.samples),
            "step_us_p50": float(np.percentile(us, 50)),
            "step_us_p99": float(np.percentile(us, 99)),
            "clamped": int(loop.limiter.clamped) if loop.limiter else 0,
            "realtime": bool(loop.realtime),
            "stale": int(loop.stale),
        },
        "hardware": {
            **{k: hw[k] for k in HARDWARE_DEFAULTS if hw.get(k) is not None},
            "conventions": dataclasses.asdict(loop.backend.conventions),
            "torque_rate_limit_used": loop.rate_limit,
            "command_delay_used": loop.command_delay,
            "start_retries": list(loop.retries),
            "stopped": stopped is not None,
            "reason": "end of the run" if stopped is None else stopped.reason,
            "force": "estimate (sensorless; there is no true force on a robot)",
        },
        "controller_params": ctrl.params(),
        "estimator_params": {} if est is None else est.params(),
        **more,
    }
    ident = getattr(ctrl, "identifier", None)
    result = HardwareResult(
        sc.name, robot, b["plane"], ctrl.name, "none" if est is None else est.name, log,
        b["config"], window, extra,
    )  # fmt: skip
    if ident is not None and getattr(ident, "active", False):
        result.metrics["identification_final"] = {"active": True}
    result.metrics.setdefault("warnings", []).extend(phase_warnings)
    if loop.move_log["t_robot"]:
        result.extra_logs["move"] = {k: np.asarray(v) for k, v in loop.move_log.items()}
    return result


def run_on_hardware(sc, out, *, figures=True, animation=True, formats=("png",), say=print):
    """Run scenario ``sc`` on its ``[hardware]`` robot and write the outputs to ``out``.

    Returns the :class:`HardwareResult` (written). Raises :class:`RobotStopped`
    (after writing the log so far) when the run was stopped early.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    hw = {**HARDWARE_DEFAULTS, **sc.hardware}
    _check_urdf_file(sc)  # before the robot is touched: bad input fails in seconds
    cls = BACKENDS[hw["backend"]]
    backend = cls(address=hw["address"])
    try:
        backend.connect()
        backend.read_state()  # the robot answers
    except TTCAFError:
        raise
    except Exception as exc:
        msg = f"cannot connect to {hw['address']}: {type(exc).__name__}: {exc}"
        raise RobotStopped(msg) from None
    stopped = None
    loop = None
    try:
        sc_r = _robot_urdf(sc, backend, out)
        b = sc_r.build()
        robot = b["robot"]
        ctrl = Watchdog(b["controller"], timeout=float(hw["timeout"]))
        b["controller"] = ctrl
        n_max = int(math.ceil(sc.duration / backend.conventions.period)) + 2
        loop = _Loop(backend, robot, hw, n_max)
        q_start = robot.angles_from_q(b["q0"])
        say(f"hardware: {backend.name} at {hw['address']}; moving to the start "
            f"(at most {loop.move_speed:.3g} rad/s)")  # fmt: skip
        with _Interrupt() as intr, _Realtime() as rt:
            loop.interrupt = intr
            loop.realtime = rt.active
            for attempt in (1, 2):
                backend.start()
                s = loop.read(None)
                # the clamp starts from the command the robot holds (an idle servo's, say)
                tau0 = np.zeros(robot.nv) if s.tau_d is None else s.tau_d
                loop.limiter = TorqueRateLimiter(loop.rate_limit, loop.period, tau0)
                try:
                    s = loop.move_to(robot, q_start, s)
                    break
                except RobotStopped as exc:
                    # a reflex on the first commands (the robot's history of the command
                    # differed from what it reported): clear it and start again, once
                    first = len(loop.move_log["t_robot"]) < RETRY_SAMPLES
                    if attempt == 2 or "reflex" not in exc.reason or not first:
                        raise
                    backend.stop()
                    if not backend.recover():
                        raise
                    loop.retries.append(exc.reason)
                    loop.move_log = {k: [] for k in loop.move_log}
            say("hardware: at the start; running the task")
            gc.collect()
            gc.disable()  # no collector pause inside the loop (the buffers are preallocated)
            try:
                loop.task(ctrl, s, sc.duration)
            finally:
                gc.enable()
    except RobotStopped as exc:
        stopped = exc
    finally:
        backend.stop()
    if loop is None:
        raise stopped if stopped is not None else RobotStopped("setup failed")
    result = _result(sc_r, b, loop, stopped, hw)
    result.save(out, figures=figures and loop.n > 1, animation=animation and loop.n > 1,
                formats=formats)  # fmt: skip
    if stopped is not None:
        raise stopped
    return result
