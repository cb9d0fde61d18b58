"""Scenario files (TOML) <-> objects, and the paper preset.

A :class:`Scenario` is one contact task: robot, surface, environment, path and
force profile, controller, estimator, simulation settings. The TOML file of
SPEC section 9, the Python API and the CLI are three views of it:

    sc = Scenario.from_toml("wall.toml")        # or paper_scenario(), or Scenario(...)
    result = sc.run()                            # a simulation.Result
    sc.to_toml()                                 # back to text

Validation is strict: an unknown or misspelled key, a wrong type, a
non-finite number, a non-positive physical parameter, a zero normal or an
unknown name raises :class:`~ttcaf_pin.exceptions.ScenarioError` naming the key
and the file.

``surface.normal`` is normalised when the scenario is built: any non-zero
vector pointing to the free side is accepted (``[0, -1, 3]`` is a slope) and
the stored scenario keeps what was written. :class:`~ttcaf_pin.contact.Plane`
itself, the Python object, insists on a unit normal.
"""

from __future__ import annotations

import copy
import difflib
import inspect
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .approach import ApproachReference
from .contact import CONTACT_MODELS, Friction, Plane, make_contact_model
from .controllers import CONTROLLERS, Gains, make_controller
from .estimators import ESTIMATORS, make_estimator
from .exceptions import ConfigurationError, ScenarioError, TTCAFError, UnreachablePath, URDFError
from .reference import (
    CosinePath,
    ForceProfile,
    TaskReference,
    plan_joint_reference,
    start_configuration,
    target_rotation,
)
from .robot import BUNDLED_ROBOTS, load_robot
from .simulation import INTEGRATORS, SimulationConfig, simulate

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

__all__ = ["Scenario", "paper_scenario", "PAPER_TOML", "load_scenario"]

#: The paper preset, as a scenario file (SPEC section 3).
PAPER_TOML = """\
name = "paper"
duration = 20.0
[robot]
model = "planar-2link"
frame = "tip"
[surface]
point = [1.2, 0.0, 0.0]
normal = [-1.0, 0.0, 0.0]
[environment]
model = "spring"
stiffness = 86.9
[task]
start = [1.2, 0.0, 1.0]
end = [1.2, 0.0, 0.0]
period = 20.0
[task.force]
offset = 0.3
amplitude = 0.2
frequency = 1.0
[controller]
type = "ttcaf"
[estimator]
type = "fuzzy"
"""

# ----------------------------------------------------------------- schema
# key -> (kind, required, constraint). kinds: number, integer, string, boolean, vec3, numbers,
# strings, table (a sub-table), substeps (int or "auto"), orientation ("normal", "keep", 3x3, rpy)
_NUM, _INT, _STR, _BOOL = "number", "integer", "string", "boolean"
_VEC3, _NUMS, _STRS = "vec3", "numbers", "strings"
_POS, _NONNEG = "positive", "non-negative"

