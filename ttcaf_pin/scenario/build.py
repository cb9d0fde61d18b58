"""Building a scenario: the robot, surface, contact law, reference and controller of a run.

:func:`build` turns a validated scenario into the objects of one run, a
:class:`Built` (typed fields; ``built["robot"]`` works too, as for the dict it
replaces). The memory of the run is estimated before its reference is planned.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..contact import ContactModel, Plane
from ..control.gains import Gains
from ..control.presets import CONTROLLERS, default_estimator_of, make_controller
from ..estimation.base import make_estimator
from ..estimation.identification import make_identifier
from ..exceptions import (
    ConfigurationError,
    ResourceLimit,
    ScenarioError,
    TTCAFError,
    UnknownName,
    UnreachablePath,
)
from ..paths.keys import force_from_table, path_from_table
from ..realdata.probe import hold_seconds, probed_estimator, probes
from ..registry import init_params
from ..robot import Robot, load_robot
from ..sim.check_saturation import reference_torque_need
from ..sim.config import SimulationConfig
from ..sim.engine import moving_surface_refusal
from ..sim.plant_model import PlantError
from ..surfaces.keys import KeyedError, surface_from_table
from ..task import reach_hints
from ..task.approach import ApproachReference
from ..task.build import surface_task
from ..task.ik import start_configuration, target_rotation
from ..task.streaming import AUTO_PLANNED_SAMPLES, joint_reference
from . import preflight
from .schema import IDENTIFIED_CONTROLLERS
from .validate import (
    belief_model,
    contact_model,
    controller_params,
    engine_class,
    engine_kwargs,
    identification_settings,
    plant_error,
    scenario_error,
    unknown_surface,
)

__all__ = [
    "Built",
    "build",
    "resolve_path",
    "reference_mode",
    "build_controller",
    "law_kwargs",
    "start_state",
    "approach_reference",
    "scenario_gains",
    "moving_surface",
    "belief_plane",
]


@dataclass(eq=False)
class Built:
    """The objects of one run of a scenario (:func:`build`).

    Dict-style access works as well: ``built["robot"]``, ``built.get("friction")``,
    ``built["controller"] = ...`` (the field names are the keys).
    """

    robot: Robot
    #: The truth the plant sees: a Plane, any Surface, or a moving surface.
    plane: Any
    contact: ContactModel  # the true contact law
    belief: ContactModel  # the law the controller is told
    #: What the controller follows: the task reference, or its approach phase.
    task: Any
    #: The joint reference, planned or streaming.
    trajectory: Any
    controller: Any
    config: SimulationConfig
    q0: np.ndarray  # initial joint configuration [rad or m]
    plant_error: PlantError | None = None  # how the simulated arm differs from the URDF
    plant_model: Any = None  # the simulated arm's model (None: the URDF's)
    friction: Any = None  # the simulated arm's joint friction (None: none)

    def _names(self) -> list[str]:
        return [f.name for f in dataclasses.fields(self)]

    def __getitem__(self, key: str):
        if key not in self._names():
            raise KeyError(key)
        return getattr(self, key)

    def __setitem__(self, key: str, value) -> None:
        if key not in self._names():
            raise KeyError(key)
        setattr(self, key, value)

    def __contains__(self, key) -> bool:
        return key in self._names()

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __len__(self) -> int:
        return len(self._names())

    def keys(self) -> list[str]:
        """The field names (as a dict's keys)."""
        return self._names()

    def values(self) -> list:
        """The objects, in field order."""
        return [getattr(self, k) for k in self._names()]

    def items(self) -> list[tuple[str, Any]]:
        """``(name, object)`` pairs, in field order."""
        return [(k, getattr(self, k)) for k in self._names()]

    def get(self, key: str, default=None):
        """The object named ``key``, else ``default``."""
        return getattr(self, key) if key in self._names() else default


def build(sc, *, progress: bool = False, on_note=None) -> Built:
    """Build every object the run needs (a :class:`Built`: ``robot``, ``plane``,
    ``contact``, ``belief``, ``task``, ``trajectory``, ``controller``, ``config``,
    ``q0``, ``plant_error``, ``plant_model``, ``friction``).

    Before the reference is planned, the memory of the run is estimated
    and a run above the limit is refused (:class:`ResourceLimit`, naming
    the limit and how to get under it). ``on_note(message)`` receives a
    rough time estimate when the run looks long (over a minute);
    ``progress`` shows a bar while planning (on a terminal).
    """
    r = sc.robot
    try:
        robot = load_robot(
            r["model"] if "model" in r else resolve_path(sc, r["urdf"]),
            r.get("frame"),
            package_dirs=[resolve_path(sc, p) for p in r.get("package_dirs", [])],
            locked_joints=r.get("locked_joints"),
            gravity=r.get("gravity"),
            tool_axis=sc.task.get("tool_axis"),
        )
    except TTCAFError as exc:
        key = (
            "robot.frame"
            if "frame" in str(exc).split(" ")[:2]
            else ("robot.model" if "model" in r else "robot.urdf")
        )
        if isinstance(exc, UnknownName) and exc.kind == "joint":
            key = "robot.locked_joints"
        raise scenario_error(sc, str(exc), key, exc) from None
    if "tool_offset" in r:
        from ..hardware.tool import with_tool_offset

        robot = with_tool_offset(robot, r["tool_offset"])
    if "armature" in r:
        arm = np.asarray(r["armature"], dtype=float)
        if arm.size not in (1, robot.nv) or np.any(arm < 0):
            raise scenario_error(
                sc,
                f"armature: one value or {robot.nv} (one per degree of freedom),"
                f" all >= 0, got {r['armature']}",
                "robot.armature",
            )
        robot.model.armature[:] = arm
    t = sc.task
    try:
        path = path_from_table(t)
        static = {k: v for k, v in sc.surface.items() if k != "motion"}
        surface = surface_from_table(static, functools.partial(resolve_path, sc))
        surface = surface.with_nominal(path.position(0.0))
        force = force_from_table(t["force"])
    except KeyedError as exc:
        raise scenario_error(sc, str(exc), exc.key) from None
    engine = engine_class(sc)()  # (a ScenarioError of its own on an unknown engine)
    try:  # the engine's own refusals (MuJoCo: a surface it has no geom for), before planning
        engine.check_surface(surface)
    except ConfigurationError as exc:
        key = "surface.file" if "file" in sc.surface else "surface.shape"
        raise scenario_error(sc, str(exc), key) from None
    # the truth the plant sees (a Plane, or any Surface; moving with [surface.motion],
    # which the controller is not told: the task is built on the surface at rest)
    plane = surface if "motion" not in sc.surface else moving_surface(sc, surface, robot)
    contact = contact_model(sc)
    belief = belief_model(sc, contact)
    task = surface_task(sc, surface, path, force, belief, robot)
    s = sc.simulation
    try:
        config = SimulationConfig(
            duration=sc.duration,
            control_rate=s.get("control_rate", 1000.0),
            integrator=s.get("integrator", "rk4"),
            substeps=s.get("substeps", "auto"),
            q_noise=s.get("q_noise", 0.0),
            v_noise=s.get("v_noise", 0.0),
            measurement=s.get("measurement", "exact"),
            seed=s.get("seed", 0),
            max_speed=s.get("max_speed"),
            max_position_error=s.get("max_position_error", 0.5),
            log_every=s.get("log_every", 1),
            backend=s.get("backend", "auto"),
            **engine_kwargs(sc),
        )
    except ConfigurationError as exc:
        raise scenario_error(sc, str(exc), "simulation") from None
    est = preflight.estimate_run(
        sc.duration, config.control_rate, robot.nq, robot.nv, config.log_every
    )
    ref_mode = reference_mode(sc, est.samples)
    if ref_mode == "streaming":  # a few samples in memory, whatever the duration
        est = dataclasses.replace(est, reference_bytes=0.0)
    try:
        preflight.check_memory(est, robot.nq, robot.nv, config.log_every)
    except ResourceLimit as exc:
        raise ScenarioError(str(exc), key="duration", file=sc.file) from None
    if on_note is not None and ref_mode == "planned":
        t_plan, _ = preflight.estimate_seconds(robot, est.samples)
        if t_plan > 60.0:
            on_note(
                f"planning the reference: {est.samples:,} samples, about "
                f"{t_plan / 60:.2g} min (rough)"
            )
    q0, q_plan, R_target = start_state(sc, robot, task)
    if plane is not surface:  # a moving surface: can the arm follow it from there?
        moving_surface(sc, surface, robot, q_plan)
    planned = ref_mode == "planned"
    bar = preflight.progress_bar(est.samples, "planning", progress) if planned else None

    def plan(task):
        return joint_reference(
            robot,
            task,
            sc.duration,
            config.control_rate,
            q_plan,
            mode=ref_mode,
            R_target=R_target,
            progress=None if bar is None else bar.update_to,
            # the compiled planner unless the run asks for the Python path
            backend="python" if config.backend == "python" else "auto",
        )

    try:
        traj = plan(task)
        if planned and "orientation" not in sc.task and task.follow_normal is not None:
            task, traj = orientation_within_limits(robot, task, traj, plan)
    except TTCAFError as exc:
        r = sc.robot  # the seed start_state used (seed, else q0, else the posture)
        seed = (
            robot.q_from_angles(r["seed"] if "seed" in r else r["q0"])
            if {"seed", "q0"} & set(r)
            else None
        )
        advice = reach_hints.orientation_advice(
            robot, task, sc.task.get("orientation", "normal"), seed, sc.duration
        )
        if advice is None:
            raise scenario_error(sc, str(exc), "task", exc) from None
        raise scenario_error(sc, f"{exc}; {advice}", "task.orientation", exc) from None
    finally:
        if bar is not None:
            bar.close()
    ref, q0 = approach_reference(sc, robot, task, traj, q0)
    controller = build_controller(sc, robot, ref, traj, q0)
    # the simulated arm (never given to the controller)
    perr = plant_error(sc)
    plant_model, friction = None, None
    if perr is not None:
        try:
            plant_model = perr.model(robot)
            friction = perr.friction(robot.nv)
        except TTCAFError as exc:
            raise scenario_error(sc, str(exc), "plant") from None
    return Built(
        robot=robot,
        plane=plane,
        contact=contact,
        belief=belief,
        task=ref,
        trajectory=traj,
        controller=controller,
        config=config,
        q0=q0,
        plant_error=perr,
        plant_model=plant_model,
        friction=friction,
    )


def reference_mode(sc, samples: int) -> str:
    """``"planned"`` or ``"streaming"``: ``task.reference``, with ``"auto"`` resolved
    for a run of ``samples`` control samples (:func:`~ttcaf_pin.reference.joint_reference`)."""
    mode = sc.task.get("reference", "auto")
    if mode == "auto":
        return "planned" if samples <= AUTO_PLANNED_SAMPLES else "streaming"
    return mode


def build_controller(sc, robot, task, traj, q0, model_robot=None, joint_friction=None):
    """The controller; ``model_robot`` (default ``robot``) is the dynamic model it uses.

    Gains always come from the URDF ``robot``, so that a calibrated and an
    uncalibrated run differ by the model only.
    """
    c = sc.controller
    gains = scenario_gains(sc, robot, q0, task)
    est_params = {k: v for k, v in sc.estimator.items() if k != "type"}
    ctype = c.get("type", "ttcaf")
    cls = CONTROLLERS[ctype]
    etype = sc.estimator.get("type") or cls.default_estimator
    try:
        estimator = make_estimator(etype, **est_params)
    except ConfigurationError as exc:
        raise scenario_error(sc, str(exc), "estimator") from None
    # the momentum gain from the noise the controller measures (realistic signals)
    estimator = probed_estimator(
        estimator, sc.simulation.get("measurement", "exact"), task, sc.duration
    )
    if getattr(task, "hold", 0.0) > 0.0 and hasattr(estimator, "on_switch"):
        estimator.on_switch.append(task.observer_gain_chosen)  # the detection's time scale
    # a controller on the bare protocol may take neither an estimator nor gains
    law_kw = law_kwargs(cls, estimator, gains, sc.estimator.get("type"))
    if isinstance(law_kw, str):
        raise scenario_error(sc, law_kw, "estimator.type")
    loop_kw = {k: c[k] for k in ("k_f", "gamma", "c0_scale", "loop") if k in c}
    if joint_friction is not None:
        loop_kw["joint_friction"] = joint_friction
    idt = identification_settings(sc)
    identifier = None
    if idt.get("model", "none") != "none" and ctype in IDENTIFIED_CONTROLLERS:
        try:
            identifier = make_identifier(
                idt["model"], **{k: v for k, v in idt.items() if k != "model"}
            )
        except ConfigurationError as exc:
            raise scenario_error(sc, str(exc), "identification") from None
        loop_kw["identifier"] = identifier
    try:
        return make_controller(
            ctype,
            model_robot or robot,
            task,
            traj,
            **law_kw,
            **loop_kw,
            **controller_params(sc),
        )
    except ConfigurationError as exc:
        raise scenario_error(
            sc, str(exc), "identification" if identifier else "controller"
        ) from None


# ---------------------------------------------- geometry (issue 12)
def start_state(sc, robot, task):
    """Initial state, the configuration the plan starts from, the rotation it holds.

    ``robot.seed`` seeds the inverse kinematics (several seeds are tried,
    :func:`~ttcaf_pin.reference.start_configuration`); ``robot.q0`` is the
    initial state. With ``q0`` and no ``seed``, ``q0`` is the seed too and the
    plan starts from it (the rule before ``seed`` existed).
    """
    r, t = sc.robot, sc.task
    orientation = t.get("orientation", "normal")
    # the key at fault: the seed or q0 the file set, else the path start (not a
    # robot.q0 the file never set)
    key = "robot.seed" if "seed" in r else ("robot.q0" if "q0" in r else "task.start")
    try:
        q0 = robot.q_from_angles(r["q0"]) if "q0" in r else None
        seed = robot.q_from_angles(r["seed"]) if "seed" in r else q0
        if q0 is not None and "seed" not in r:
            R = target_rotation(robot, orientation, task.plane.normal, q0)
            return q0, q0, (None if orientation == "keep" else R)
        p_start = task.path.position(0.0)
        if getattr(task, "curved", False):  # the path's start projected onto the surface
            p_start = task.surface.closest_point(p_start)
        q_ik, R = start_configuration(robot, p_start, orientation, task.plane.normal, seed)
    except UnreachablePath as exc:
        msg = f"initial configuration: {exc}"
        away = reach_hints.normal_points_away(robot, task.plane, robot.posture)
        if away is not None:  # the normal, not the rotation, is the cause
            key = "surface.normal"
            msg = (
                f"surface.normal {np.round(task.plane.normal, 3).tolist()} points away from "
                f"the arm (its joints lie {-100 * away:.3g} cm behind the surface, median): "
                "it must point out of the surface, towards the robot (the inverse "
                "kinematics finds no start configuration with the tool along it)"
            )
        elif "not with that tool rotation" in str(exc):  # the orientation is the cause
            key = "task.orientation"
        raise scenario_error(sc, msg, key, exc) from None
    except ConfigurationError as exc:  # a bad rotation, or seed / q0 of the wrong length
        bad_rotation = str(exc).startswith("orientation") or "unknown orientation" in str(exc)
        raise scenario_error(sc, str(exc), "task.orientation" if bad_rotation else key) from None
    except TTCAFError as exc:
        raise scenario_error(sc, f"initial configuration: {exc}", key, exc) from None
    # "keep": the plan takes the rotation at its start, as it always did
    # (bit-for-bit the same reference as before orientation existed)
    return (q_ik if q0 is None else q0), q_ik, (None if orientation == "keep" else R)


def orientation_within_limits(robot, task, traj, plan):
    """``(task, traj)``: the default ``task.orientation = "normal"`` on a curved surface,
    unless following the normal needs more torque than the arm has and keeping the
    start's rotation needs less; then that (the task's ``planning_note`` says why).

    The reference's torque ``M a + h + J^T f_d`` (:func:`~ttcaf_pin.sim.check_saturation.
    reference_torque_need`, ``f_d`` the desired force) against the effort limits: on a
    part whose curvature changes over a short length (2 mm waves 5 cm long) the tool's
    rotation with the normal needs an angular acceleration of ``v^2`` times the change of
    curvature along the path (510 rad/s^2 for the UR5's wrist: 4 times its limit), which
    no gain makes up for; the force acts along the local normal whatever the tool's
    rotation. ``plan(task)`` plans a task's joint reference."""
    need = reference_torque_need(robot, None, traj, force_at=_desired(task, traj.dt))
    if not need.ratio > 1.0:
        return task, traj
    keep = dataclasses.replace(task, follow_normal=None)
    traj_keep = plan(keep)
    need_keep = reference_torque_need(robot, None, traj_keep, force_at=_desired(keep, traj.dt))
    if not need_keep.ratio < min(need.ratio, 1.0):
        return task, traj
    keep.planning_note = (
        f'task.orientation: the tool keeps its rotation at the path start (the default "normal" '
        f"would turn it with the surface's normal at up to {need.angular_acceleration:.3g} "
        f"rad/s^2, {need.ratio:.3g} times joint {need.joint!r}'s effort limit at t = "
        f"{need.t:.2f} s; kept, the reference needs {need_keep.ratio:.2g} times a limit at "
        'most); set task.orientation = "normal" to follow the normal anyway'
    )
    return keep, traj_keep


def _desired(task, dt: float):
    """Sample ``k``'s desired force (world, N: what the robot applies) of ``task``."""
    return lambda k: task.desired_force(k * dt)


def approach_reference(sc, robot, task, traj, q0):
    """The task reference the controller follows and the initial state."""
    t = sc.task
    dist = t.get("approach", 0.02 if unknown_surface(sc) else 0.0)
    if dist <= 0.0:
        return task, q0
    kw = {
        "speed": t.get("approach_speed"),
        "contact_speed": t.get("contact_speed"),
        "threshold": t.get("contact_threshold"),
        "ramp_time": t.get("ramp_time", 0.5),
    }
    if unknown_surface(sc):  # the guess is no surface: search past it, anchor on the contact
        kw["search"] = t.get("contact_search", dist)
    # realistic signals: the observer measures their noise before it can detect a contact
    etype = sc.estimator.get("type") or default_estimator_of(sc.controller.get("type", "ttcaf"))
    if probes(sc.simulation.get("measurement", "exact"), etype, sc.estimator):
        kw["hold"] = hold_seconds(sc.duration)
    try:
        ref = ApproachReference(robot, task, traj, dist, **kw)
    except ConfigurationError as exc:
        raise scenario_error(sc, str(exc), "task.approach") from None
    except TTCAFError as exc:
        raise scenario_error(sc, str(exc), "task.approach", exc) from None
    return ref, (ref.q_start if "q0" not in sc.robot else q0)


def scenario_gains(sc, robot, q0, task=None) -> Gains:
    """The controller's gains: the file's ``[controller]`` gains over the defaults of
    :meth:`~ttcaf_pin.controllers.Gains.default_for` (sized on the believed contact)."""
    c = sc.controller
    over = {}
    for k in ("K", "Lambda", "K_delta"):
        if k in c:
            over[k] = c[k] if len(c[k]) > 1 else c[k][0]
    for k in ("rho", "rho_max", "rho_r_min", "W", "rho_bound_force_error", "rho_gain_max"):
        if k in c:
            over[k] = c[k]
    scale = {k: c[k] for k in ("kappa", "lam") if k in c}
    identified = identification_settings(sc).get("model", "none") != "none"
    if task is not None and "lam" not in c and "Lambda" not in c and not identified:
        # lam follows the believed contact stiffness (Gains.default_for); an
        # identified stiff-contact law sizes its own gains on the inner law
        b = task.belief
        scale.update(
            stiffness=b.stiffness(b.penetration_for(task.force.max)), normal=task.plane.normal
        )
    try:
        dt = 1.0 / sc.simulation.get("control_rate", 1000.0)
        return Gains.default_for(robot, q0, dt=dt, **scale, **over)
    except ConfigurationError as exc:
        raise scenario_error(sc, str(exc), "controller") from None


def law_kwargs(cls, estimator, gains, asked: str | None) -> dict | str:
    """``estimator=`` and ``gains=`` for the controller class, those it takes; a
    message (str) when the scenario names an estimator the class cannot take."""
    valid = init_params(cls)
    if "estimator" not in valid and asked:
        return f"controller {cls.name!r} takes no estimator; remove [estimator] type = {asked!r}"
    out = {"estimator": estimator, "gains": gains}
    return {k: v for k, v in out.items() if k in valid}


def resolve_path(sc, p: str) -> str:
    """A path of the file (``robot.urdf``, ...) resolved against the file's folder."""
    base = Path(sc.file).parent if sc.file else Path.cwd()
    pp = Path(p)
    return str(pp if pp.is_absolute() else base / pp)


def moving_surface(sc, surface, robot, q=None):
    """The true surface of ``[surface.motion]`` (refused when the arm cannot follow it)."""
    from ..surfaces.motion import check_motion, motion_from_table, motion_limits

    try:
        moving = motion_from_table(surface, sc.surface["motion"])
        if not engine_class(sc).moving_surfaces:
            engine = sc.simulation.get("engine", "pinocchio")
            raise ConfigurationError(f"surface.motion: {moving_surface_refusal(engine)}")
        if q is not None:
            check_motion(moving, *motion_limits(robot, q, moving))
    except ConfigurationError as exc:
        msg = str(exc)
        key, _, rest = msg.partition(": ")
        if not key.startswith("surface.motion"):
            key, rest = "surface.motion", msg
        raise scenario_error(sc, rest, key) from None
    return moving


def belief_plane(sc, plane, robot=None, start=None):
    """The plane the controller is told: ``belief.point`` / ``belief.normal`` over ``plane``.

    With ``belief.shape = "unknown"`` the truth is not used: the initial guess is the
    plane through ``belief.point`` (default ``start``, the path start) of normal
    ``belief.normal``; by default minus the tool axis of ``robot`` at the start pose the
    file gives (``robot.q0``), else the world's up (against gravity: a surface under the
    tool; minus the tool axis at the posture without gravity). Neither the default
    posture nor an IK ``robot.seed`` is a pose at the surface: the tool may point
    anywhere there (the Kinova's is horizontal at its posture).
    """
    b = sc.belief
    if unknown_surface(sc):
        r = sc.robot
        g = np.asarray(robot.model.gravity.linear, dtype=float)
        if "normal" in b:
            n = np.asarray(b["normal"], dtype=float)
        elif "q0" in r or not np.linalg.norm(g) > 0.0:
            q = robot.q_from_angles(r["q0"]) if "q0" in r else robot.posture
            n = -(robot.frame_pose(q).rotation @ robot.tool_axis)
        else:
            n = -g
        point = b["point"] if "point" in b else start
        return Plane(point, n / np.linalg.norm(n))
    if "point" not in b and "normal" not in b:
        return plane
    if sc.surface.get("shape", "plane") != "plane":
        raise scenario_error(sc, "a believed point/normal needs a plane surface", "belief.point")
    try:
        n = np.asarray(b.get("normal", sc.surface["normal"]), dtype=float)
        return Plane(b.get("point", sc.surface["point"]), n / np.linalg.norm(n))
    except ConfigurationError as exc:
        raise scenario_error(sc, str(exc), "belief.normal") from None
