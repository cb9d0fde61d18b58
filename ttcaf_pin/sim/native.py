"""The compiled hot path (extension ``_ttcaf_pin_native``): ``simulate``'s closed loop in C++.

The extension computes, per control sample, what the Python reference computes
(:meth:`Controller.step <ttcaf_pin.control.law.Controller.step>` for the built-in laws and
estimators, :class:`~ttcaf_pin.simulation.Plant` with its integrators and the
built-in contact models on the built-in surfaces, the effort clipping, the
divergence checks and the log rows). What the law needs it gets from the controller's
public exports after ``controller.reset`` (:class:`~ttcaf_pin.protocol.BaseController`:
``native_support()``, ``native_spec(n_samples)``, ``native_write_back(state)``,
``reference_ended(t, k)``), what the plant needs from the plant, its contact model and its
surface here; so no tuning rule is duplicated in C++, and this module knows no controller
or estimator class. Metrics and the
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
not cover runs on the Python path: user plug-in controllers and estimators (a subclass
of a built-in one that overrides its math: ``Controller.step``, a term's or the
estimator's ``update``; one that changes only a rule or a parameter stays covered),
contact models (any subclass), a surface other than the built-in plane, sphere,
cylinder and mesh (``Surface.native_spec``; any subclass), a moving surface other than
the plane (``[surface.motion]``: the compiled plant moves the built-in plane along its
sine as :class:`~ttcaf_pin.sim.moving_plant.MovingPlant` does, at every integration
stage's time, with its clock), a plug-in identifier (the built-in fits ``linear``,
``hunt-crossley``, ``auto``, the surface tracker ``track`` with its normal estimator,
``src/tracking.hpp``, and the identified law are compiled), an approach phase of one's
own (a subclass, a belief other than the built-in laws; the built-in
``ApproachReference.native_spec`` is compiled with an outer force loop, online
identification, any built-in force profile, a curved surface and the re-anchoring on an
unknown surface), a user engine, a MuJoCo plant that needs Python per sample
(``MujocoPlant.native_support``: a contact law other than the built-in ones; the built-in
MuJoCo engine is stepped by the compiled loop otherwise, ``src/mujoco_plant.hpp``, when
the extension has MuJoCo's headers of the installed version: all three
``mujoco_contact`` modes) (on the Python loop, under ``"auto"``, the controller steps
compiled when the robot loop's step covers it, :func:`python_loop_reason`), a force
profile other than the sine and the piecewise-linear one (a callable), a streaming joint
reference longer than ``STREAM_TABLE_BYTES`` (a shorter one is tabulated, with an approach
phase and identification too), a :class:`~ttcaf_pin.control.watchdog.Watchdog` of one's
own (a subclass; the built-in one around a covered law is compiled with its holds).

After an approach the tracking plan runs on its own clock (``t - t_track``), which the run
decides: the compiled loop stops at the sample the approach hands over to tracking (its
status 7), Python tabulates from that sample what its own path reads there (the force
profile, the force loop's penetration, the identified law's tables, a curved surface's
local normal:
:func:`~ttcaf_pin.control.native_spec.tracking_spec`), and the loop resumes with them;
the law's start (the ramp's end, moved by the re-anchoring's shift) is computed in C++.

A robot loop's ``Controller.step`` runs the same compiled law and estimator one
sample at a time (:mod:`ttcaf_pin.control.native_step`).

The extension is optional: an install without a C++ compiler, or the environment
variable ``TTCAF_PIN_NATIVE=0``, gives the Python path, and the first run that
would have used it prints one ``warning:`` line on stderr saying why.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..compiled import BACKENDS, ENV_VAR, available, unavailable_reason
from ..compiled import load as _load
from ..compiled import warn_once as _warn_once
from ..contact import Friction, HuntCrossley, KelvinVoigt, Plane, Spring
from ..exceptions import ConfigurationError, SimulationDiverged
from .plant_model import JointFriction

__all__ = [
    "BACKENDS",
    "ENV_VAR",
    "available",
    "unavailable_reason",
    "supports",
    "controller_supports",
    "choose_backend",
    "python_loop_reason",
    "controller_config",
    "NativeLoop",
    "measurement_noise",
    "surface_spec",
    "plant_support",
    "plant_spec",
]

_CONTACTS = {Spring: 0, KelvinVoigt: 1, HuntCrossley: 2}


def controller_supports(controller: Any, per_step: bool = False) -> str | None:
    """``None`` when the compiled law and estimator cover ``controller``, else what not.

    Asks the controller (``native_support``, a :class:`~ttcaf_pin.protocol.BaseController`
    method; looked up on its class, so a wrapper that forwards attributes is not covered).
    """
    support = getattr(type(controller), "native_support", None)
    if support is None:
        return f"controller {type(controller).__name__} is not a built-in law"
    return support(controller, per_step=per_step)


def controller_config(controller: Any, n_samples: int | None) -> dict:
    """What the compiled law and estimator read from a controller after ``reset``:
    ``controller.native_spec(n_samples)`` (``n_samples``: the samples of a ``simulate``
    run, ``None`` for the robot loop's per-step object)."""
    return controller.native_spec(n_samples)


def supports(controller: Any, plant: Any, contact: Any, config: Any) -> str | None:
    """``None`` when the compiled loop covers this run, else what it does not cover."""
    why = controller_supports(controller)
    if why is not None:
        return why
    why = _engine_support(config.engine, plant)
    if why is not None:
        return why
    if plant.contact is not contact:
        return "a plant whose contact is not the run's"
    return plant_support(plant)


def plant_support(plant: Any) -> str | None:
    """``None`` when the compiled plant covers ``plant`` (a
    :class:`~ttcaf_pin.sim.plant.Plant`, a
    :class:`~ttcaf_pin.sim.moving_plant.MovingPlant` over the built-in plane, or MuJoCo's
    plant: its surface, contact law and joint friction the built-in ones), else what not."""
    from ..surfaces.motion import MovingSurface

    surface = plant.plane
    if hasattr(plant, "set_clock"):  # a MovingPlant: the built-in plane along its sine only
        if type(surface) is not MovingSurface or type(surface.base) is not Plane:
            return "a moving surface other than the plane (the compiled loop moves a plane only)"
        surface = surface.base
    if surface_spec(surface) is None:
        shape = getattr(surface, "name", "") or type(surface).__name__
        return f"surface {shape!r} (the compiled loop knows the built-in shapes only)"
    friction = getattr(plant, "friction", None)  # (MuJoCo's plant has none)
    if friction is not None and type(friction) is not JointFriction:
        return f"plant joint friction {type(friction).__name__}"
    contact = plant.contact
    if type(contact) not in _CONTACTS:
        return f"contact model {getattr(contact, 'name', type(contact).__name__)!r}"
    if contact.friction is not None and type(contact.friction) is not Friction:
        return "a custom friction law"
    return None


def plant_spec(plant: Any, robot: Any) -> dict:
    """What the compiled plant reads from a covered ``plant`` (:func:`plant_support`): the
    contact point, the contact law (N/m, N s/m), the surface (a moving plane's sine and
    clock: ``motion``), the joint friction, and
    whether its first RK4 stage may reuse the controller's terms (``robot`` is the
    controller's :class:`~ttcaf_pin.robot.Robot`: the same model and frame)."""
    contact = plant.contact
    fr = contact.friction
    pl, motion = plant.plane, {}
    if hasattr(plant, "set_clock"):  # a MovingPlant: the plane's sine (rad/s), its clock (s)
        a, w = np.asarray(pl.amplitude, dtype=float), float(pl.angular_frequency)
        motion = {"motion": {"amplitude": a, "w": w, "t": float(plant.time)}}
        pl = pl.base
    return {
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
        **motion,
        **_joint_friction(getattr(plant, "friction", None)),
        # the plant simulates the controller's own model: the first RK4 stage
        # of a sample (same state, exact measurement) reuses the law's M and h
        "share_terms": plant.model is robot.model and int(plant.fid) == robot.frame_id,
    }


def _joint_friction(fr: Any) -> dict:
    """The compiled plant's joint friction entries (viscous N m s/rad, Coulomb N m)."""
    if fr is None:
        return {"joint_friction": False}
    return {
        "joint_friction": True,
        "jf_viscous": np.asarray(fr.viscous, dtype=float),
        "jf_coulomb": np.asarray(fr.coulomb, dtype=float),
        "jf_inv_eps": 1.0 / fr.v_eps,
    }


def _builtin(engine: Any, cls: type) -> bool:
    """Whether ``engine`` names the built-in engine ``cls`` (not a user engine, not one
    registered under its name with ``replace=True``)."""
    from .engine import ENGINES

    try:
        return ENGINES[engine] is cls
    except Exception:  # noqa: BLE001 - an unknown name or import path: not the built-in
        return False


def _engine_support(engine: Any, plant: Any) -> str | None:
    """``None`` when the compiled loop steps this run's plant: the own
    :class:`~ttcaf_pin.sim.plant.Plant`, or MuJoCo's (``MujocoPlant.native_support``)
    when the extension was built with MuJoCo's headers of the version installed."""
    from .engine import MujocoEngine, PinocchioEngine
    from .moving_plant import MovingPlant
    from .plant import Plant

    if _builtin(engine, PinocchioEngine) and type(plant) in (Plant, MovingPlant):
        return None
    from .mujoco_plant import MujocoPlant

    if not (_builtin(engine, MujocoEngine) and type(plant) is MujocoPlant):
        return f"engine {engine!r}"
    header = getattr(_load(), "MUJOCO_HEADER_VERSION", None)
    if header is None:
        return 'engine "mujoco" (the extension was built without MuJoCo\'s headers)'
    version = _mujoco_version()
    if version != header:
        return f'engine "mujoco" (MuJoCo {version}; the extension was built for {header})'
    why = plant.native_support()
    if why is None and plant.native_spec()["library"] is None:
        why = 'engine "mujoco" (its library file was not found)'
    return why


def _mujoco_version() -> int:
    import mujoco

    return int(mujoco.mj_version())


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


def python_loop_reason(reason: str | None, controller: Any) -> str:
    """``backend_reason`` of a run on the Python loop under ``backend = "auto"``: why the
    loop is Python (``reason``, from :func:`choose_backend`) and where its controller
    steps: compiled (its ``compiled_step``, :mod:`ttcaf_pin.control.native_step`, when
    that covers it after ``reset``) or in Python (its ``step_backend_reason``).

    The plant, the measurement and the loop itself stay in Python either way. Without
    the extension (``reason`` says why) ``reason`` alone.
    """
    if not available():
        return str(reason)
    head = reason or "the Python loop"
    if getattr(controller, "compiled_step", None) is not None:
        return f"{head}; the controller steps compiled (Controller.step), the plant in Python"
    why = getattr(controller, "step_backend_reason", None)
    if why is None:
        why = f"controller {type(controller).__name__} is not a built-in law"
    return f"{head}; the controller steps in Python too ({why})"


def surface_spec(surface: Any) -> dict | None:
    """The compiled form of the plant's surface (``Surface.native_spec()``), or ``None``.

    Only the built-in shapes (:class:`~ttcaf_pin.contact.Plane`, ``Sphere``,
    ``Cylinder``, ``Mesh``; not subclasses, which may change the geometry) have one.
    """
    from ..surfaces import Cylinder, Mesh, Sphere

    if type(surface) not in (Plane, Sphere, Cylinder, Mesh):
        return None
    return surface.native_spec()


class NativeLoop:
    """The compiled controller + plant of one run, built after ``controller.reset``.

    :meth:`step`, :meth:`contact_force` and :meth:`advance` expose single pieces
    (the equivalence tests compare them with the Python objects per step);
    :meth:`run` is the whole loop of :func:`~ttcaf_pin.simulation.simulate`.

    Args:
        controller: A covered controller after its ``reset`` (:func:`controller_supports`).
        plant: The run's :class:`~ttcaf_pin.simulation.Plant`, or its ``MujocoPlant``
            (stepped by MuJoCo from C++: ``MujocoPlant.native_spec``).
        n_samples: Number of control samples of the run (for per-sample tables).
    """

    controller_config = staticmethod(controller_config)

    def __init__(self, controller: Any, plant: Any, n_samples: int):
        mod = _load()
        if mod is None:
            raise ConfigurationError(f"compiled hot path unavailable: {unavailable_reason()}")
        self.controller, self.plant = controller, plant
        self._n_samples = int(n_samples)
        self._sim = mod.Sim()
        self._sim.init(controller.robot.model, controller.native_spec(n_samples))
        self._sim.init_plant(plant.model, plant_spec(plant, controller.robot))
        if getattr(plant, "engine", None) == "mujoco":  # MuJoCo steps the plant
            self._sim.init_mujoco(plant.native_spec())

    # ------------------------------------------------------------ pieces
    def step(self, k: int, q, v, f_measured) -> np.ndarray:
        """The controller's torque at sample ``k`` (time ``k dt``): a new array."""
        t = k * self.controller.dt
        self._tracking_due(t)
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

    def plant_time(self) -> float:
        """The compiled plant's clock (s; a moving surface's, 0 on a still one)."""
        return float(self._sim.plant_time())

    def measure(
        self, spec: dict | None, k: int, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The realistic measurement's ``(q, v)`` of sample ``k`` from the true ``(q, v)``
        (:meth:`~ttcaf_pin.realdata.measurement.MeasurementModel.measure`); ``spec``
        (its ``native_spec``) starts the model, ``None`` continues it."""
        if spec is not None:
            self._sim.init_measurement(spec)
        return self._sim.measure(int(k), np.asarray(q, float), np.asarray(v, float))

    def advance(self, q, v, tau, h: float, n: int, integrator: str):
        """``n`` plant steps of ``h`` seconds under ``tau``; returns ``(q, v)``."""
        return self._sim.advance(
            np.asarray(q, float), np.asarray(v, float), np.asarray(tau, float), h, n,
            integrator == "rk4",
        )  # fmt: skip

    # --------------------------------------------------------------- run
    def run(
        self, q, v, n_steps, every, h, sub, integrator, max_speed, max_perr, noise, log,
        id_log=None, measurement: dict | None = None,
    ):  # fmt: skip
        """The loop of :func:`~ttcaf_pin.simulation.simulate`, writing ``log`` in place.

        ``noise``: ``None`` or the measurement noise drawn upfront, one row per
        sample, ``(q noise (nv), v noise (nv))``. ``id_log``: the identifier's recorder
        arrays (``ContactIdentifier.recorder`` and ``delta_c``), filled in place too.
        ``measurement``: ``None`` or the realistic measurement model's compiled form
        (:meth:`~ttcaf_pin.realdata.measurement.MeasurementModel.native_spec`).

        An estimator with a probe (``native_probe_end``, the
        :class:`~ttcaf_pin.realdata.probe.ProbedMomentum`) has its probe recorded by the
        compiled loop, which stops after the probe's last sample; the estimator chooses
        its gain from it in Python and the loop resumes with that gain. An approach phase
        whose tracking needs tables on its own clock (``t - t_track``) stops the loop at
        the sample it hands over, which resumes with them
        (``controller.native_tracking_spec``).

        Raises:
            SimulationDiverged: As the Python loop, with the same messages.
        """
        if measurement is not None:
            self._sim.init_measurement(measurement)
        est = getattr(self.controller, "estimator", None)
        probe_end = getattr(est, "native_probe_end", None)
        args = (
            int(n_steps), int(every), float(h), int(sub), integrator == "rk4", float(max_speed),
            float(max_perr), noise, log, id_log,
        )  # fmt: skip
        q, v = np.asarray(q, float), np.asarray(v, float)
        k0 = j0 = 0
        while True:
            status, t, value, j0, q, v = self._sim.run(q, v, *args, k0, j0)
            if probe_end is not None:  # (also at a stop right after the probe's sample)
                t_p, q_p, v_p = self._sim.probe()
                if len(t_p) == est.probe_samples and not est.probe_ended:
                    gain = probe_end(t_p, q_p, v_p)  # the estimator's choice, in Python
                    if gain is not None:  # (the task's confirmation follows it: on_switch)
                        confirm = getattr(self.controller.task, "confirm_samples", 0)
                        self._sim.observer_gain(float(gain), int(confirm))
            if status == 7:  # an approach hands over to tracking: its tables
                self._tracking_due(t)
            elif status != 6:
                break
            k0 = int(value)
        self._write_back()
        if status == 1:
            raise SimulationDiverged(
                t, f"the contact point is {value:.3g} m from its reference (limit {max_perr:g} m)"
            )
        if status == 2:
            raise SimulationDiverged(t, "the state became non-finite")
        if status == 4:  # a sample outside the joint reference, as the Python path
            self.controller.reference_ended(t, int(value))
        if status == 5:  # a Watchdog's timeout: more held samples in a row than it allows
            raise self.controller.timeout_error(int(value))
        if status == 3:
            raise SimulationDiverged(
                t, f"joint speed {value:.3g} rad/s exceeds {max_speed:g} rad/s"
            )

    def _tracking_due(self, t: float) -> None:
        """Give the compiled loop the tables of the tracking clock when an approach hands
        over to tracking at ``t`` (s) (``controller.native_tracking_spec``)."""
        if self._sim.tracking_due(t):
            spec = self.controller.native_tracking_spec(self._sim.state(), self._n_samples)
            self._sim.set_tracking(spec)

    def _write_back(self) -> None:
        """Leave the Python objects as the Python loop would (last sample's outputs; a
        moving surface's plant at the clock the loop ended at)."""
        self.controller.native_write_back(self._sim.state())
        if hasattr(self.plant, "set_clock"):
            self.plant.set_clock(self.plant_time())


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
