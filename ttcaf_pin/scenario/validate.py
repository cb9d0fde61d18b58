"""Validation of scenario tables: keys, kinds and values against the schema, names and combinations.

:func:`validate_table` checks a table against :data:`~ttcaf_pin.scenario.schema.SCHEMA`
(an unknown or misspelled key, a wrong type, a non-finite number, a non-positive
physical parameter); :func:`check_scenario` the names and combinations of a whole
scenario (no robot loading), building the cheap objects (contact law, belief,
identifier, plant error) to check their parameters. Every error is a
:class:`~ttcaf_pin.exceptions.ScenarioError` naming the key and the file.
"""

from __future__ import annotations

import difflib
import inspect
import math
from typing import Any

import numpy as np

from ..contact import CONTACT_MODELS, Friction, make_contact_model
from ..control.presets import CONTROLLERS
from ..estimation.base import ESTIMATORS
from ..estimation.identification import IDENTIFIERS, make_identifier
from ..exceptions import ConfigurationError, ScenarioError, UnreachablePath, URDFError
from ..paths.keys import force_from_table
from ..registry import init_params
from ..sim.config import SimulationConfig
from ..sim.engine import ENGINES, Engine, MujocoEngine
from ..sim.native import BACKENDS
from ..sim.plant_base import INTEGRATORS
from ..sim.plant_model import FRICTION_V_EPS, Payload, PlantError
from ..surfaces.keys import KeyedError
from ..task.streaming import REFERENCE_MODES
from .calibration import CalibrationConfig
from .plugins import resolve_class
from .schema import (
    BOOL,
    CONTROLLER_RESERVED,
    IDENTIFIED_CONTROLLERS,
    INT,
    NONNEG,
    NUM,
    NUMS,
    OPEN_SECTIONS,
    POS,
    SCHEMA,
    STR,
    STRS,
    VEC3,
)

__all__ = [
    "ScenarioUnreachablePath",
    "ScenarioURDFError",
    "scenario_error",
    "suggest",
    "check_value",
    "validate_table",
    "kwargs_for",
    "check_scenario",
    "plant_error",
    "calibration_config",
    "controller_params",
    "check_engine",
    "engine_class",
    "engine_kwargs",
    "contact_model",
    "check_identification",
    "identification_settings",
    "belief_model",
    "unknown_surface",
    "check_unknown_surface",
]


class ScenarioUnreachablePath(ScenarioError, UnreachablePath):
    """An :class:`UnreachablePath` found while building a scenario (names the key and file)."""


class ScenarioURDFError(ScenarioError, URDFError):
    """A :class:`URDFError` found while building a scenario (names the key and file)."""


def scenario_error(sc, msg: str, key: str, cause: Exception | None = None) -> ScenarioError:
    """A :class:`ScenarioError` naming ``key`` and the file of scenario ``sc``; when it
    wraps an :class:`UnreachablePath` or :class:`URDFError` it is also an instance of
    that class, so API users can still catch the specific error."""
    for special, wrapped in (
        (UnreachablePath, ScenarioUnreachablePath),
        (URDFError, ScenarioURDFError),
    ):
        if isinstance(cause, special):
            return wrapped(msg, key=key, file=sc.file)
    return ScenarioError(msg, key=key, file=sc.file)