SCHEMA: dict[str, dict[str, tuple]] = {
    "": {
        "name": (_STR, False, None),
        "duration": (_NUM, True, _POS),
        "window": (_NUMS, False, None),
        "robot": ("table", True, None),
        "surface": ("table", True, None),
        "environment": ("table", True, None),
        "task": ("table", True, None),
        "controller": ("table", False, None),
        "estimator": ("table", False, None),
        "simulation": ("table", False, None),
    },
    "robot": {
        "model": (_STR, False, None),
        "urdf": (_STR, False, None),
        "package_dirs": (_STRS, False, None),
        "frame": (_STR, False, None),
        "gravity": (_VEC3, False, None),
        "q0": (_NUMS, False, None),
        "locked_joints": (_STRS, False, None),
        # geometry (issue 12): the IK seed, apart from the initial state q0
        "seed": (_NUMS, False, None),
    },
    "surface": {"point": (_VEC3, True, None), "normal": (_VEC3, True, None)},
    "environment": {
        "model": (_STR, False, None),
        "stiffness": (_NUM, False, _POS),
        "damping": (_NUM, False, _NONNEG),
        "exponent": (_NUM, False, _POS),
        "friction": (_NUM, False, _NONNEG),
        "friction_viscous": (_NUM, False, _NONNEG),
        "friction_v_eps": (_NUM, False, _POS),
    },
    "task": {
        "start": (_VEC3, True, None),
        "end": (_VEC3, True, None),
        "period": (_NUM, True, _POS),
        "force": ("table", True, None),
        # geometry (issue 12): tool orientation and the approach phase
        "orientation": ("orientation", False, None),
        "tool_axis": (_VEC3, False, None),
        "approach": (_NUM, False, _NONNEG),
        "approach_speed": (_NUM, False, _POS),
        "contact_speed": (_NUM, False, _POS),
        "contact_threshold": (_NUM, False, _POS),
        "ramp_time": (_NUM, False, _POS),
    },
    "task.force": {
        "offset": (_NUM, True, _NONNEG),
        "amplitude": (_NUM, False, None),
        "frequency": (_NUM, False, _NONNEG),
    },
    "controller": {
        "type": (_STR, False, None),
        "nominal_stiffness": (_NUM, False, _POS),
        "K": (_NUMS, False, None),
        "Lambda": (_NUMS, False, None),
        "K_delta": (_NUMS, False, None),
        "kappa": (_NUM, False, _POS),
        "lam": (_NUM, False, _POS),
        "rho": (_BOOL, False, None),
        "rho_max": (_NUM, False, _NONNEG),
        "rho_r_min": (_NUM, False, _NONNEG),
        "rho_bound_force_error": (_BOOL, False, None),
        "W": (_NUM, False, _NONNEG),
        "k_f": (_NUM, False, _POS),
        "gamma": (_NUM, False, _POS),
        "c0_scale": (_NUM, False, _POS),
        "loop": (_STR, False, None),
    },
    "simulation": {
        "control_rate": (_NUM, False, _POS),
        "integrator": (_STR, False, None),
        "substeps": ("substeps", False, None),
        "seed": (_INT, False, None),
        "q_noise": (_NUM, False, _NONNEG),
        "v_noise": (_NUM, False, _NONNEG),
        "max_speed": (_NUM, False, _POS),
        "max_position_error": (_NUM, False, _POS),
    },
}


