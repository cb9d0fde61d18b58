"""Closed-loop simulation: plant, integrators, sampled control, :class:`Result`.

The plant is ``M(q) a + h(q, v) = tau - J(q)^T f`` (convention (1'), docs/theory.md) through
Pinocchio's ``aba``, with ``f`` the contact model's force at the current
state. The controller is sampled at ``control_rate`` with a zero-order hold;
between samples the plant is integrated with ``substeps`` steps of RK4 or
semi-implicit (symplectic) Euler. The plant has its own Pinocchio ``Data`` so
that it never disturbs the controller's buffers.

``SimulationConfig.engine`` chooses the plant: ``"pinocchio"`` (:class:`Plant`,
the default) or ``"mujoco"`` (:class:`~ttcaf_pin.mujoco_plant.MujocoPlant`,
extra ``ttcaf-pin[mujoco]``). Both implement :class:`BasePlant`, and the loop
calls only its methods.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from . import native, native_step
from .contact import ContactModel, Plane
from .exceptions import ConfigurationError, SimulationDiverged, UnstableStep
from .protocol import BaseController
from .robot import Robot

__all__ = [
    "SimulationConfig",
    "BasePlant",
    "Plant",
    "make_plant",
    "Result",
    "StepPlan",
    "plan_plant_step",
    "simulate",
    "compute_metrics",
    "identification_metrics",
    "INTEGRATORS",
    "ENGINES",
    "tracking_warnings",
    "WARN_PEAK_PCT",
    "WARN_ESTIMATE_PCT",
]

INTEGRATORS = ("rk4", "semi-implicit-euler")
#: Plant engines of :attr:`SimulationConfig.engine`.
ENGINES = ("pinocchio", "mujoco")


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
        log_every: Keep every ``log_every``-th control sample in the log (1: all).
            The loop still runs every sample; the metrics are computed on the
            kept samples. Long runs use it to bound the log's memory.
        engine: The plant, one of :data:`ENGINES`.
        mujoco_contact: MuJoCo's contact (``engine = "mujoco"``): ``"calibrated"``
            (soft contact matched to the contact law), ``"native"`` (the
            ``mujoco_*`` parameters below) or ``"law"`` (the contact law applied
            as a force); see :mod:`ttcaf_pin.mujoco_plant`.
        mujoco_solref, mujoco_solimp, mujoco_friction, mujoco_condim: MuJoCo's
            ``solref`` (2), ``solimp`` (5), ``friction`` (1 to 5 numbers) and
            ``condim`` (1, 3, 4, 6) of ``"native"``; ``None``: MuJoCo's default.
        backend: Who runs the closed loop, one of :data:`~ttcaf_pin.native.BACKENDS`:
            ``"auto"`` (default) the compiled loop when it covers the run, else
            Python; ``"native"`` the compiled loop or a :class:`ConfigurationError`
            naming what it does not cover; ``"python"`` the reference loop.
    """

    duration: float
    control_rate: float = 1000.0
    integrator: str = "rk4"
    substeps: int | str = "auto"
    q_noise: float = 0.0
    v_noise: float = 0.0
    seed: int = 0
    measurement: str = "exact"
    max_speed: float | None = None
    max_position_error: float = 0.5
    check_step: bool = True
    log_every: int = 1
    engine: str = "pinocchio"
    mujoco_contact: str = "calibrated"
    mujoco_solref: tuple | None = None
    mujoco_solimp: tuple | None = None
    mujoco_friction: tuple | None = None
    mujoco_condim: int | None = None
    backend: str = "auto"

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
        if (
            isinstance(self.log_every, bool)
            or not isinstance(self.log_every, int | np.integer)
            or self.log_every < 1
        ):
            raise ConfigurationError(f"log_every must be an integer >= 1, got {self.log_every!r}")
        for k in ("q_noise", "v_noise"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigurationError(f"{k} must be >= 0, got {v!r}")
        from .realdata.measurement import measurement_model

        measurement_model(self.measurement)  # "exact" | "realistic" (ttcaf_pin.realdata)
        self._check_engine()
        if self.backend not in native.BACKENDS:
            raise ConfigurationError(
                f"unknown backend {self.backend!r}; valid: {', '.join(native.BACKENDS)}"
            )

    def _check_engine(self) -> None:
        if self.engine not in ENGINES:
            raise ConfigurationError(f"unknown engine {self.engine!r}; valid: {', '.join(ENGINES)}")
        contacts = ("calibrated", "native", "law")
        if self.mujoco_contact not in contacts:
            raise ConfigurationError(
                f"unknown mujoco_contact {self.mujoco_contact!r}; valid: {', '.join(contacts)}"
            )
        for k, sizes in (("mujoco_solref", (2,)), ("mujoco_solimp", (3, 5)),
                         ("mujoco_friction", (1, 2, 3, 4, 5))):  # fmt: skip
            val = getattr(self, k)
            if val is None:
                continue
            arr = np.asarray(val, dtype=float).reshape(-1)
            if arr.size not in sizes or not np.all(np.isfinite(arr)):
                raise ConfigurationError(
                    f"{k} must be {' or '.join(map(str, sizes))} finite numbers, got {val!r}"
                )
            if k == "mujoco_friction" and np.any(arr < 0):
                raise ConfigurationError(f"{k} must be >= 0, got {val!r}")
            setattr(self, k, tuple(float(x) for x in arr))
        if self.mujoco_condim is not None and self.mujoco_condim not in (1, 3, 4, 6):
            raise ConfigurationError(
                f"mujoco_condim must be 1, 3, 4 or 6, got {self.mujoco_condim!r}"
            )

    @property
    def dt(self) -> float:
        return 1.0 / self.control_rate


class BasePlant(ABC):
    """What :func:`simulate` needs from a plant (the simulated robot and its contact).

    The loop calls :meth:`contact_force` once per control sample (then reads
    :attr:`point`), :meth:`advance` once per control period, and
    :meth:`effective_mass` once before the run; :meth:`info` goes into the
    metrics as ``engine_params``.
    """

    engine = ""

    @abstractmethod
    def contact_force(self, q, v):
        """``(f, delta, delta_dot, J)`` at ``(q, v)``: world force the robot applies (N),
        penetration (m), its rate (m/s), linear contact Jacobian (3 x nv)."""

    @property
    @abstractmethod
    def point(self) -> np.ndarray:
        """Contact point (m, world) at the last :meth:`contact_force`."""

    @abstractmethod
    def step(self, q, v, tau, h: float, integrator: str):
        """Advance ``(q, v)`` by ``h`` seconds under constant ``tau``; returns ``(q, v)``."""

    def advance(self, q, v, tau, h: float, n: int, integrator: str):
        """``n`` steps of :meth:`step` (one control period under the held ``tau``)."""
        for _ in range(n):
            q, v = self.step(q, v, tau, h, integrator)
        return q, v

    @abstractmethod
    def effective_mass(self, q) -> float:
        """Mass (kg) the contact sees along the normal."""

    def info(self) -> dict:
        """Engine description for the metrics."""
        return {"engine": self.engine}


class Plant(BasePlant):
    """Rigid arm + contact model, integrated with RK4 or semi-implicit Euler.

    ``model`` (default ``robot.model``) is the arm actually simulated, e.g. a
    perturbed copy from :mod:`ttcaf_pin.plant_model` (same joints and frames);
    ``friction`` (a :class:`~ttcaf_pin.plant_model.JointFriction` or ``None``)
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


def make_plant(
    robot: Robot,
    plane: Plane,
    contact: ContactModel,
    config: SimulationConfig,
    task=None,
    q0=None,
    *,
    model: pin.Model | None = None,
    friction=None,
) -> BasePlant:
    """The plant :attr:`SimulationConfig.engine` names.

    ``task`` (a :class:`~ttcaf_pin.reference.TaskReference`) gives MuJoCo's
    calibrated contact its operating point, the mean desired force; ``q0`` is
    added to MuJoCo's load check. ``model`` and ``friction``: the simulated
    arm when it is not the URDF (see :class:`Plant`); MuJoCo takes the model,
    not (yet) the joint friction.
    """
    if config.engine == "pinocchio":
        if hasattr(plane, "set_time"):  # a moving surface (issue 23): the plant has a clock
            from .surfaces.moving_plant import MovingPlant

            return MovingPlant(robot, plane, contact, model=model, friction=friction)
        return Plant(robot, plane, contact, model=model, friction=friction)
    if hasattr(plane, "set_time"):
        raise ConfigurationError('a moving surface runs on engine = "pinocchio" only')
    if friction:
        raise ConfigurationError(
            'plant joint friction is not supported with engine = "mujoco" yet; '
            "use the pinocchio engine or drop [plant.joint_friction]"
        )
    from .mujoco_plant import MujocoPlant

    f_op = 1.0
    if task is not None:
        f_op = float(task.force.offset) or float(task.hints(config.duration).f_max) or 1.0
    native = {
        "solref": config.mujoco_solref,
        "solimp": config.mujoco_solimp,
        "friction": config.mujoco_friction,
        "condim": config.mujoco_condim,
    }
    return MujocoPlant(
        robot,
        plane,
        contact,
        model,
        mode=config.mujoco_contact,
        f_op=f_op,
        native=native,
        integrator=config.integrator,
        check_configurations=() if q0 is None else (q0,),
    )


def compute_metrics(t, f_n, f_d_n, f, f_hat, p, p_ref, window) -> dict:
    """The metrics of docs/theory.md (*Metrics*) over ``window = (t0, t1)``.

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


def identification_metrics(controller, id_log: dict) -> dict:
    """What the identifier found: final estimates, when it was first trusted (s),
    the basis in use and the controller's law."""
    ident = controller.identifier
    out = {"model": ident.name, "source": ident.source, "feedforward": ident.feedforward}
    law = getattr(controller, "_law", None)
    if law is not None:
        out["law"] = law.mode
    if hasattr(ident, "basis_in_use"):
        out["basis"] = ident.basis_in_use()
    for k in ident.LOG_FIELDS:
        val = id_log[f"id_{k}"][-1]
        out[k] = bool(val) if k == "trusted" else float(val)
    out["time_trusted"] = None if ident.t_trusted is None else float(ident.t_trusted)
    switches = getattr(ident, "switches", None)
    if switches:
        out["switches"] = [[t, basis] for t, basis in switches]
    return out


class Result:
    """A finished run: the log, its metrics, and ways to look at it.

    Arrays (N samples, one per control period, ``t`` in s): ``t``, ``q``
    (Pinocchio), ``q_angles``, ``v``, ``tau``, ``q_d_angles``, ``v_d``, ``e``,
    ``edot``, ``p``, ``p_ref`` (m), ``f``, ``f_hat``, ``f_d`` (N, world),
    ``f_n``, ``f_hat_n``, ``f_d_n`` (normal components, N), ``delta`` (m),
    ``saturated`` (bool). ``metrics`` is the dict written to ``metrics.json``.
    ``extra_logs`` (``{name: {key: array}}``, empty by default) are written
    next to ``log.npz`` as ``name.npz`` (e.g. a calibration phase before ``t = 0``).

    With online identification also ``id_stiffness`` (N/m), ``id_surface_offset``
    (m, from the believed plane), ``id_exponent``, ``id_damping`` (N s/m),
    ``id_residual`` (N), ``id_trusted`` (bool) and ``delta_c`` (the reference
    penetration, m), in :attr:`ID_KEYS`; ``metrics["identification"]`` holds the
    final estimates and ``time_trusted`` (s).
    """

    LOG_KEYS = (
        "t", "q", "q_angles", "v", "tau", "q_d_angles", "v_d", "e", "edot",
        "p", "p_ref", "f", "f_hat", "f_d", "f_n", "f_hat_n", "f_d_n", "delta", "saturated",
    )  # fmt: skip

    ID_KEYS = (
        "id_stiffness", "id_surface_offset", "id_exponent", "id_damping", "id_residual",
        "id_trusted", "delta_c", "id_force",
    )  # fmt: skip

    def __init__(self, name, robot, plane, controller, estimator, log, config, window, extra):
        self.name = name
        self.robot = robot
        self.plane = plane
        self.controller = controller
        self.estimator = estimator
        self.config = config
        self.window = (float(window[0]), float(window[1]))
        self.extra_logs: dict[str, dict] = {}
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
            "substeps": extra["substeps"],
            "saturated_samples": int(np.count_nonzero(self.saturated)),
            **{k: v for k, v in extra.items() if k != "substeps"},  # (not popped: the caller's)
        }

    # ------------------------------------------------------------ export
    def to_dict(self) -> dict:
        """The metrics (JSON-ready)."""
        return json.loads(json.dumps(self.metrics, default=_json_default))

    def to_npz(self, path: str | os.PathLike) -> Path:
        """Write the log as a compressed ``.npz`` (one array per :attr:`LOG_KEYS`)."""
        path = Path(path)
        keys = self.LOG_KEYS + tuple(k for k in self.ID_KEYS if hasattr(self, k))
        np.savez_compressed(path, **{k: getattr(self, k) for k in keys})
        return path

    def plot(self) -> dict:
        """Paper-style figures (``matplotlib.figure.Figure`` objects, never shown)."""
        from .plotting import paper_figures

        return paper_figures(self)

    def animation_html(self, fps: float = 30.0) -> str:
        """Self-contained Meshcat HTML replay of the run."""
        from .recording import record_animation

        return record_animation(self, fps=fps)

    def save(
        self,
        out_dir: str | os.PathLike,
        *,
        figures: bool = True,
        animation: bool = True,
        formats: tuple[str, ...] = ("png",),
        fps: float = 30.0,
    ) -> dict:
        """Write ``metrics.json``, ``log.npz``, figures and ``animation.html`` to ``out_dir``.

        Everything is first written to a staging folder inside ``out_dir`` and
        then moved in as one set, ``metrics.json`` last: a failure while saving
        never leaves a ``metrics.json`` that does not belong to the other
        files, and files an earlier run wrote there that this one does not
        (``animation.html`` after ``animation=False``) are removed. Files this
        library did not write are kept. :attr:`metrics` is not modified
        (``metrics.json`` also holds ``animation_bytes``).
        Returns ``{"files": [...], "animation_bytes": int | None}``.
        """
        from .outputs import publish, staging
        from .plotting import save_figures

        out = Path(out_dir)
        info = {"files": [], "animation_bytes": None}
        metrics = self.to_dict()
        with staging(out) as stage:
            self.to_npz(stage / "log.npz")
            for log_name, arrays in self.extra_logs.items():
                np.savez_compressed(stage / f"{log_name}.npz", **arrays)
            if figures:
                figs = self.plot()
                save_figures(figs, stage, formats=formats)
            if animation:
                html = self.animation_html(fps=fps)
                (stage / "animation.html").write_text(html, encoding="utf-8")
                info["animation_bytes"] = len(html.encode("utf-8"))
                metrics["animation_bytes"] = info["animation_bytes"]
            (stage / "metrics.json").write_text(
                json.dumps(metrics, indent=2) + "\n", encoding="utf-8"
            )
            names = publish(stage, out, "metrics.json")
            info["files"] = [str(out / n) for n in names]
        return info

    def summary(self, warnings: bool = True) -> str:
        """One line of the run's figures, then one ``  warning: ...`` line per warning
        (``warnings=False``: the figures only)."""
        m = self.metrics
        return (
            f"{self.name} [{self.controller}/{self.estimator}] on {self.robot.name}: "
            f"peak force error {m['force_error_peak_pct']:.3g} %, "
            f"RMS {m['force_error_rms_pct']:.3g} %, "
            f"estimate RMS error {m['force_estimate_rms_error']:.3g} N, "
            f"position error peak {m['position_error_peak']:.3g} m "
            f"(window {m['window'][0]:g}-{m['window'][1]:g} s; "
            f"{m['wall_time_s']:.2f} s wall, {m['real_time_factor']:.1f}x real time)"
        ) + "".join(f"\n  warning: {w}" for w in (m.get("warnings", []) if warnings else []))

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