def suggest(key: str, valid) -> str:
    """The message of an unknown key: the closest valid one, and all of them."""
    close = difflib.get_close_matches(key, list(valid), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"unknown key{hint}; valid keys here: {', '.join(sorted(valid))}"


def check_value(val, kind: str, constraint, key: str, file):
    """One value of kind ``kind`` (see :mod:`~ttcaf_pin.scenario.schema`), normalised."""

    def fail(msg):
        raise ScenarioError(msg, key=key, file=file)

    def num(x):
        if isinstance(x, bool) or not isinstance(x, int | float):
            fail(f"expected a number, got {x!r}")
        if not math.isfinite(x):
            fail(f"must be finite, got {x!r}")
        return float(x)

    if kind == "orientation":
        ok = val in ("normal", "keep")
        if isinstance(val, list) and len(val) == 3:
            rows = val if all(isinstance(x, list) for x in val) else [val]
            ok = all(
                isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
                for row in rows
                for x in row
            ) and all(len(row) == 3 for row in rows)
        if not ok:
            fail(
                'expected "normal", "keep", a 3x3 rotation matrix [[..], [..], [..]] or '
                f"[roll, pitch, yaw] (rad), got {val!r}"
            )
        return val
    if kind == "points":  # a list of [x, y, z] (waypoints)
        if not isinstance(val, list) or not all(isinstance(r, list) and len(r) == 3 for r in val):
            fail(f"expected a list of points [[x, y, z], ...], got {val!r}")
        return [[num(x) for x in r] for r in val]
    if kind == "log_every":
        if isinstance(val, bool) or not isinstance(val, int) or val < 1:
            fail(f"expected an integer >= 1, got {val!r}")
        return val
    if kind == "substeps":
        if val == "auto":
            return val
        if isinstance(val, bool) or not isinstance(val, int) or val < 1:
            fail(f'expected an integer >= 1 or "auto", got {val!r}')
        return val
    if kind == STR:
        if not isinstance(val, str):
            fail(f"expected a string, got {val!r}")
        return val
    if kind == BOOL:
        if not isinstance(val, bool):
            fail(f"expected true or false, got {val!r}")
        return val
    if kind == INT:
        if isinstance(val, bool) or not isinstance(val, int):
            fail(f"expected an integer, got {val!r}")
        out = val
    elif kind == NUM:
        out = num(val)
    elif kind in (VEC3, NUMS):
        if isinstance(val, int | float) and not isinstance(val, bool) and kind == NUMS:
            val = [val]
        if not isinstance(val, list):
            fail(f"expected a list of numbers, got {val!r}")
        out = [num(x) for x in val]
        if kind == VEC3 and len(out) != 3:
            fail(f"expected 3 numbers [x, y, z], got {len(out)}")
        return out
    elif kind == STRS:
        if not isinstance(val, list) or not all(isinstance(x, str) for x in val):
            fail(f"expected a list of strings, got {val!r}")
        return list(val)
    else:
        return val
    if constraint == POS and not out > 0:
        fail(f"must be > 0, got {val!r}")
    if constraint == NONNEG and not out >= 0:
        fail(f"must be >= 0, got {val!r}")
    return out


def validate_table(data: dict, file, section: str = "", open_keys: bool = False) -> dict:
    """Check one table against :data:`SCHEMA`; returns a normalised copy."""
    schema = SCHEMA[section]
    out: dict[str, Any] = {}
    for key, val in data.items():
        full = f"{section}.{key}" if section else key
        if key not in schema:
            if open_keys:  # model-specific parameters, checked by the model class
                out[key] = val
                continue
            raise ScenarioError(suggest(key, schema), key=full, file=file)
        kind, _, constraint = schema[key]
        if kind == "table":
            if not isinstance(val, dict):
                raise ScenarioError(f"expected a table [{full}], got {val!r}", key=full, file=file)
            sub = full
            out[key] = (
                validate_table(val, file, sub, open_keys=sub in OPEN_SECTIONS)
                if sub in SCHEMA
                else dict(val)
            )
        else:
            out[key] = check_value(val, kind, constraint, full, file)
    for key, (_, required, _) in schema.items():
        if required and key not in out:
            full = f"{section}.{key}" if section else key
            raise ScenarioError("missing required key", key=full, file=file)
    return out


def kwargs_for(cls, params: dict, section: str, file, also=(), skip=()) -> dict:
    """Check ``params`` against ``cls.__init__``'s parameters (names the bad key).

    ``also``: other valid keys of the section (listed in the message);
    ``skip``: constructor parameters that are not keys.
    """
    valid = [p for p in init_params(cls) if p not in skip]
    for k in params:
        if k not in valid:
            choices = sorted(set(valid) | set(also))
            close = difflib.get_close_matches(k, choices, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ScenarioError(
                f"not a parameter of {getattr(cls, 'name', cls.__name__)!r}{hint}; valid: "
                f"{', '.join(choices) or '(none)'}",
                key=f"{section}.{k}",
                file=file,
            )
    return params


def check_scenario(sc) -> None:
    """Cheap checks of names and combinations (no robot loading)."""
    r = sc.robot
    if "model" in r and "urdf" in r or not (sc.hardware or "model" in r or "urdf" in r):
        raise scenario_error(sc, "give exactly one of robot.model or robot.urdf", "robot.model")
    ctype = sc.controller.get("type", "ttcaf")
    ccls = resolve_class(CONTROLLERS, ctype, "controller.type", sc.file)
    etype = sc.estimator.get("type")
    if etype is not None:
        resolve_class(ESTIMATORS, etype, "estimator.type", sc.file)
    resolve_class(
        CONTACT_MODELS, sc.environment.get("model", "spring"), "environment.model", sc.file
    )
    integ = sc.simulation.get("integrator", "rk4")
    if integ not in INTEGRATORS:
        raise scenario_error(
            sc,
            f"unknown integrator {integ!r}; valid: {', '.join(INTEGRATORS)}",
            "simulation.integrator",
        )
    check_engine(sc)
    backend = sc.simulation.get("backend", "auto")
    if backend not in BACKENDS:
        raise scenario_error(
            sc, f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}", "simulation.backend"
        )
    if sc.surface.get("shape", "plane") == "plane":
        for k in ("point", "normal"):
            if k not in sc.surface:
                raise scenario_error(sc, "missing required key", f"surface.{k}")
        n = np.asarray(sc.surface["normal"])
        if np.linalg.norm(n) < 1e-12:
            raise scenario_error(sc, "the surface normal must not be zero", "surface.normal")
    if "tool_axis" in sc.task and np.linalg.norm(sc.task["tool_axis"]) < 1e-12:
        raise scenario_error(sc, "the tool axis must not be zero", "task.tool_axis")
    fo = sc.task["force"]
    try:
        force_from_table(fo)
    except KeyedError as exc:
        raise scenario_error(sc, str(exc), exc.key) from None
    if sc.task.get("path", "line") == "line":
        for k in ("start", "end", "period"):
            if k not in sc.task:
                raise scenario_error(sc, "missing required key", f"task.{k}")
    if "offset" in fo and fo["offset"] - abs(fo.get("amplitude", 0.0)) < 0:
        raise scenario_error(
            sc, "offset - |amplitude| < 0: the desired force would pull", "task.force.amplitude"
        )
    if sc.task.get("reference", "auto") not in REFERENCE_MODES:
        raise scenario_error(
            sc,
            f"unknown reference mode {sc.task['reference']!r}; valid: {', '.join(REFERENCE_MODES)}",
            "task.reference",
        )
    if sc.window is not None:
        w = sc.window
        if len(w) != 2 or not (0 <= w[0] < w[1] <= sc.duration):
            raise scenario_error(
                sc, f"window must be [t0, t1] with 0 <= t0 < t1 <= duration, got {w}", "window"
            )
    est = resolve_class(ESTIMATORS, etype or ccls.default_estimator, "estimator.type", sc.file)
    kwargs_for(est, {k: v for k, v in sc.estimator.items() if k != "type"}, "estimator", sc.file)
    kwargs_for(
        ccls,
        controller_params(sc),
        "controller",
        sc.file,
        also=SCHEMA["controller"],
        skip=CONTROLLER_RESERVED,
    )
    contact_model(sc)  # parameter names and values
    check_identification(sc)
    plant_error(sc)  # plant error values (link names need the robot: build)
    calibration_config(sc)


def plant_error(sc):
    """The :class:`~ttcaf_pin.plant_model.PlantError` of ``[plant]`` (``None`` if empty)."""
    pl = sc.plant
    if not pl:
        return None
    scales = pl.get("link_mass_scale", {})
    for name, val in scales.items():
        if (
            isinstance(val, bool)
            or not isinstance(val, int | float)
            or not (math.isfinite(val) and val > 0)
        ):
            raise scenario_error(
                sc, f"expected a factor > 0, got {val!r}", f"plant.link_mass_scale.{name}"
            )
    fr = pl.get("joint_friction", {})
    try:
        payload = None
        if "payload" in pl:
            p = pl["payload"]
            inertia = p.get("inertia")
            if inertia is not None and len(inertia) not in (3, 9):
                raise ConfigurationError(
                    "payload inertia: 3 diagonal values or 9 (a 3x3 matrix, row by row)"
                )
            if inertia is not None and len(inertia) == 9:
                inertia = np.reshape(inertia, (3, 3))
            payload = Payload(p["mass"], tuple(p.get("com", (0.0, 0.0, 0.0))), inertia)
    except ConfigurationError as exc:
        raise scenario_error(sc, str(exc), "plant.payload") from None
    for k in ("coulomb", "viscous"):
        if any(x < 0 for x in fr.get(k, [])):
            raise scenario_error(sc, "must be >= 0", f"plant.joint_friction.{k}")
    return PlantError(
        link_mass_scale={k: float(v) for k, v in scales.items()},
        payload=payload,
        coulomb=fr.get("coulomb", 0.0),
        viscous=fr.get("viscous", 0.0),
        v_eps=fr.get("v_eps", FRICTION_V_EPS),
    )


def calibration_config(sc) -> CalibrationConfig:
    """The :class:`~ttcaf_pin.scenario.calibration.CalibrationConfig` of ``[calibration]``."""
    try:
        return CalibrationConfig(**sc.calibration)
    except ConfigurationError as exc:
        raise scenario_error(sc, str(exc), "calibration") from None


def controller_params(sc) -> dict:
    """``[controller]`` keys that are not in :data:`SCHEMA`: constructor parameters
    of the controller class (a registered user controller takes its own)."""
    return {k: v for k, v in sc.controller.items() if k not in SCHEMA["controller"]}


def check_engine(sc) -> None:
    """The plant engine and its ``mujoco_*`` keys (``[simulation]``)."""
    s = sc.simulation
    engine = s.get("engine", "pinocchio")
    # a registered name or a plug-in's import path ("module:Class"), like the other families
    uses_mujoco = issubclass(engine_class(sc), MujocoEngine)
    mode = s.get("mujoco_contact", "calibrated")
    for k in ("mujoco_solref", "mujoco_solimp", "mujoco_friction", "mujoco_condim"):
        if k in s and (not uses_mujoco or mode != "native"):
            raise scenario_error(
                sc,
                'is used only with engine = "mujoco" and mujoco_contact = "native" '
                f"(here engine = {engine!r}, mujoco_contact = {mode!r})",
                f"simulation.{k}",
            )
    try:
        SimulationConfig(duration=1.0, **engine_kwargs(sc))
    except ConfigurationError as exc:
        key = next((k for k in s if k.startswith("mujoco_") and k in str(exc)), "engine")
        raise scenario_error(sc, str(exc), f"simulation.{key}") from None


def engine_class(sc) -> type[Engine]:
    """The :class:`~ttcaf_pin.sim.engine.Engine` class ``[simulation] engine`` names (a
    registered name or an import path, the scenario file's folder on the import path)."""
    engine = sc.simulation.get("engine", "pinocchio")
    if not (isinstance(engine, str) and ":" in engine) and engine not in ENGINES:
        raise scenario_error(
            sc, f"unknown engine {engine!r}; valid: {', '.join(ENGINES)}", "simulation.engine"
        )
    return resolve_class(ENGINES, engine, "simulation.engine", sc.file)


def engine_kwargs(sc) -> dict:
    """The engine keys of ``[simulation]``, as :class:`SimulationConfig` arguments."""
    s = sc.simulation
    keys = (
        "engine",
        "mujoco_contact",
        "mujoco_solref",
        "mujoco_solimp",
        "mujoco_friction",
        "mujoco_condim",
    )
    return {k: s[k] for k in keys if k in s}


def contact_model(sc, stiffness=None):
    """The true contact law of ``[environment]`` (a linear spring of ``stiffness`` [N/m]
    when given: the belief of ``controller.nominal_stiffness``)."""
    env = dict(sc.environment)
    name = env.pop("model", "spring")
    fr = {k: env.pop(k) for k in ("friction", "friction_viscous", "friction_v_eps") if k in env}
    if stiffness is not None:
        env = {"stiffness": stiffness}
        name = "spring"
        fr = {}
    cls = resolve_class(CONTACT_MODELS, name, "environment.model", sc.file)
    kwargs_for(cls, env, "environment", sc.file)
    friction = None
    if fr.get("friction", 0.0) > 0:
        friction = Friction(
            mu=fr["friction"],
            viscous=fr.get("friction_viscous", 0.0),
            v_eps=fr.get("friction_v_eps", 1e-3),
        )
    try:
        return make_contact_model(name, friction=friction, **env)
    except ConfigurationError as exc:
        raise scenario_error(sc, str(exc), "environment") from None
    except TypeError as exc:
        raise scenario_error(sc, str(exc), "environment") from None


# ------------------------------------------- belief and identification


def check_identification(sc) -> None:
    """``[belief]`` and ``[identification]``: names, combinations, parameters."""
    b = sc.belief
    if b:
        if "model" in b and b["model"] not in CONTACT_MODELS:
            raise scenario_error(
                sc,
                f"unknown contact model {b['model']!r}; valid: {', '.join(CONTACT_MODELS)}",
                "belief.model",
            )
        if "nominal_stiffness" in sc.controller and any(
            k in b for k in ("model", "stiffness", "damping", "exponent")
        ):
            raise scenario_error(
                sc,
                "give the believed law either as controller.nominal_stiffness or in "
                "[belief], not both",
                "controller.nominal_stiffness",
            )
        if "normal" in b and np.linalg.norm(np.asarray(b["normal"])) < 1e-12:
            raise scenario_error(sc, "the believed normal must not be zero", "belief.normal")
        belief_model(sc, contact_model(sc))
    check_unknown_surface(sc)
    idt = identification_settings(sc)
    name = idt.get("model", "none")
    # a registered name or a plug-in's import path ("module:Class"), like the other families
    ident_cls = resolve_class(IDENTIFIERS, name, "identification.model", sc.file)
    if name == "track" and sc.surface.get("shape", "plane") != "plane":
        raise scenario_error(
            sc,
            'model = "track" follows the position of a plane only (it measures along one '
            "believed normal; on a curved surface the force would not hold)",
            "identification.model",
        )
    kw = {k: v for k, v in idt.items() if k != "model"}
    kwargs_for(ident_cls, kw, "identification", sc.file)
    try:
        make_identifier(name, **kw)
    except ConfigurationError as exc:
        raise scenario_error(sc, str(exc), "identification") from None


def unknown_surface(sc) -> bool:
    """``[belief] shape = "unknown"``: the controller is not told the surface."""
    return sc.belief.get("shape", "plane") == "unknown"


def check_unknown_surface(sc) -> None:
    """``belief.shape``: its value, and the combinations an unknown surface supports
    (one-line refusals naming the key)."""
    shape = sc.belief.get("shape", "plane")
    if shape not in ("plane", "unknown"):
        raise scenario_error(
            sc, f'shape must be "plane" or "unknown", got {shape!r}', "belief.shape"
        )
    if shape == "plane":
        if "contact_search" in sc.task:
            raise scenario_error(
                sc,
                'contact_search is for an unknown surface ([belief] shape = "unknown") only',
                "task.contact_search",
            )
        return
    why = None
    if sc.surface.get("shape", "plane") != "plane" or "file" in sc.surface:
        why = "a plane truth [surface] only (the normal is estimated as one vector)"
    elif "motion" in sc.surface:
        why = "a surface at rest only (not with [surface.motion])"
    elif sc.simulation.get("engine", "pinocchio") != "pinocchio":
        why = 'engine = "pinocchio" only'
    elif sc.hardware:
        why = "the simulator only (not with [hardware])"
    elif sc.controller.get("type", "ttcaf") != "ttcaf" or "loop" in sc.controller:
        why = 'controller type = "ttcaf" without an outer loop only'
    elif sc.identification is not None and sc.identification.get("model", "track") != "track":
        key = "identification.model"
        raise scenario_error(sc, 'an unknown surface is followed by model = "track" only', key)
    elif "approach" in sc.task and not sc.task["approach"] > 0:
        raise scenario_error(sc, "an unknown surface needs an approach (> 0 m)", "task.approach")
    if why is not None:
        raise scenario_error(sc, f'shape = "unknown" runs on {why}', "belief.shape")


def identification_settings(sc) -> dict:
    """The ``[identification]`` table in use.

    Default (no table): ``model = "track"`` on a moving plane (``[surface.motion]``),
    ``model = "auto"`` when the scenario has a ``[belief]``
    table and its controller uses a contact law (TTCAF, TTC, TTCA, SPR,
    TTCAF-fb): a scenario that says the controller is told something other
    than the truth gets the identification that corrects it. Otherwise
    ``"none"``: the paper preset and every scenario without a belief run the
    paper's law unchanged.
    """
    if unknown_surface(sc):  # the surface's position tracked, its normal estimated
        out = dict(sc.identification) if sc.identification is not None else {"model": "track"}
        out.setdefault("estimate_normal", True)
        return out
    if sc.identification is not None:
        return dict(sc.identification)
    ctype = sc.controller.get("type", "ttcaf")
    flat = sc.surface.get("shape", "plane") == "plane"
    if "motion" in sc.surface and flat and ctype in IDENTIFIED_CONTROLLERS:
        return {"model": "track"}  # the untold motion: track the surface (ttcaf_pin.tracking)
    told = [k for k in sc.belief if k != "shape"]  # (shape = "plane" alone tells nothing)
    if told and ctype in IDENTIFIED_CONTROLLERS:
        return {"model": "auto"}
    return {"model": "none"}


def belief_model(sc, contact):
    """The believed contact law: [belief] keys over the truth's, or nominal_stiffness."""
    c, b = sc.controller, sc.belief
    if "nominal_stiffness" in c:
        return contact_model(sc, c["nominal_stiffness"])
    keys = ("model", "stiffness", "damping", "exponent")
    if not any(k in b for k in keys):
        return contact
    env = dict(sc.environment)
    name = b.get("model", env.get("model", "spring"))
    true_name = env.get("model", "spring")
    params = {}
    if name == true_name:
        params = {k: v for k, v in env.items() if k not in ("model",) and k in keys}
    params.update({k: b[k] for k in ("stiffness", "damping", "exponent") if k in b})
    cls = CONTACT_MODELS[name]
    valid = [p for p in inspect.signature(cls.__init__).parameters if p != "self"]
    params = {k: v for k, v in params.items() if k in valid}
    try:
        return make_contact_model(name, **params)
    except (ConfigurationError, TypeError) as exc:
        raise scenario_error(sc, f"believed contact law: {exc}", "belief") from None
