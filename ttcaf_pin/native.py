"""The compiled hot path (extension ``_ttcaf_pin_native``): ``simulate``'s closed loop in C++.

The extension computes, per control sample, what the Python reference computes
(:class:`~ttcaf_pin.controllers.Controller.step` for the built-in laws and
estimators, :class:`~ttcaf_pin.simulation.Plant` with its integrators and the
built-in contact models on the built-in surfaces, the effort clipping, the
divergence checks and the log rows); everything it needs is read here from the Python objects after
``controller.reset`` (gains, derived estimator parameters, the sampled
reference), so no tuning rule is duplicated in C++. Metrics and the
:class:`~ttcaf_pin.simulation.Result` stay in Python; the joint reference's
sample loop has its own compiled planner in the same extension
(:func:`~ttcaf_pin.reference.plan_joint_reference`, ``src/reference.cpp``).

It takes fewer Pinocchio passes for the same values (``docs/performance.md``):
``M`` and ``g`` read from the one ``computeCoriolisMatrix`` pass (its composite
inertias and world Jacobian columns) instead of ``crba`` and
``computeGeneralizedGravity``; the contact point's Jacobian from the same columns;
the world-convention ``aba``; and, when the plant is the controller's own model
and the measurement exact, the plant's first RK4 stage from the law's ``M`` and
``h`` (a Cholesky solve). The tests compare all of it with the Python reference,
per step, to 1e-12 relative.

Backends (``[simulation] backend``, :data:`BACKENDS`): ``"auto"`` runs the
compiled loop when :func:`supports` says the run is covered, else the Python
loop (``metrics.json`` records ``backend`` and ``backend_reason``);
``"native"`` requires it; ``"python"`` never uses it. What the compiled loop does
not cover runs on the Python path: user plug-in controllers, estimators or
contact models (any subclass), a surface other than the built-in plane, sphere,
cylinder and mesh (``Surface.native_spec``; any subclass), online identification,
an approach phase, the controller's joint friction model (the plant's is covered), the
``momentum-corrected`` estimator, the MuJoCo engine, a force profile other than
the sine and the piecewise-linear one (a callable), a
streaming joint reference, a controller wrapped in a
:class:`~ttcaf_pin.watchdog.Watchdog`.

A robot loop's ``Controller.step`` runs the same compiled law and estimator one
sample at a time (:mod:`ttcaf_pin.native_step`).

The extension is optional: an install without a C++ compiler, or the environment
variable ``TTCAF_PIN_NATIVE=0``, gives the Python path, and the first run that
would have used it prints one ``warning:`` line on stderr saying why.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .compiled import BACKENDS, ENV_VAR, available, unavailable_reason
from .compiled import load as _load
from .compiled import warn_once as _warn_once
from .contact import Friction, HuntCrossley, KelvinVoigt, Plane, Spring
from .controllers import (
    SPR,
    TTC,
    TTCA,
    TTCAF,
    Controller,
    ForceLoop,
    NoForce,
    SensorFeedforward,
    TTCAFFeedback,
)
from .estimators import FuzzyEstimator, MomentumObserver, NoEstimator, SensorEstimator
from .exceptions import ConfigurationError, SimulationDiverged
from .paths.force import PiecewiseLinearForce
from .plant_model import JointFriction
from .reference import ForceProfile, JointTrajectory, TaskReference

__all__ = [
    "BACKENDS",
    "ENV_VAR",
    "available",
    "unavailable_reason",
    "supports",
    "controller_supports",
    "choose_backend",
    "controller_config",
    "NativeLoop",
    "measurement_noise",
    "surface_spec",
]

_BUILTIN_CONTROLLERS = (TTCAF, TTCA, TTC, SPR, NoForce, SensorFeedforward, TTCAFFeedback)
_ESTIMATORS = {NoEstimator: 0, FuzzyEstimator: 1, MomentumObserver: 2, SensorEstimator: 3}
_CONTACTS = {Spring: 0, KelvinVoigt: 1, HuntCrossley: 2}
_LOOPS = {"spr": 0, "ttc": 1, "ttca": 2}


def controller_supports(controller: Any) -> str | None:
    """``None`` when the compiled law and estimator cover ``controller``, else what not."""
    if type(controller) not in _BUILTIN_CONTROLLERS:
        return f"controller {type(controller).__name__} is not a built-in law"
    if getattr(controller, "joint_friction", None) is not None:
        return "controller joint_friction"
    ident = getattr(controller, "identifier", None)
    if ident is not None and getattr(ident, "active", False):
        return "online contact identification"
    if type(controller.traj) is not JointTrajectory:
        return f"joint reference {type(controller.traj).__name__} (streaming)"
    task = controller.task
    if type(task) is not TaskReference:
        return f"task {type(task).__name__} (an approach phase)"
    if (
        type(task.force) not in (ForceProfile, PiecewiseLinearForce)
        or type(task.plane) is not Plane
    ):
        return "a custom force profile or surface"
    est = controller.estimator
    if type(est) not in _ESTIMATORS:
        return f"estimator {getattr(est, 'name', type(est).__name__)!r}"
    if getattr(est, "model_torque", None) is not None:
        return "an estimator with a model torque"
    if isinstance(est, FuzzyEstimator):
        systems = [est.system] + ([est.tangential_system] if est.tangential else [])
        if any(s is None or s.n_inputs != 2 or not s.full_2d_grid for s in systems):
            return "a fuzzy layout other than two inputs on a full grid"
    if isinstance(est, MomentumObserver) and not est.damping > 0.0:
        return "a momentum observer with damping 0"
    loop = controller.force_loop
    if loop is not None and (type(loop) is not ForceLoop or loop.kind not in _LOOPS):
        return f"force loop {type(loop).__name__}"
    return None


def supports(controller: Any, plant: Any, contact: Any, config: Any) -> str | None:
    """``None`` when the compiled loop covers this run, else what it does not cover."""
    from .simulation import Plant

    why = controller_supports(controller)
    if why is not None:
        return why
    if config.engine != "pinocchio" or type(plant) is not Plant:
        return f"engine {config.engine!r}"
    if getattr(config, "measurement", "exact") != "exact":
        return f"measurement = {config.measurement!r}"
    if surface_spec(plant.plane) is None:
        shape = getattr(plant.plane, "name", "") or type(plant.plane).__name__
        return f"surface {shape!r} (the compiled loop knows the built-in shapes only)"
    if plant.friction is not None and type(plant.friction) is not JointFriction:
        return f"plant joint friction {type(plant.friction).__name__}"
    if type(contact) not in _CONTACTS:
        return f"contact model {getattr(contact, 'name', type(contact).__name__)!r}"
    if contact.friction is not None and type(contact.friction) is not Friction:
        return "a custom friction law"
    if plant.contact is not contact:
        return "a plant whose contact is not the run's"
    return None


def choose_backend(
    requested: str, controller: Any, plant: Any, contact: Any, config: Any
) -> tuple[str, str | None]:
    """``(backend, reason)``: the backend a run uses and, when Python under ``auto``, why.

    Raises:
        ConfigurationError: ``requested`` is not one of :data:`BACKENDS`, or
            ``"native"`` on a run the compiled loop does not cover (names what).
    """
    if requested not in BACKENDS:
        raise ConfigurationError(
            f"unknown simulation backend {requested!r}; valid: {', '.join(BACKENDS)}"
        )
    if requested == "python":
        return "python", "backend = 'python'"
    if not available():
        if requested == "native":
            raise ConfigurationError(
                f'backend = "native" but {unavailable_reason()}; use backend = "auto" or "python"'
            )
        _warn_once()
        return "python", str(unavailable_reason())
    why = supports(controller, plant, contact, config)
    if why is not None:
        if requested == "native":
            raise ConfigurationError(
                f'backend = "native" does not support {why}; use backend = "auto" or "python"'
            )
        return "python", f"not covered by the compiled loop: {why}"
    return "native", None


def surface_spec(surface: Any) -> dict | None:
    """The compiled form of the plant's surface (``Surface.native_spec()``), or ``None``.

    Only the built-in shapes (:class:`~ttcaf_pin.contact.Plane`, ``Sphere``,
    ``Cylinder``, ``Mesh``; not subclasses, which may change the geometry) have one.
    """
    from .surfaces import Cylinder, Mesh, Sphere

    if type(surface) not in (Plane, Sphere, Cylinder, Mesh):
        return None
    return surface.native_spec()


def _diag(a: np.ndarray) -> bool:
    return bool(np.count_nonzero(a - np.diag(np.diag(a))) == 0)


class NativeLoop:
    """The compiled controller + plant of one run, built after ``controller.reset``.

    :meth:`step`, :meth:`contact_force` and :meth:`advance` expose single pieces
    (the equivalence tests compare them with the Python objects per step);
    :meth:`run` is the whole loop of :func:`~ttcaf_pin.simulation.simulate`.

    Args:
        controller: A built-in controller after :meth:`~Controller.reset`.
        plant: The run's :class:`~ttcaf_pin.simulation.Plant`.
        n_samples: Number of control samples of the run (for per-sample tables).
    """

    @staticmethod
    def controller_config(controller: Controller, n_samples: int | None) -> dict:
        """What the compiled law and estimator read from a built-in controller after ``reset``.

        ``n_samples``: the number of control samples of a ``simulate`` run (the force
        loop's reference penetration is tabulated per sample), or ``None`` for the
        per-step object (:mod:`ttcaf_pin.native_step`), which is given it per step.
        """
        robot, g, task, traj = controller.robot, controller.gains, controller.task, controller.traj
        est = controller.estimator
        loop = controller.force_loop
        dt = controller.dt
        cfg: dict[str, Any] = {
            "frame_id": int(robot.frame_id),
            "plain": bool(robot.all_plain),
            "K": np.asarray(g.K, dtype=float),
            "Lambda": np.asarray(g.Lambda, dtype=float),
            "lambda_diag": _diag(g.Lambda),
            "K_delta": np.asarray(g.K_delta, dtype=float),
            "K_delta_identity": bool(np.array_equal(g.K_delta, np.eye(3))),
            "W": float(g.W),
            "rho_max": float(g.rho_max),
            "rho_r_min": float(g.rho_r_min),
            "rho_gain_max": float(g.rho_gain_max),
            "rho_bound_force_error": bool(g.rho_bound_force_error),
            "feedforward": bool(controller.feedforward),
            "use_rho": bool(controller.rho_term and g.rho),
            "Q": traj.q,
            "V": traj.v,
            "A": traj.a,
            "P": traj.p,
            "dt": float(dt),
            "f_offset": float(task.force.offset),
            "f_amplitude": float(task.force.amplitude),
            "f_frequency": float(task.force.frequency),
            "normal": np.asarray(task.plane.normal, dtype=float),
            "limit": np.asarray(robot.effort_limit, dtype=float),
            "loop": -1 if loop is None else _LOOPS[loop.kind],
            "estimator": _ESTIMATORS[type(est)],
        }
        if type(task.force) is not ForceProfile:  # a tabulated profile: f_d and rate per sample
            ts = [k * dt for k in range(n_samples)]
            cfg["fd_values"] = np.array([task.force.value(t) for t in ts], dtype=float)
            cfg["fd_rates"] = np.array([task.force.rate(t) for t in ts], dtype=float)
        if getattr(task, "curved", False):  # the local normal of each sample (Controller.step)
            cfg["normals"] = np.array([task.normal(k * dt) for k in range(n_samples)], dtype=float)
        if loop is not None:
            # per sample of a simulate run; None: the caller gives task.penetration(t) per step
            pen = (
                np.zeros((0, 2))
                if n_samples is None
                else np.array([task.penetration(k * dt)[:2] for k in range(n_samples)])
            )
            cfg.update(
                c0=loop.c0,
                k_f=loop.k_f,
                gamma=loop.gamma,
                c_hat=loop.c_hat,
                c_min=loop.c_min,
                loop_delta_c=loop.delta_c,
                loop_u=loop.u,
                d_nom=np.ascontiguousarray(pen[:, 0]),
                dd_nom=np.ascontiguousarray(pen[:, 1]),
            )
        if isinstance(est, FuzzyEstimator):
            pl = est.plane
            d_in, r_in = est.system.inputs
            cfg.update(
                est_plane_d=float(pl.point @ pl.normal),
                est_normal=np.asarray(pl.normal, dtype=float),
                fz_c0=[float(c) for c in d_in.centers],
                fz_w0=[1.0 / float(s) for s in d_in.sigmas],
                fz_c1=[float(c) for c in r_in.centers],
                fz_w1=[1.0 / float(s) for s in r_in.sigmas],
                phi=np.ascontiguousarray(est.phi),
                fz_B=np.asarray(est.B, dtype=float),
                fz_step=est.dt * float(est.tuned()["gain"]),
                fz_gate=bool(est.contact_gate),
                fz_bounded=est.projection is not None,
            )
            if est.tangential:
                vt_in = est.tangential_system.inputs[1]
                cfg.update(
                    fz_c2=[float(c) for c in vt_in.centers],
                    fz_w2=[1.0 / float(s) for s in vt_in.sigmas],
                )
            if est.projection is not None:
                lo, hi = est.projection
                big = max(abs(lo), abs(hi))
                m = est.phi.shape[0]
                cfg.update(
                    fz_lo=np.array([lo] + [-big] * (m - 1), dtype=float),
                    fz_hi=np.array([hi] + [big] * (m - 1), dtype=float),
                )
        elif isinstance(est, MomentumObserver):
            cfg.update(mo_gain=float(est.gain), mo_damping=float(est.damping))
        elif isinstance(est, SensorEstimator):
            a = 0.0 if est.cutoff_hz is None else math.exp(-2.0 * math.pi * est.cutoff_hz * est.dt)
            cfg.update(se_bias=np.asarray(est.bias, dtype=float), se_a=a)
            if est.noise_std > 0.0:  # the estimator's own stream, re-seeded at reset
                rng = np.random.default_rng(est.seed)
                cfg["se_noise"] = rng.normal(0.0, est.noise_std, (n_samples, 3))
        return cfg

    def __init__(self, controller: Controller, plant: Any, n_samples: int):
        mod = _load()
        if mod is None:
            raise ConfigurationError(f"compiled hot path unavailable: {unavailable_reason()}")
        self.controller, self.plant = controller, plant
        self._sim = mod.Sim()
        self._sim.init(controller.robot.model, self.controller_config(controller, n_samples))
        robot = controller.robot
        contact = plant.contact
        fr = contact.friction
        pl = plant.plane
        self._sim.init_plant(
            plant.model,
            {
                "frame_id": int(plant.fid),
                "plain": bool(robot.all_plain),
                "kind": _CONTACTS[type(contact)],
                "k": float(contact.k),
                "b": float(getattr(contact, "b", 0.0)),
                "c15": 1.5 * float(getattr(contact, "c", 0.0)),
                "exponent": float(getattr(contact, "n", 1.0)),
                "friction": fr is not None,
                "mu": 0.0 if fr is None else fr.mu,
                "viscous": 0.0 if fr is None else fr.viscous,
                "inv_eps": 0.0 if fr is None else 1.0 / fr.v_eps,
                "surface": surface_spec(pl),
                **self._joint_friction(plant.friction),
                # the plant simulates the controller's own model: the first RK4 stage
                # of a sample (same state, exact measurement) reuses the law's M and h
                "share_terms": plant.model is robot.model and int(plant.fid) == robot.frame_id,
            },
        )

    @staticmethod
    def _joint_friction(fr) -> dict:
        if fr is None:
            return {"joint_friction": False}
        return {
            "joint_friction": True,
            "jf_viscous": np.asarray(fr.viscous, dtype=float),
            "jf_coulomb": np.asarray(fr.coulomb, dtype=float),
            "jf_inv_eps": 1.0 / fr.v_eps,
        }

    # ------------------------------------------------------------ pieces
    def step(self, k: int, q, v, f_measured) -> np.ndarray:
        """The controller's torque at sample ``k`` (time ``k dt``): a new array."""
        t = k * self.controller.dt
        return self._sim.step(t, k, np.asarray(q, float), np.asarray(v, float), f_measured)

    def outputs(self) -> dict:
        """The controller's per-sample outputs and carried state after the last step."""
        return self._sim.state()

    def terms(self, q, v) -> tuple[np.ndarray, ...]:
        """The controller's ``(M, h, Mdot, J, p, pdot)`` at ``(q, v)`` (fresh arrays)."""
        return self._sim.terms(np.asarray(q, float), np.asarray(v, float))

    def contact_force(self, q, v) -> tuple[np.ndarray, float, np.ndarray]:
        """The plant's ``(f, delta, p)`` at ``(q, v)``."""
        return self._sim.contact_force(np.asarray(q, float), np.asarray(v, float))

    def surface_local(self, p) -> tuple[float, np.ndarray]:
        """The compiled plant surface's ``(delta, n)`` at ``p`` (as ``Surface.local``)."""
        return self._sim.surface_local(np.asarray(p, float))

    def advance(self, q, v, tau, h: float, n: int, integrator: str):
        """``n`` plant steps of ``h`` seconds under ``tau``; returns ``(q, v)``."""
        return self._sim.advance(
            np.asarray(q, float), np.asarray(v, float), np.asarray(tau, float), h, n,
            integrator == "rk4",
        )  # fmt: skip

    # --------------------------------------------------------------- run
    def run(self, q, v, n_steps, every, h, sub, integrator, max_speed, max_perr, noise, log):
        """The loop of :func:`~ttcaf_pin.simulation.simulate`, writing ``log`` in place.

        ``noise``: ``None`` or the measurement noise drawn upfront, one row per
        sample, ``(q noise (nv), v noise (nv))``.

        Raises:
            SimulationDiverged: As the Python loop, with the same messages.
        """
        status, t, value, _rows = self._sim.run(
            np.asarray(q, float), np.asarray(v, float), int(n_steps), int(every), float(h),
            int(sub), integrator == "rk4", float(max_speed), float(max_perr), noise, log,
        )  # fmt: skip
        self._write_back()
        if status == 1:
            raise SimulationDiverged(
                t, f"the contact point is {value:.3g} m from its reference (limit {max_perr:g} m)"
            )
        if status == 2:
            raise SimulationDiverged(t, "the state became non-finite")
        if status == 4:  # a sample outside the joint reference, as the Python path
            self.controller._past_end(t, int(value))
        if status == 3:
            raise SimulationDiverged(
                t, f"joint speed {value:.3g} rad/s exceeds {max_speed:g} rad/s"
            )

    def _write_back(self) -> None:
        """Leave the Python objects as the Python loop would (last sample's outputs)."""
        s, c = self._sim.state(), self.controller
        c.tau_prev, c.tau = s["tau_prev"], s["tau_prev"].copy()
        c.e, c.edot, c.r, c.q_d, c.v_d = s["e"], s["edot"], s["r"], s["q_d"], s["v_d"]
        c.saturated, c.delta_c = bool(s["saturated"]), float(s["delta_c"])
        est = c.estimator
        est.f_hat[:] = s["f_hat"]
        c.f_hat = est.f_hat
        if c.force_loop is not None:
            fl = c.force_loop
            fl.delta_c, fl.u, fl.c_hat = s["loop_delta_c"], s["loop_u"], s["c_hat"]
        if "phi" in s:
            est.phi[...] = s["phi"]
        if "residual" in s:
            est.residual[:] = s["residual"]


#: :meth:`NativeLoop.controller_config`, for the per-step object.
controller_config = NativeLoop.controller_config


def measurement_noise(config, n_samples: int, nv: int) -> np.ndarray | None:
    """The simulation's measurement noise drawn upfront (the Python loop's stream).

    Row ``k``: ``(q noise (nv), v noise (nv))`` of sample ``k``, as the Python loop
    draws them (``rng.normal(0, q_noise, nv)`` then ``rng.normal(0, v_noise, nv)``).
    """
    if not (config.q_noise > 0 or config.v_noise > 0):
        return None
    z = np.random.default_rng(config.seed).standard_normal((n_samples, 2 * nv))
    z[:, :nv] *= config.q_noise
    z[:, nv:] *= config.v_noise
    return z