def _progress(total: int, enabled):
    if not enabled or (enabled != "always" and not sys.stderr.isatty()):
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return None
    # delay: a bar appears only for runs longer than about a second
    return tqdm(total=total, unit="step", delay=1.0, mininterval=0.25, leave=False)


@dataclass(frozen=True)
class StepPlan:
    """The plant step of a run: ``substeps`` per control period of ``h`` seconds each.

    ``h_max`` (s) is the largest stable step of the integrator on the stiffest
    contact the task reaches (stiffness ``k_probe``, N/m, at penetration
    ``d_probe``, m), for the effective mass ``m_eff`` (kg) at the start.
    """

    substeps: int
    h: float
    h_max: float
    m_eff: float
    d_probe: float
    k_probe: float


def plan_plant_step(robot, plane, contact, task, config, q0, *, plant=None) -> StepPlan:
    """Choose (``substeps = "auto"``) or check the plant step of a run; no simulation.

    Raises:
        UnstableStep: A fixed ``substeps`` gives a step the contact cannot
            integrate stably (the message gives the substeps that would).
    """
    plant = Plant(robot, plane, contact) if plant is None else plant
    dt = config.dt
    hints = task.hints(config.duration)
    m_eff = plant.effective_mass(np.asarray(q0, dtype=float))
    # The stiffest point the task is expected to reach: twice the deepest
    # reference penetration (margin for overshoot).
    d_probe = max(hints.delta_max * 2.0, 1e-6)
    h_max = contact.max_stable_step(m_eff, d_probe, config.integrator)
    if config.substeps == "auto":
        limit = 2.0 if config.integrator == "semi-implicit-euler" else 2.0 * math.sqrt(2.0)
        h_acc = 0.3 / limit * h_max  # omega h <= 0.3 for an undamped contact
        if getattr(plant, "friction", None) is not None:  # resolve the friction's decay
            h_acc = min(h_acc, 1.0 / max(plant.friction_rate(np.asarray(q0, dtype=float)), 1e-12))
        sub = max(1, math.ceil(dt / h_acc - 1e-9)) if math.isfinite(h_acc) else 1
    else:
        sub = int(config.substeps)
    h = dt / sub
    k_probe = contact.stiffness(d_probe)
    if config.check_step and h > h_max:
        need = math.ceil(dt / (0.9 * h_max))
        raise UnstableStep(
            f"plant step {h:.3g} s is too large for this contact (effective mass "
            f"{m_eff:.3g} kg, stiffness {k_probe:.3g} N/m): the largest "
            f"stable {config.integrator} step is {h_max:.3g} s; use substeps >= {need} "
            f"at control_rate {config.control_rate:g} Hz"
        )
    return StepPlan(sub, h, h_max, m_eff, d_probe, k_probe)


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
            :class:`Plant`); the controller never sees it.
        friction: Joint friction of the simulated arm (see :class:`Plant`); auto
            substeps also resolve its fastest decay (``h rate <= 1``).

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
    from .realdata.measurement import measurement_model

    meas = measurement_model(config.measurement)  # None: exact (or Gaussian) measurement
    if meas is not None:
        meas.start(nv, dt, rng)
    max_speed, max_perr = run.max_speed, config.max_position_error
    lim = robot.effort_limit
    lim_finite = bool(np.any(np.isfinite(lim)))
    lim_min = float(np.min(lim))
    phased, task = run.phased, controller.task
    P_ref = None if phased else controller.traj.p
    id_rec = run.id_rec
    L_dc = run.id_log["delta_c"] if id_rec is not None else None
    L_q, L_v, L_tau, L_qd, L_vd = log["q"], log["v"], log["tau"], log["q_d"], log["v_d"]
    L_e, L_ed, L_p, L_f, L_fh = log["e"], log["edot"], log["p"], log["f"], log["f_hat"]
    L_delta, L_sat = log["delta"], log["saturated"]
    j = 0  # next log row
    # A diverging loop overflows before the checks below catch it: no numpy warnings.
    old_err = np.seterr(over="ignore", invalid="ignore")
    # The Python loop is the reference end to end: its controller steps in Python too.
    restore = native_step.python_steps(controller)
    try:
        for k in range(n_steps + 1):
            t = k * dt
            f, delta, _, _ = plant.contact_force(q, v)
            p_k = plant.point
            if k % 10 == 0:
                pe = p_k - (task.p_ref if phased else P_ref[k])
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