def _suggest(key: str, valid) -> str:
    close = difflib.get_close_matches(key, list(valid), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"unknown key{hint}; valid keys here: {', '.join(sorted(valid))}"


def _check_value(val, kind: str, constraint, key: str, file):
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
    if kind == "substeps":
        if val == "auto":
            return val
        if isinstance(val, bool) or not isinstance(val, int) or val < 1:
            fail(f'expected an integer >= 1 or "auto", got {val!r}')
        return val
    if kind == _STR:
        if not isinstance(val, str):
            fail(f"expected a string, got {val!r}")
        return val
    if kind == _BOOL:
        if not isinstance(val, bool):
            fail(f"expected true or false, got {val!r}")
        return val
    if kind == _INT:
        if isinstance(val, bool) or not isinstance(val, int):
            fail(f"expected an integer, got {val!r}")
        out = val
    elif kind == _NUM:
        out = num(val)
    elif kind in (_VEC3, _NUMS):
        if isinstance(val, int | float) and not isinstance(val, bool) and kind == _NUMS:
            val = [val]
        if not isinstance(val, list):
            fail(f"expected a list of numbers, got {val!r}")
        out = [num(x) for x in val]
        if kind == _VEC3 and len(out) != 3:
            fail(f"expected 3 numbers [x, y, z], got {len(out)}")
        return out
    elif kind == _STRS:
        if not isinstance(val, list) or not all(isinstance(x, str) for x in val):
            fail(f"expected a list of strings, got {val!r}")
        return list(val)
    else:
        return val
    if constraint == _POS and not out > 0:
        fail(f"must be > 0, got {val!r}")
    if constraint == _NONNEG and not out >= 0:
        fail(f"must be >= 0, got {val!r}")
    return out


def _validate(data: dict, file, section: str = "", open_keys: bool = False) -> dict:
    """Check one table against :data:`SCHEMA`; returns a normalised copy."""
    schema = SCHEMA[section]
    out: dict[str, Any] = {}
    for key, val in data.items():
        full = f"{section}.{key}" if section else key
        if key not in schema:
            if open_keys:  # model-specific parameters, checked by the model class
                out[key] = val
                continue
            raise ScenarioError(_suggest(key, schema), key=full, file=file)
        kind, _, constraint = schema[key]
        if kind == "table":
            if not isinstance(val, dict):
                raise ScenarioError(f"expected a table [{full}], got {val!r}", key=full, file=file)
            sub = full
            out[key] = (
                _validate(val, file, sub, open_keys=sub in ("environment", "estimator"))
                if sub in SCHEMA
                else dict(val)
            )
        else:
            out[key] = _check_value(val, kind, constraint, full, file)
    for key, (_, required, _) in schema.items():
        if required and key not in out:
            full = f"{section}.{key}" if section else key
            raise ScenarioError("missing required key", key=full, file=file)
    return out


SCHEMA["estimator"] = {"type": (_STR, False, None)}


def _kwargs_for(cls, params: dict, section: str, file) -> dict:
    """Check ``params`` against ``cls.__init__``'s parameters (names the bad key)."""
    sig = inspect.signature(cls.__init__)
    valid = [p for p in sig.parameters if p not in ("self", "args", "kwargs")]
    for k in params:
        if k not in valid:
            close = difflib.get_close_matches(k, valid, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ScenarioError(
                f"not a parameter of {getattr(cls, 'name', cls.__name__)!r}{hint}; valid: "
                f"{', '.join(valid) or '(none)'}",
                key=f"{section}.{k}",
                file=file,
            )
    return params


_WRAPPED = {
    cls: type(f"Scenario{cls.__name__}", (ScenarioError, cls), {})
    for cls in (UnreachablePath, URDFError)
}


@dataclass
class Scenario:
    """One contact task, as validated data (the TOML tables, normalised).

    Build with :meth:`from_toml`, :meth:`from_dict`, :func:`paper_scenario`,
    or directly from the section dicts. :meth:`run` builds the objects
    (robot, plane, contact model, reference, controller, estimator) and
    simulates.
    """

    name: str
    duration: float
    robot: dict
    surface: dict
    environment: dict
    task: dict
    controller: dict = field(default_factory=lambda: {"type": "ttcaf"})
    estimator: dict = field(default_factory=dict)
    simulation: dict = field(default_factory=dict)
    window: list | None = None
    file: str | None = None  # where it came from (for error messages and relative paths)

    # ------------------------------------------------------------ loading
    @classmethod
    def from_toml(cls, path) -> Scenario:
        """Read and validate a scenario file."""
        return cls.from_dict(read_toml(path, "scenario"), file=str(path))

    @classmethod
    def from_dict(cls, data: dict, file: str | None = None) -> Scenario:
        """Validate a dict with the TOML layout."""
        d = _validate(copy.deepcopy(data), file)
        sc = cls(
            name=d.get("name", Path(file).stem if file else "scenario"),
            duration=d["duration"],
            robot=d["robot"],
            surface=d["surface"],
            environment=d["environment"],
            task=d["task"],
            controller=d.get("controller", {"type": "ttcaf"}),
            estimator=d.get("estimator", {}),
            simulation=d.get("simulation", {}),
            window=d.get("window"),
            file=file,
        )
        sc.check()
        return sc

    def to_dict(self) -> dict:
        out = {"name": self.name, "duration": self.duration}
        if self.window is not None:
            out["window"] = list(self.window)
        for k in ("robot", "surface", "environment", "task", "controller", "estimator"):
            out[k] = copy.deepcopy(getattr(self, k))
        if self.simulation:
            out["simulation"] = copy.deepcopy(self.simulation)
        return out

    def to_toml(self) -> str:
        """The scenario as TOML text (round-trips through :meth:`from_dict`)."""
        return _to_toml(self.to_dict())

    def replace(self, **dotted) -> Scenario:
        """Copy with dotted keys changed, e.g. ``replace(**{"controller.type": "ttc"})``."""
        d = self.to_dict()
        for key, val in dotted.items():
            set_dotted(d, key, val)
        return Scenario.from_dict(d, file=self.file)

    # --------------------------------------------------------- validation
    def _err(self, msg, key, cause: Exception | None = None):
        """A :class:`ScenarioError` naming ``key`` and the file; when it wraps an
        :class:`UnreachablePath` or :class:`URDFError` it is also an instance of
        that class, so API users can still catch the specific error."""
        for special in (UnreachablePath, URDFError):
            if isinstance(cause, special):
                return _WRAPPED[special](msg, key=key, file=self.file)
        return ScenarioError(msg, key=key, file=self.file)

    def check(self) -> None:
        """Cheap checks of names and combinations (no robot loading)."""
        r = self.robot
        if ("model" in r) == ("urdf" in r):
            raise self._err("give exactly one of robot.model or robot.urdf", "robot.model")
        ctype = self.controller.get("type", "ttcaf")
        if ctype not in CONTROLLERS:
            raise self._err(f"unknown controller {ctype!r}; valid: {', '.join(CONTROLLERS)}",
                            "controller.type")  # fmt: skip
        etype = self.estimator.get("type")
        if etype is not None and etype not in ESTIMATORS:
            raise self._err(f"unknown estimator {etype!r}; valid: {', '.join(ESTIMATORS)}",
                            "estimator.type")  # fmt: skip
        model = self.environment.get("model", "spring")
        if model not in CONTACT_MODELS:
            raise self._err(
                f"unknown contact model {model!r}; valid: {', '.join(CONTACT_MODELS)}",
                "environment.model",
            )
        integ = self.simulation.get("integrator", "rk4")
        if integ not in INTEGRATORS:
            raise self._err(f"unknown integrator {integ!r}; valid: {', '.join(INTEGRATORS)}",
                            "simulation.integrator")  # fmt: skip
        n = np.asarray(self.surface["normal"])
        if np.linalg.norm(n) < 1e-12:
            raise self._err("the surface normal must not be zero", "surface.normal")
        if "tool_axis" in self.task and np.linalg.norm(self.task["tool_axis"]) < 1e-12:
            raise self._err("the tool axis must not be zero", "task.tool_axis")
        fo = self.task["force"]
        if fo["offset"] - abs(fo.get("amplitude", 0.0)) < 0:
            raise self._err(
                "offset - |amplitude| < 0: the desired force would pull", "task.force.amplitude"
            )
        if self.window is not None:
            w = self.window
            if len(w) != 2 or not (0 <= w[0] < w[1] <= self.duration):
                raise self._err(f"window must be [t0, t1] with 0 <= t0 < t1 <= duration, got {w}",
                                "window")  # fmt: skip
        est = ESTIMATORS[etype or CONTROLLERS[ctype].default_estimator]
        _kwargs_for(est, {k: v for k, v in self.estimator.items() if k != "type"}, "estimator",
                    self.file)  # fmt: skip
        self._contact_model()  # parameter names and values

    # ------------------------------------------------------------ building
    def _path(self, p: str) -> str:
        base = Path(self.file).parent if self.file else Path.cwd()
        pp = Path(p)
        return str(pp if pp.is_absolute() else base / pp)

    def _contact_model(self, stiffness=None):
        env = dict(self.environment)
        name = env.pop("model", "spring")
        fr = {k: env.pop(k) for k in ("friction", "friction_viscous", "friction_v_eps") if k in env}
        if stiffness is not None:
            env = {"stiffness": stiffness}
            name = "spring"
            fr = {}
        cls = CONTACT_MODELS[name]
        _kwargs_for(cls, env, "environment", self.file)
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
            raise self._err(str(exc), "environment") from None
        except TypeError as exc:
            raise self._err(str(exc), "environment") from None

    def build(self) -> dict:
        """Build every object the run needs. Returns a dict with ``robot``,
        ``plane``, ``contact``, ``belief``, ``task``, ``trajectory``,
        ``controller``, ``config``, ``q0``."""
        r = self.robot
        try:
            robot = load_robot(
                r["model"] if "model" in r else self._path(r["urdf"]),
                r.get("frame"),
                package_dirs=[self._path(p) for p in r.get("package_dirs", [])],
                locked_joints=r.get("locked_joints"),
                gravity=r.get("gravity"),
                tool_axis=self.task.get("tool_axis"),
            )
        except TTCAFError as exc:
            key = "robot.frame" if "frame" in str(exc).split(" ")[:2] else (
                "robot.model" if "model" in r else "robot.urdf")  # fmt: skip
            raise self._err(str(exc), key, exc) from None
        try:
            n = np.asarray(self.surface["normal"], dtype=float)
            plane = Plane(self.surface["point"], n / np.linalg.norm(n))  # see module doc
        except ConfigurationError as exc:
            raise self._err(str(exc), "surface.normal") from None
        contact = self._contact_model()
        c = self.controller
        belief = (
            self._contact_model(c["nominal_stiffness"]) if "nominal_stiffness" in c else contact
        )
        t = self.task
        fo = t["force"]
        task = TaskReference(
            plane=plane,
            path=CosinePath(t["start"], t["end"], t["period"]),
            force=ForceProfile(fo["offset"], fo.get("amplitude", 0.0), fo.get("frequency", 0.0)),
            belief=belief,
        )
        s = self.simulation
        try:
            config = SimulationConfig(
                duration=self.duration,
                control_rate=s.get("control_rate", 1000.0),
                integrator=s.get("integrator", "rk4"),
                substeps=s.get("substeps", "auto"),
                q_noise=s.get("q_noise", 0.0),
                v_noise=s.get("v_noise", 0.0),
                seed=s.get("seed", 0),
                max_speed=s.get("max_speed"),
                max_position_error=s.get("max_position_error", 0.5),
            )
        except ConfigurationError as exc:
            raise self._err(str(exc), "simulation") from None
        q0, q_plan, R_target = self._start(robot, task)
        try:
            traj = plan_joint_reference(
                robot, task, self.duration, config.control_rate, q_plan, R_target=R_target
            )
        except TTCAFError as exc:
            raise self._err(str(exc), "task", exc) from None
        ref, q0 = self._approach(robot, task, traj, q0)
        gains = self._gains(robot, q0)
        est_params = {k: v for k, v in self.estimator.items() if k != "type"}
        ctype = c.get("type", "ttcaf")
        etype = self.estimator.get("type") or CONTROLLERS[ctype].default_estimator
        try:
            estimator = make_estimator(etype, **est_params)
        except ConfigurationError as exc:
            raise self._err(str(exc), "estimator") from None
        loop_kw = {k: c[k] for k in ("k_f", "gamma", "c0_scale", "loop") if k in c}
        controller = make_controller(
            ctype, robot, ref, traj, estimator=estimator, gains=gains, **loop_kw
        )
        return dict(
            robot=robot,
            plane=plane,
            contact=contact,
            belief=belief,
            task=ref,
            trajectory=traj,
            controller=controller,
            config=config,
            q0=q0,
        )

    # ---------------------------------------------- geometry (issue 12)
    def _start(self, robot, task):
        """Initial state, the configuration the plan starts from, the rotation it holds.

        ``robot.seed`` seeds the inverse kinematics (several seeds are tried,
        :func:`~ttcaf_pin.reference.start_configuration`); ``robot.q0`` is the
        initial state. With ``q0`` and no ``seed``, ``q0`` is the seed too and the
        plan starts from it (the rule before ``seed`` existed).
        """
        r, t = self.robot, self.task
        orientation = t.get("orientation", "normal")
        key = "robot.seed" if "seed" in r else "robot.q0"
        try:
            q0 = robot.q_from_angles(r["q0"]) if "q0" in r else None
            seed = robot.q_from_angles(r["seed"]) if "seed" in r else q0
            if q0 is not None and "seed" not in r:
                R = target_rotation(robot, orientation, task.plane.normal, q0)
                return q0, q0, (None if orientation == "keep" else R)
            q_ik, R = start_configuration(
                robot, task.path.position(0.0), orientation, task.plane.normal, seed
            )
        except UnreachablePath as exc:
            raise self._err(f"initial configuration: {exc}", key, exc) from None
        except ConfigurationError as exc:  # a bad rotation, or seed / q0 of the wrong length
            bad_rotation = str(exc).startswith("orientation") or "unknown orientation" in str(exc)
            raise self._err(str(exc), "task.orientation" if bad_rotation else key) from None
        except TTCAFError as exc:
            raise self._err(f"initial configuration: {exc}", key, exc) from None
        # "keep": the plan takes the rotation at its start, as it always did
        # (bit-for-bit the same reference as before orientation existed)
        return (q_ik if q0 is None else q0), q_ik, (None if orientation == "keep" else R)

    def _approach(self, robot, task, traj, q0):
        """The task reference the controller follows and the initial state."""
        t = self.task
        dist = t.get("approach", 0.0)
        if dist <= 0.0:
            return task, q0
        kw = {
            "speed": t.get("approach_speed"),
            "contact_speed": t.get("contact_speed"),
            "threshold": t.get("contact_threshold"),
            "ramp_time": t.get("ramp_time", 0.5),
        }
        try:
            ref = ApproachReference(robot, task, traj, dist, **kw)
        except ConfigurationError as exc:
            raise self._err(str(exc), "task.approach") from None
        except TTCAFError as exc:
            raise self._err(str(exc), "task.approach", exc) from None
        return ref, (ref.q_start if "q0" not in self.robot else q0)

    def _gains(self, robot, q0) -> Gains:
        c = self.controller
        over = {}
        for k in ("K", "Lambda", "K_delta"):
            if k in c:
                over[k] = c[k] if len(c[k]) > 1 else c[k][0]
        for k in ("rho", "rho_max", "rho_r_min", "W", "rho_bound_force_error"):
            if k in c:
                over[k] = c[k]
        scale = {k: c[k] for k in ("kappa", "lam") if k in c}
        try:
            if robot.name in BUNDLED_ROBOTS and not scale:
                return Gains.paper(**over)
            return Gains.default_for(robot, q0, **scale, **over)
        except ConfigurationError as exc:
            raise self._err(str(exc), "controller") from None

    def run(self, *, progress: bool = False):
        """Build and simulate; returns a :class:`~ttcaf_pin.simulation.Result`."""
        b = self.build()
        window = tuple(self.window) if self.window else None
        return simulate(
            b["robot"],
            b["plane"],
            b["contact"],
            b["controller"],
            b["config"],
            b["q0"],
            name=self.name,
            window=window,
            progress=progress,
        )


def read_toml(path, what: str = "scenario") -> dict:
    """Parse a TOML file; a missing file or bad TOML is a :class:`ScenarioError` naming it."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{what} file not found", file=str(path))
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"invalid TOML: {exc}", file=str(path)) from None
    except UnicodeDecodeError:
        raise ScenarioError("not a text file", file=str(path)) from None


def set_dotted(d: dict, key: str, val) -> None:
    """Set ``d["a"]["b"] = val`` for ``key = "a.b"`` (creating tables)."""
    parts = key.split(".")
    cur = d
    for p in parts[:-1]:
        nxt = cur.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise ScenarioError(f"{p!r} is not a table", key=key)
        cur = nxt
    cur[parts[-1]] = val


def load_scenario(spec) -> Scenario:
    """``"paper"`` or a path to a scenario file."""
    if str(spec) == "paper":
        return paper_scenario()
    return Scenario.from_toml(spec)


def paper_scenario(controller: str = "ttcaf", force_frequency: float = 1.0, **dotted) -> Scenario:
    """The paper preset (SPEC section 3): planar-2link against the wall at x = 1.2 m.

    ``force_frequency = 0.5`` gives the paper's other reading, ``0.3 + 0.2 sin(pi t)``.
    Extra dotted keys override anything (``**{"simulation.control_rate": 500.0}``).
    """
    d = tomllib.loads(PAPER_TOML)
    d["controller"]["type"] = controller
    if controller != "ttcaf":
        d["estimator"] = {}
    d["task"]["force"]["frequency"] = float(force_frequency)
    for k, v in dotted.items():
        set_dotted(d, k, v)
    return Scenario.from_dict(d, file=None)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def _to_toml(d: dict, prefix: str = "") -> str:
    lines = []
    tables = []
    for k, v in d.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif v is not None:
            lines.append(f"{k} = {_toml_value(v)}")
    for k, v in tables:
        name = f"{prefix}{k}"
        lines.append(f"\n[{name}]")
        lines.append(_to_toml(v, name + ".").strip("\n"))
    return "\n".join(x for x in lines if x != "") + "\n"