def _run_native(run: _Run, config: SimulationConfig) -> None:
    """The same loop as :func:`_run_loop`, compiled (:class:`~ttcaf_pin.native.NativeLoop`):
    it writes the rows of ``run.log`` and raises the same :class:`SimulationDiverged`."""
    n, nv = run.n_steps, run.robot.nv
    noise = native.measurement_noise(config, n + 1, nv)
    old_err = np.seterr(over="ignore", invalid="ignore")
    try:
        run.native_loop.run(
            run.q, run.v, n, run.every, run.step.h, run.step.substeps, config.integrator,
            run.max_speed, config.max_position_error, noise, run.log,
        )  # fmt: skip
    finally:
        np.seterr(**old_err)


def _window_rms(ts, x, window) -> float:
    """RMS of the vector rows of ``x`` over ``window`` (None: the second half)."""
    t0, t1 = (ts[-1] / 2.0, ts[-1]) if window is None else window
    w = (ts >= t0) & (ts <= t1)
    return float(np.sqrt(np.mean(np.sum(x[w] ** 2, axis=1)))) if w.any() else float("nan")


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
        "force_tangential_estimate_rms_N": _window_rms(ts, fh_t - f_t, window),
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
    warnings.extend(_controller_warnings(controller))
    return result


def _controller_warnings(controller) -> list[str]:
    """The controller's own warnings (a watchdog's holds), if it has any."""
    fn = getattr(controller, "warnings", None)
    return list(fn()) if callable(fn) else []


#: A run whose peak force error (over the metrics window) exceeds this is reported (%).
WARN_PEAK_PCT = 5.0
#: ... and one whose RMS estimate error exceeds this share of the largest desired force (%).
WARN_ESTIMATE_PCT = 10.0


def _identified_force_used(result: Result, sel: np.ndarray) -> float | None:
    """RMS (N) of the identified law's force minus the plant's, over the window, when the
    controller feeds that law forward (``identification.feedforward = "model"``, trusted
    over most of the window); ``None`` otherwise (the estimate it uses is ``f_hat``)."""
    ident = result.metrics.get("identification") or {}
    idf = getattr(result, "id_force", None)
    if idf is None or ident.get("feedforward") != "model" or ident.get("law") == "loop":
        return None
    ok = sel & np.isfinite(idf)
    if not ok.any() or ok.sum() < 0.5 * sel.sum():
        return None
    return float(np.sqrt(np.mean((idf[ok] - result.f_n[ok]) ** 2)))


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
    est, what, judged = m["force_estimate_rms_error"], "the force estimate", result.estimator
    used = _identified_force_used(result, sel)
    if used is not None:  # the controller feeds forward the identified law, not f_hat
        est, what, judged = used, "the identified contact law's force (what the law uses)", ""
    if (
        judged not in ("none", "sensor")
        and fd_max > 0
        and (not math.isfinite(est) or est > WARN_ESTIMATE_PCT / 100.0 * fd_max)
    ):
        out.append(
            f"{what} is far from the plant's force: RMS error {est:.3g} N "
            f"({100.0 * est / fd_max:.3g} % of the largest desired force {fd_max:.3g} N)"
        )
    n_sat = m["saturated_samples"]
    if n_sat:
        out.append(
            f"the arm saturated: {n_sat} of {len(result.t)} samples hit a joint effort limit"
        )
    return out
