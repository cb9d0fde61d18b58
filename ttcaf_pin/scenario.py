"""Scenario files (TOML) <-> objects, and the paper preset.

A :class:`Scenario` is one contact task: robot, surface, environment, path and
force profile, controller, estimator, simulation settings. The TOML file of
docs/scenario.md, the Python API and the CLI are three views of it:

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
import dataclasses
import difflib
import inspect
import math
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import preflight, reach_hints
from . import tracking as _tracking  # noqa: F401  (registers identification model "track")
from .approach import ApproachReference
from .calibration import CalibrationConfig, calibrate
from .contact import CONTACT_MODELS, Friction, Plane, make_contact_model
from .controllers import CONTROLLERS, Controller, Gains, default_estimator_of, make_controller
from .estimators import ESTIMATORS, PAPER_GAIN_RATIO, make_estimator
from .exceptions import (
    ConfigurationError,
    ResourceLimit,
    RunWarning,
    ScenarioError,
    TTCAFError,
    UnknownName,
    UnreachablePath,
    URDFError,
)
from .identification import IDENTIFIERS, make_identifier
from .native import BACKENDS
from .paths.keys import FORCE_KEYS, PATH_KEY_DOCS, TASK_KEYS, force_from_table, path_from_table
from .paths.task import surface_task
from .plant_model import FRICTION_V_EPS, Payload, PlantError
from .reference import (
    AUTO_PLANNED_SAMPLES,
    REFERENCE_MODES,
    joint_reference,
    start_configuration,
    target_rotation,
)
from .registry import Registry, init_params, install_plugins, plugin_payload
from .robot import load_robot
from .simulation import ENGINES, INTEGRATORS, Result, SimulationConfig, plan_plant_step, simulate
from .surfaces.keys import SURFACE_KEY_DOCS, SURFACE_KEYS, KeyedError, surface_from_table
from .surfaces.motion import MOTION_KEY_DOCS, MOTION_KEYS

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "Scenario",
    "paper_scenario",
    "PAPER_TOML",
    "load_scenario",
    "SCHEMA",
    "KEY_DOCS",
    "REGISTRIES",
    "ScenarioUnreachablePath",
    "ScenarioURDFError",
    "plugins_for",
    "install_plugins_in_worker",
    "read_toml",
    "set_dotted",
]

#: The paper preset, as a scenario file (docs/theory.md, *The paper's scenario*).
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
K = [100.0, 80.0]
Lambda = [1.0, 1.0]
rho_max = 1.0
[estimator]
type = "fuzzy"
gain_ratio = 11.507479861910241
"""

# ----------------------------------------------------------------- schema
# key -> (kind, required, constraint). kinds: number, integer, string, boolean, vec3,
# numbers, strings, table (a sub-table), substeps (an integer >= 1 or "auto"),
# orientation ("normal", "keep", a 3x3 rotation or rpy).
# Constraints: positive, non-negative, or None. Document each key in KEY_DOCS.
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
        # online contact identification (issue 11)
        "belief": ("table", False, None),
        "identification": ("table", False, None),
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
        # issue 27: calibration.npz from `ttcaf-pin calibrate` (the controller's model)
        "calibration": (_STR, False, None),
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
        "rho_gain_max": (_NUM, False, _NONNEG),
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
        "measurement": (_STR, False, None),
        "max_speed": (_NUM, False, _POS),
        "max_position_error": (_NUM, False, _POS),
        # keep every N-th control sample in the log (long runs)
        "log_every": ("log_every", False, None),
        "check": (_BOOL, False, None),  # the stability check before the run (ttcaf_pin.check)
    },
}


# Surfaces and paths as families (issue 23): [surface] shape, [task] path, [task.force] times.
SCHEMA["surface"].update(SURFACE_KEYS)
SCHEMA["surface"]["motion"] = ("table", False, None)
SCHEMA["surface.motion"] = dict(MOTION_KEYS)
SCHEMA["surface"]["point"] = SCHEMA["surface"]["normal"] = (_VEC3, False, None)
SCHEMA["task"].update(start=(_VEC3, False, None), end=(_VEC3, False, None),
                      period=(_NUM, False, _POS))  # fmt: skip
SCHEMA["task"].update(TASK_KEYS)
SCHEMA["task.force"]["offset"] = (_NUM, False, _NONNEG)
SCHEMA["task.force"].update(FORCE_KEYS)

# ------------------------------------------------------------- key reference
#: One line per scenario key, ``"section.key"`` (``"key"`` at the top level),
#: for the generated key reference of the documentation. Every key of
#: :data:`SCHEMA` needs an entry (a test checks it); add yours next to your
#: schema keys. Units in brackets.
KEY_DOCS: dict[str, str] = {
    **SURFACE_KEY_DOCS,
    **MOTION_KEY_DOCS,
    **PATH_KEY_DOCS,
    "name": "Run name (default: the file's stem); names the output.",
    "duration": "Simulated time [s].",
    "window": "Metric window [t0, t1] [s]; default the second half, [duration/2, duration].",
    "robot": "Which arm and contact frame.",
    "surface": "The contact surface (the truth the plant sees): a plane by default.",
    "environment": "The contact law of the surface; extra keys are parameters of the model class.",
    "task": "Path along the surface and desired force.",
    "controller": "Controller and its gains; extra keys are constructor parameters of the "
    "controller class.",
    "estimator": "Force estimator; extra keys are constructor parameters of the estimator class.",
    "simulation": "Sampling, integration, noise and divergence limits.",
    "belief": "What the controller is told about the surface and its contact law; each key "
    "defaults to the truth in [surface] / [environment].",
    "identification": "Online identification of the contact law (see the identification page).",
    "belief.point": "Believed surface point [m], world axes.",
    "belief.normal": "Believed outward normal; any non-zero vector, normalised.",
    "belief.model": "Believed contact law (a registered contact model name).",
    "belief.stiffness": "Believed stiffness [N/m, or N/m^exponent for hunt-crossley]; "
    "`controller.nominal_stiffness` means the same for a linear belief.",
    "belief.damping": "Believed damping [N s/m for kelvin-voigt, s/m for hunt-crossley].",
    "belief.exponent": "Believed Hunt-Crossley exponent.",
    "identification.model": '`"none"`, `"linear"` (stiffness and surface offset), '
    '`"hunt-crossley"` (a richer basis), `"auto"` (picked by fit) or `"track"` (the believed '
    'law with the position of a plane tracked online: a moving plane); default `"track"` '
    'on a moving plane, `"auto"` when a [belief] differs from the truth, else `"none"`.',
    "identification.bandwidth": 'With model = "track": bandwidth of the surface tracking '
    "filter [rad/s] (default 0.03 / T, 30 rad/s at 1 kHz).",
    "identification.source": 'Force signal the fit reads: `"momentum"` (default, its own '
    'low-gain observer), `"fuzzy"` (the controller\'s estimate) or `"sensor"`.',
    "identification.forgetting": "Forgetting factor per accepted sample (default 0.9995: about "
    "2 s of memory at 1 kHz).",
    "identification.gain": "Gain of the identification's own momentum observer [1/s] (default 20).",
    "identification.prior_weight": "Weight of the ridge prior at the belief, in samples.",
    "identification.trust_samples": "Accepted samples needed before the identified law is "
    "trusted (default 1000).",
    "identification.trust_tolerance": "Largest predicted standard deviation of the force at the "
    "ends of the operating range, as a fraction of the largest desired force, for trust.",
    "identification.outlier_sigma": "Samples farther than this many standard deviations from "
    "the fit are dropped once trusted.",
    "identification.stiffness_bounds": "[lo, hi]: the identified stiffness is kept within these "
    "multiples of the believed one (default [0.1, 10]).",
    "identification.feedforward": 'Once trusted: `"model"` (the identified law at the '
    'measured penetration) or `"estimator"` (the controller\'s estimate).',
    "identification.k_i": "Integral gain on f_d - F(measured penetration) [1/s], normalised by "
    "the law's local slope; 0 disables it.",
    "identification.time_constant": "Time constant of the blend to the identified law and of "
    "the reference following [s] (default 0.3).",
    "identification.search_rate": "Speed at which the reference moves into the surface while "
    "no force is seen, before trust [m/s]; 0 disables the search.",
    "identification.law": '`"position"` (reference penetration + feed-forward), `"force"` '
    '(stiff contacts: feed-forward of f_d plus PI on the force error) or `"auto"`.',
    "identification.auto_ratio": 'With model = "auto": the richer basis takes over once its '
    "residual is below this fraction of the affine fit's (default 0.8).",
    "plant": "How the simulated arm differs from the URDF (the controller never sees it).",
    "calibration": "Settings of the free-space calibration (`task.calibrate = true`).",
    "task.calibrate": "Run a free-space calibration of the arm's own parameters (gravity, "
    "payload, joint friction) before the task; the controller then uses the identified model.",
    "plant.link_mass_scale": "Link name -> factor on its mass and rotational inertia (about "
    "its centre of mass) in the simulated arm.",
    "plant.payload": "A rigid payload fixed to the contact frame of the simulated arm.",
    "plant.joint_friction": "Joint friction of the simulated arm.",
    "plant.payload.mass": "Payload mass [kg].",
    "plant.payload.com": "Payload centre of mass in the contact frame [m] (default the origin).",
    "plant.payload.inertia": "Payload rotational inertia about its centre of mass [kg m^2]: 3 "
    "diagonal values or 9 (row-major); default zero (a point mass).",
    "plant.joint_friction.coulomb": "Coulomb friction [N m or N], one value or one per joint.",
    "plant.joint_friction.viscous": "Viscous friction [N m s/rad or N s/m], one value or one "
    "per joint.",
    "plant.joint_friction.v_eps": "Velocity scale of the smooth Coulomb term [rad/s] "
    "(default 0.01).",
    "calibration.duration": "Excitation time [s] (default 5).",
    "calibration.amplitude": "Largest joint excursion from the start pose [rad or m] (default "
    "0.3; reduced to stay inside the joint limits).",
    "calibration.bandwidth": "Natural frequency of the excitation's tracking loop [rad/s] "
    "(default 20).",
    "calibration.ridge": "Relative ridge weight toward the URDF's parameters (default 1e-8).",
    "calibration.friction": "Also identify joint friction, Coulomb and viscous per joint "
    "(default true).",
    "calibration.smoothing": "Moving-average window on regressor and torque for noisy "
    "measurements [s] (default 0.02; 0: none).",
    "controller.rho_gain_max": "Bound on the scalar rho of the rho r term [N m s/rad] (default "
    "lambda_min(K) / 2 for arms other than the paper's; inf: none).",
    "simulation.check": "Run the stability check of the sampled loop before the run "
    "(default true; see `ttcaf-pin check`).",
    "robot.model": "Bundled or example-robot-data name (see `ttcaf-pin robots`); "
    "give exactly one of `model` and `urdf`.",
    "robot.urdf": "Path of a URDF file, relative to the scenario file.",
    "robot.package_dirs": "Folders that hold the `package://` packages of the URDF "
    "(the parent of each package folder), relative to the scenario file.",
    "robot.frame": "The contact frame (a Pinocchio frame; `ttcaf-pin frames ROBOT` lists them); "
    "default the robot's known contact frame.",
    "robot.gravity": "Gravity [m/s^2], world axes; default the robot's (9.8 for planar-2link, "
    "9.81 otherwise).",
    "robot.q0": "Initial joint values, one per degree of freedom [rad or m] (continuous joints "
    "too); default: inverse kinematics onto the path start.",
    "robot.seed": "Seed of the inverse kinematics onto the path start, one value per degree of "
    "freedom [rad or m]; default the robot's posture (several seeds are tried). Apart from "
    "`q0`, the initial state.",
    "robot.locked_joints": "Joints held at their neutral value; default: the joints that do not "
    "move the contact frame (gripper fingers).",
    "surface.point": "A point of the plane, or of the cylinder's axis [m], world axes.",
    "surface.normal": "Outward normal (towards the robot); any non-zero vector, normalised.",
    "environment.model": "Contact law: a registered name (`spring`, `kelvin-voigt`, "
    "`hunt-crossley`, ...) or an import path `package.module:Class`.",
    "environment.stiffness": "Stiffness k [N/m, or N/m^exponent for hunt-crossley].",
    "environment.damping": "Damping [N s/m for kelvin-voigt, s/m for hunt-crossley].",
    "environment.exponent": "Hunt-Crossley exponent n (1.5 for a sphere on a plane).",
    "environment.friction": "Coulomb friction coefficient mu (0: no friction).",
    "environment.friction_viscous": "Viscous friction b_t [N s/m].",
    "environment.friction_v_eps": "Regularisation speed of the Coulomb term [m/s] (default 1e-3).",
    "task.start": "Path start on the surface [m], world axes.",
    "task.end": "Path end [m]: p(t) = start + (end - start)(1 - cos(2 pi t / period)) / 2.",
    "task.period": "Period of the back-and-forth path [s].",
    "task.orientation": 'Tool orientation along the path: `"normal"` (default: the tool axis '
    'points into the surface), `"keep"` (the orientation at the initial state), a 3x3 '
    "rotation matrix (9 numbers, row-major) or roll-pitch-yaw [rad].",
    "task.tool_axis": "Approach axis of the contact frame, in that frame (default per arm; see "
    "the any-arm page).",
    "task.approach": "Start this far off the surface [m] and move in along the normal, detect "
    "contact from the estimate, ramp the force, then track (0: start in contact).",
    "task.approach_speed": "Cruise speed of the approach [m/s] (default min(0.05, approach / "
    "0.5 s)).",
    "task.contact_speed": "Speed at which the tool creeps into the surface [m/s] (default from "
    "the believed stiffness and the arm's inertia along the normal).",
    "task.contact_threshold": "Estimated normal force that counts as contact [N] (default "
    "0.2 f_d(0)).",
    "task.ramp_time": "Longest duration of the force ramp after contact [s] (default 0.5).",
    "task.force": "Desired normal force f_d(t) = offset + amplitude sin(2 pi frequency t).",
    "task.force.offset": "Mean desired force [N] (>= |amplitude|).",
    "task.force.amplitude": "Amplitude of the desired force [N] (default 0).",
    "task.force.frequency": "Frequency of the desired force [Hz] (default 0).",
    "controller.type": "A registered controller (`ttcaf`, `no-force`, `sensor`, `spr`, `ttc`, "
    "`ttca`, `ttcaf-fb`, ...) or an import path `package.module:Class`; default `ttcaf`.",
    "controller.nominal_stiffness": "The controller's belief k_nominal [N/m]: a linear law "
    "that replaces the true one when the reference penetration is computed (default: the "
    "true model).",
    "controller.K": "Gain K [N m s/rad]: one value or one per degree of freedom (diagonal).",
    "controller.Lambda": "Gain Lambda [1/s]: one value or one per degree of freedom (diagonal).",
    "controller.K_delta": "Weight K_Delta of the rho term: one value or three (diagonal).",
    "controller.kappa": "Default-gain scale: K = kappa M(q0) [1/s] (default 50).",
    "controller.lam": "Default-gain scale: Lambda = lam I [1/s] (default 10).",
    "controller.rho": "Use the rho r term of the paper (default true for ttcaf).",
    "controller.rho_max": "Saturation of |rho r| [N m].",
    "controller.rho_r_min": "rho r is off below this |r| [rad/s].",
    "controller.rho_bound_force_error": "Also bound |rho r| by |J^T (f_d - f_hat)| (default true).",
    "controller.W": "Bound W of the rho term [N m rad/s] (default 0).",
    "controller.k_f": "Outer force-loop gain [1/s] (spr, ttc, ttca, ttcaf-fb).",
    "controller.gamma": "Compliance adaptation gain of ttca.",
    "controller.c0_scale": "Nominal compliance c0 as a multiple of 1 / k_nominal (default 1).",
    "controller.loop": "Outer force loop (`spr`, `ttc` or `ttca`) added to any controller.",
    "estimator.type": "A registered estimator (`fuzzy`, `momentum`, `sensor`, `none`, ...) or "
    "an import path `package.module:Class`; default: the controller's.",
    "simulation.control_rate": "Controller sampling rate [Hz] (zero-order hold; default 1000).",
    "simulation.integrator": "Plant integrator: `rk4` (default) or `semi-implicit-euler`.",
    "simulation.substeps": 'Plant steps per control period, or "auto" (default: from the '
    "contact stiffness).",
    "simulation.seed": "Seed of the measurement noise (default 0).",
    "simulation.q_noise": "Standard deviation of the noise on measured q [rad or m].",
    "simulation.v_noise": "Standard deviation of the noise on measured v [rad/s or m/s].",
    "simulation.measurement": "`exact` (default) or `realistic`: what a real robot's sensors give "
    "(velocity lag 5 ms and noise, position quantisation, repeated and lost samples; defaults "
    "measured on a real Panda, `ttcaf_pin.realdata.measurement`).",
    "robot.calibration": "A `calibration.npz` written by `ttcaf-pin calibrate` (relative to this "
    "file): the controller uses its identified dynamics and joint friction.",
    "simulation.max_speed": "A joint speed above this is a divergence [rad/s] (default 10x the "
    "largest URDF velocity limit).",
    "simulation.max_position_error": "A contact point farther than this from its reference is "
    "a divergence [m] (default 0.5).",
    "simulation.log_every": "Keep every N-th control sample in the log (default 1: all); the "
    "loop still runs every sample. Bounds the memory of long runs.",
    "simulation.engine": 'Plant engine: `"pinocchio"` (default, the library\'s own plant) or '
    '`"mujoco"` (extra `ttcaf-pin[mujoco]`; see the MuJoCo page).',
    "simulation.mujoco_contact": 'MuJoCo\'s contact: `"calibrated"` (default: soft contact '
    'matched to the contact law), `"native"` (the `mujoco_*` keys) or `"law"` (the '
    "contact law applied as a force).",
    "simulation.mujoco_solref": 'MuJoCo `solref` (2 numbers) for `mujoco_contact = "native"`.',
    "simulation.mujoco_solimp": 'MuJoCo `solimp` (5 numbers) for `mujoco_contact = "native"`.',
    "simulation.mujoco_friction": "MuJoCo geom `friction` (1 to 5 numbers) for "
    '`mujoco_contact = "native"`.',
    "simulation.mujoco_condim": 'MuJoCo `condim` (1, 3, 4 or 6) for `mujoco_contact = "native"`.',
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
                _validate(val, file, sub, open_keys=sub in _OPEN_SECTIONS)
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

# The plant engine (issue 13): MuJoCo instead of the library's own plant.
SCHEMA["simulation"].update(
    {
        "engine": (_STR, False, None),  # "pinocchio" | "mujoco"
        "mujoco_contact": (_STR, False, None),  # "calibrated" | "native" | "law"
        "mujoco_solref": (_NUMS, False, None),
        "mujoco_solimp": (_NUMS, False, None),
        "mujoco_friction": (_NUMS, False, None),
        "mujoco_condim": (_INT, False, None),
    }
)

# --- how the joint reference is computed (issue 14) --------------------------
SCHEMA["task"]["reference"] = (_STR, False, None)  # one of reference.REFERENCE_MODES
KEY_DOCS["task.reference"] = (
    'The joint reference: `"planned"` (solved for every sample before the first step), '
    '`"streaming"` (solved sample by sample during the run: starts at once, memory does not '
    'grow with duration) or `"auto"` (default: planned up to 60 001 samples, 60 s at 1 kHz, '
    "streaming beyond). Streaming adds one inverse-kinematics sample to every control step, "
    "finds an unreachable point only when the run gets there, and the pre-run check "
    "(`simulation.check`) still walks the whole path once."
)

# The compiled hot path (issue 16): who runs the closed loop.
SCHEMA["simulation"]["backend"] = (_STR, False, None)  # "auto" | "native" | "python"
KEY_DOCS["simulation.backend"] = (
    'Who runs the closed loop: `"auto"` (default: the compiled loop when it covers the run, '
    'else Python), `"native"` (the compiled loop, or an error naming what it does not cover) '
    'or `"python"` (the reference loop). `metrics.json` records `backend` and `backend_reason`.'
)

# --- plant error and calibration (the simulated arm is not the URDF) -------
SCHEMA[""]["plant"] = ("table", False, None)
SCHEMA[""]["calibration"] = ("table", False, None)
SCHEMA["task"]["calibrate"] = (_BOOL, False, None)
SCHEMA["plant"] = {
    "link_mass_scale": ("table", False, None),  # {link name: factor}, checked in check()
    "payload": ("table", False, None),
    "joint_friction": ("table", False, None),
}
SCHEMA["plant.payload"] = {
    "mass": (_NUM, True, _POS),
    "com": (_VEC3, False, None),
    "inertia": (_NUMS, False, None),
}
SCHEMA["plant.joint_friction"] = {
    "coulomb": (_NUMS, False, None),
    "viscous": (_NUMS, False, None),
    "v_eps": (_NUM, False, _POS),
}
SCHEMA["calibration"] = {
    "duration": (_NUM, False, _POS),
    "amplitude": (_NUM, False, _POS),
    "bandwidth": (_NUM, False, _POS),
    "ridge": (_NUM, False, _NONNEG),
    "friction": (_BOOL, False, None),
    "smoothing": (_NUM, False, _NONNEG),
}
# ---- [belief] and [identification] (issue 11): what the controller is told, and
# the online identification of the contact law. Each [belief] key defaults to the
# truth ([surface] / [environment]); controller.nominal_stiffness keeps its meaning
# (a linear belief of that stiffness) and cannot be combined with belief.model.
SCHEMA["belief"] = {
    "point": (_VEC3, False, None),
    "normal": (_VEC3, False, None),
    "model": (_STR, False, None),
    "stiffness": (_NUM, False, _POS),
    "damping": (_NUM, False, _NONNEG),
    "exponent": (_NUM, False, _POS),
}
SCHEMA["identification"] = {
    "model": (_STR, False, None),
    "source": (_STR, False, None),
    "forgetting": (_NUM, False, _POS),
    "gain": (_NUM, False, _POS),
    "prior_weight": (_NUM, False, _NONNEG),
    "trust_samples": (_INT, False, _POS),
    "trust_tolerance": (_NUM, False, _POS),
    "outlier_sigma": (_NUM, False, _POS),
    "stiffness_bounds": (_NUMS, False, None),
    "feedforward": (_STR, False, None),
    "k_i": (_NUM, False, _NONNEG),
    "time_constant": (_NUM, False, _POS),
    "search_rate": (_NUM, False, _NONNEG),
    "law": (_STR, False, None),
    "auto_ratio": (_NUM, False, _POS),
    "bandwidth": (_NUM, False, _POS),
}
# on a robot (issue 24): [hardware] and the tool offset (ttcaf_pin.hardware)
SCHEMA[""]["hardware"] = ("table", False, None)
SCHEMA["robot"]["tool_offset"] = (_VEC3, False, None)
SCHEMA["robot"]["armature"] = (_NUMS, False, None)
SCHEMA["hardware"] = {
    "backend": (_STR, False, None),
    "address": (_STR, False, None),
    "torque_rate_limit": (_NUM, False, _POS),
    "force_limit": (_NUM, False, _POS),
    "speed_limit": (_NUM, False, _POS),
    "move_speed": (_NUM, False, _POS),
    "timeout": (_NUM, False, _POS),
    "command_delay": (_INT, False, _NONNEG),
}
KEY_DOCS.update({
    "hardware": "Run on a robot instead of the simulator (see the On a robot page); [surface] "
    "and [environment] are then beliefs.",
    "hardware.backend": 'Robot backend: `"franka"` (pylibfranka, extra `ttcaf-pin[franka]`).',
    "hardware.address": "The robot's address (default 127.0.0.1).",
    "hardware.torque_rate_limit": "Clamp of the commanded torque's rate [N m/s] (default 1000; "
    "the robot's own limit if smaller).",
    "hardware.force_limit": "Stop when the estimated contact force exceeds this [N] "
    "(default 30).",
    "hardware.speed_limit": "Stop when a joint is faster than this [rad/s] (default half of "
    "each joint's URDF velocity limit).",
    "hardware.move_speed": "Peak joint speed of the move to the task's start [rad/s] (default "
    "a tenth of the smallest URDF velocity limit).",
    "hardware.timeout": "Stop after this long without a usable sample [s] (default 0.05).",
    "hardware.command_delay": "Samples between a state and the period its torque acts over, "
    "for the momentum observer (default the backend's: 1 for a Franka).",
    "robot.armature": "Rotor inertia reflected at each joint [kg m^2 or kg]: one value or one "
    "per degree of freedom (a URDF has none; default the model's).",
    "robot.tool_offset": "The contact point in `robot.frame` [m] (a tool without a URDF "
    "frame; default [0, 0, 0]).",
})  # fmt: skip
#: Controllers that use an identifier (the others ignore [identification]).
IDENTIFIED_CONTROLLERS = ("ttcaf", "ttcaf-fb", "ttc", "ttca", "spr")


#: Sections whose keys beyond :data:`SCHEMA` are parameters of the class they
#: name (``environment.model``, ``estimator.type``, ``controller.type``).
_OPEN_SECTIONS = ("environment", "estimator", "controller")

#: Controller constructor parameters a scenario file cannot set directly
#: (they are built from other keys and sections).
_CONTROLLER_RESERVED = ("robot", "task", "trajectory", "estimator", "gains", "force_loop")


def _law_kwargs(cls, estimator, gains, asked: str | None) -> dict | str:
    """``estimator=`` and ``gains=`` for the controller class, those it takes; a
    message (str) when the scenario names an estimator the class cannot take."""
    valid = init_params(cls)
    if "estimator" not in valid and asked:
        return f"controller {cls.name!r} takes no estimator; remove [estimator] type = {asked!r}"
    out = {"estimator": estimator, "gains": gains}
    return {k: v for k, v in out.items() if k in valid}


def _kwargs_for(cls, params: dict, section: str, file, also=(), skip=()) -> dict:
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


class ScenarioUnreachablePath(ScenarioError, UnreachablePath):
    """An :class:`UnreachablePath` found while building a scenario (names the key and file)."""


class ScenarioURDFError(ScenarioError, URDFError):
    """A :class:`URDFError` found while building a scenario (names the key and file)."""


_WRAPPED = {UnreachablePath: ScenarioUnreachablePath, URDFError: ScenarioURDFError}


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
    plant: dict = field(default_factory=dict)  # plant error (the controller never sees it)
    calibration: dict = field(default_factory=dict)  # options of [task] calibrate
    file: str | None = None  # where it came from (for error messages and relative paths)
    belief: dict = field(default_factory=dict)  # [belief]: what the controller is told
    identification: dict | None = None  # [identification]; None: default (see build)
    hardware: dict = field(default_factory=dict)  # [hardware]: run on a robot (issue 24)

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
            plant=d.get("plant", {}),
            calibration=d.get("calibration", {}),
            file=file,
            belief=d.get("belief", {}),
            identification=d.get("identification"),
            hardware=d.get("hardware", {}),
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
        for k in ("plant", "calibration"):
            if getattr(self, k):
                out[k] = copy.deepcopy(getattr(self, k))
        if self.belief:
            out["belief"] = copy.deepcopy(self.belief)
        if self.identification is not None:
            out["identification"] = copy.deepcopy(self.identification)
        if self.hardware:
            out["hardware"] = copy.deepcopy(self.hardware)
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
        if "model" in r and "urdf" in r or not (self.hardware or "model" in r or "urdf" in r):
            raise self._err("give exactly one of robot.model or robot.urdf", "robot.model")
        ctype = self.controller.get("type", "ttcaf")
        ccls = self._resolve(CONTROLLERS, ctype, "controller.type")
        etype = self.estimator.get("type")
        if etype is not None:
            self._resolve(ESTIMATORS, etype, "estimator.type")
        self._resolve(CONTACT_MODELS, self.environment.get("model", "spring"), "environment.model")
        integ = self.simulation.get("integrator", "rk4")
        if integ not in INTEGRATORS:
            raise self._err(f"unknown integrator {integ!r}; valid: {', '.join(INTEGRATORS)}",
                            "simulation.integrator")  # fmt: skip
        self._check_engine()
        backend = self.simulation.get("backend", "auto")
        if backend not in BACKENDS:
            raise self._err(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}",
                            "simulation.backend")  # fmt: skip
        if self.surface.get("shape", "plane") == "plane":
            for k in ("point", "normal"):
                if k not in self.surface:
                    raise self._err("missing required key", f"surface.{k}")
            n = np.asarray(self.surface["normal"])
            if np.linalg.norm(n) < 1e-12:
                raise self._err("the surface normal must not be zero", "surface.normal")
        if "tool_axis" in self.task and np.linalg.norm(self.task["tool_axis"]) < 1e-12:
            raise self._err("the tool axis must not be zero", "task.tool_axis")
        fo = self.task["force"]
        try:
            force_from_table(fo)
        except KeyedError as exc:
            raise self._err(str(exc), exc.key) from None
        if self.task.get("path", "line") == "line":
            for k in ("start", "end", "period"):
                if k not in self.task:
                    raise self._err("missing required key", f"task.{k}")
        if "offset" in fo and fo["offset"] - abs(fo.get("amplitude", 0.0)) < 0:
            raise self._err(
                "offset - |amplitude| < 0: the desired force would pull", "task.force.amplitude"
            )
        if self.task.get("reference", "auto") not in REFERENCE_MODES:
            raise self._err(f"unknown reference mode {self.task['reference']!r}; valid: "
                            f"{', '.join(REFERENCE_MODES)}", "task.reference")  # fmt: skip
        if self.window is not None:
            w = self.window
            if len(w) != 2 or not (0 <= w[0] < w[1] <= self.duration):
                raise self._err(f"window must be [t0, t1] with 0 <= t0 < t1 <= duration, got {w}",
                                "window")  # fmt: skip
        est = self._resolve(ESTIMATORS, etype or ccls.default_estimator, "estimator.type")
        _kwargs_for(est, {k: v for k, v in self.estimator.items() if k != "type"}, "estimator",
                    self.file)  # fmt: skip
        _kwargs_for(ccls, self._controller_params(), "controller", self.file,
                    also=SCHEMA["controller"], skip=_CONTROLLER_RESERVED)  # fmt: skip
        self._contact_model()  # parameter names and values
        self._check_identification()
        self._plant_error()  # plant error values (link names need the robot: build)
        self._calibration_config()

    def _plant_error(self):
        """The :class:`~ttcaf_pin.plant_model.PlantError` of ``[plant]`` (``None`` if empty)."""
        pl = self.plant
        if not pl:
            return None
        scales = pl.get("link_mass_scale", {})
        for name, val in scales.items():
            if (
                isinstance(val, bool)
                or not isinstance(val, int | float)
                or not (math.isfinite(val) and val > 0)
            ):
                raise self._err(f"expected a factor > 0, got {val!r}",
                                f"plant.link_mass_scale.{name}")  # fmt: skip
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
            raise self._err(str(exc), "plant.payload") from None
        for k in ("coulomb", "viscous"):
            if any(x < 0 for x in fr.get(k, [])):
                raise self._err("must be >= 0", f"plant.joint_friction.{k}")
        return PlantError(
            link_mass_scale={k: float(v) for k, v in scales.items()},
            payload=payload,
            coulomb=fr.get("coulomb", 0.0),
            viscous=fr.get("viscous", 0.0),
            v_eps=fr.get("v_eps", FRICTION_V_EPS),
        )

    def _calibration_config(self) -> CalibrationConfig:
        try:
            return CalibrationConfig(**self.calibration)
        except ConfigurationError as exc:
            raise self._err(str(exc), "calibration") from None

    def _resolve(self, registry: Registry, name: str, key: str) -> type:
        """The class of a registered name or import path, or a ScenarioError naming ``key``.

        For an import path (``"module:Class"``) the scenario file's folder and the
        working directory are put on ``sys.path`` (appended, when missing) first: a
        plug-in next to the file imports without ``PYTHONPATH``."""
        if isinstance(name, str) and ":" in name:
            from .registry import extend_import_path

            here = [os.path.dirname(os.path.abspath(self.file))] if self.file else []
            extend_import_path([*here, os.getcwd()])
        try:
            return registry[name]
        except TTCAFError as exc:
            raise self._err(str(exc), key) from None

    def _controller_params(self) -> dict:
        """``[controller]`` keys that are not in :data:`SCHEMA`: constructor parameters
        of the controller class (a registered user controller takes its own)."""
        return {k: v for k, v in self.controller.items() if k not in SCHEMA["controller"]}

    def _check_engine(self) -> None:
        s = self.simulation
        engine = s.get("engine", "pinocchio")
        if engine not in ENGINES:
            raise self._err(f"unknown engine {engine!r}; valid: {', '.join(ENGINES)}",
                            "simulation.engine")  # fmt: skip
        mode = s.get("mujoco_contact", "calibrated")
        for k in ("mujoco_solref", "mujoco_solimp", "mujoco_friction", "mujoco_condim"):
            if k in s and (engine != "mujoco" or mode != "native"):
                raise self._err(
                    'is used only with engine = "mujoco" and mujoco_contact = "native" '
                    f"(here engine = {engine!r}, mujoco_contact = {mode!r})",
                    f"simulation.{k}",
                )
        try:
            SimulationConfig(duration=1.0, **self._engine_kwargs())
        except ConfigurationError as exc:
            key = next((k for k in s if k.startswith("mujoco_") and k in str(exc)), "engine")
            raise self._err(str(exc), f"simulation.{key}") from None

    def _engine_kwargs(self) -> dict:
        s = self.simulation
        keys = ("engine", "mujoco_contact", "mujoco_solref", "mujoco_solimp", "mujoco_friction",
                "mujoco_condim")  # fmt: skip
        return {k: s[k] for k in keys if k in s}

    # ------------------------------------------------------------ building
    def resolve_path(self, p: str) -> str:
        """A path of the file (``robot.urdf``, ...) resolved against the file's folder."""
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
        cls = self._resolve(CONTACT_MODELS, name, "environment.model")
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

    # ------------------------------------------- belief and identification
    def _check_identification(self) -> None:
        b = self.belief
        if b:
            if "model" in b and b["model"] not in CONTACT_MODELS:
                raise self._err(
                    f"unknown contact model {b['model']!r}; valid: {', '.join(CONTACT_MODELS)}",
                    "belief.model",
                )
            if "nominal_stiffness" in self.controller and any(
                k in b for k in ("model", "stiffness", "damping", "exponent")
            ):
                raise self._err(
                    "give the believed law either as controller.nominal_stiffness or in "
                    "[belief], not both",
                    "controller.nominal_stiffness",
                )
            if "normal" in b and np.linalg.norm(np.asarray(b["normal"])) < 1e-12:
                raise self._err("the believed normal must not be zero", "belief.normal")
            self._belief_model(self._contact_model())
        idt = self.identification_settings()
        name = idt.get("model", "none")
        if name not in IDENTIFIERS:
            raise self._err(
                f"unknown identification model {name!r}; valid: {', '.join(IDENTIFIERS)}",
                "identification.model",
            )
        if name == "track" and self.surface.get("shape", "plane") != "plane":
            raise self._err(
                'model = "track" follows the position of a plane only (it measures along one '
                "believed normal; on a curved surface the force would not hold)",
                "identification.model",
            )
        kw = {k: v for k, v in idt.items() if k != "model"}
        _kwargs_for(IDENTIFIERS[name], kw, "identification", self.file)
        try:
            make_identifier(name, **kw)
        except ConfigurationError as exc:
            raise self._err(str(exc), "identification") from None

    def identification_settings(self) -> dict:
        """The ``[identification]`` table in use.

        Default (no table): ``model = "track"`` on a moving plane (``[surface.motion]``),
        ``model = "auto"`` when the scenario has a ``[belief]``
        table and its controller uses a contact law (TTCAF, TTC, TTCA, SPR,
        TTCAF-fb): a scenario that says the controller is told something other
        than the truth gets the identification that corrects it. Otherwise
        ``"none"``: the paper preset and every scenario without a belief run the
        paper's law unchanged.
        """
        if self.identification is not None:
            return dict(self.identification)
        ctype = self.controller.get("type", "ttcaf")
        flat = self.surface.get("shape", "plane") == "plane"
        if "motion" in self.surface and flat and ctype in IDENTIFIED_CONTROLLERS:
            return {"model": "track"}  # the untold motion: track the surface (ttcaf_pin.tracking)
        if self.belief and ctype in IDENTIFIED_CONTROLLERS:
            return {"model": "auto"}
        return {"model": "none"}

    def _belief_model(self, contact):
        """The believed contact law: [belief] keys over the truth's, or nominal_stiffness."""
        c, b = self.controller, self.belief
        if "nominal_stiffness" in c:
            return self._contact_model(c["nominal_stiffness"])
        keys = ("model", "stiffness", "damping", "exponent")
        if not any(k in b for k in keys):
            return contact
        env = dict(self.environment)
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
            raise self._err(f"believed contact law: {exc}", "belief") from None

    def _moving(self, surface, robot, q=None):
        """The true surface of ``[surface.motion]`` (refused when the arm cannot follow it)."""
        from .surfaces.motion import check_motion, motion_from_table, motion_limits

        try:
            moving = motion_from_table(surface, self.surface["motion"])
            if self.simulation.get("engine", "pinocchio") != "pinocchio":
                raise ConfigurationError(
                    'surface.motion: a moving surface runs on engine = "pinocchio" only'
                )
            if q is not None:
                check_motion(moving, *motion_limits(robot, q, moving))
        except ConfigurationError as exc:
            msg = str(exc)
            key, _, rest = msg.partition(": ")
            if not key.startswith("surface.motion"):
                key, rest = "surface.motion", msg
            raise self._err(rest, key) from None
        return moving

    def _belief_plane(self, plane):
        b = self.belief
        if "point" not in b and "normal" not in b:
            return plane
        if self.surface.get("shape", "plane") != "plane":
            raise self._err("a believed point/normal needs a plane surface", "belief.point")
        try:
            n = np.asarray(b.get("normal", self.surface["normal"]), dtype=float)
            return Plane(b.get("point", self.surface["point"]), n / np.linalg.norm(n))
        except ConfigurationError as exc:
            raise self._err(str(exc), "belief.normal") from None

    def build(self, *, progress: bool = False, on_note=None) -> dict:
        """Build every object the run needs. Returns a dict with ``robot``,
        ``plane``, ``contact``, ``belief``, ``task``, ``trajectory``,
        ``controller``, ``config``, ``q0``.

        Before the reference is planned, the memory of the run is estimated
        and a run above the limit is refused (:class:`ResourceLimit`, naming
        the limit and how to get under it). ``on_note(message)`` receives a
        rough time estimate when the run looks long (over a minute);
        ``progress`` shows a bar while planning (on a terminal).
        """
        r = self.robot
        try:
            robot = load_robot(
                r["model"] if "model" in r else self.resolve_path(r["urdf"]),
                r.get("frame"),
                package_dirs=[self.resolve_path(p) for p in r.get("package_dirs", [])],
                locked_joints=r.get("locked_joints"),
                gravity=r.get("gravity"),
                tool_axis=self.task.get("tool_axis"),
            )
        except TTCAFError as exc:
            key = "robot.frame" if "frame" in str(exc).split(" ")[:2] else (
                "robot.model" if "model" in r else "robot.urdf")  # fmt: skip
            if isinstance(exc, UnknownName) and exc.kind == "joint":
                key = "robot.locked_joints"
            raise self._err(str(exc), key, exc) from None
        if "tool_offset" in r:
            from .hardware.tool import with_tool_offset

            robot = with_tool_offset(robot, r["tool_offset"])
        if "armature" in r:
            arm = np.asarray(r["armature"], dtype=float)
            if arm.size not in (1, robot.nv) or np.any(arm < 0):
                raise self._err(f"armature: one value or {robot.nv} (one per degree of freedom),"
                                f" all >= 0, got {r['armature']}", "robot.armature")  # fmt: skip
            robot.model.armature[:] = arm
        t = self.task
        try:
            path = path_from_table(t)
            static = {k: v for k, v in self.surface.items() if k != "motion"}
            surface = surface_from_table(static, self.resolve_path)
            surface = surface.with_nominal(path.position(0.0))
            force = force_from_table(t["force"])
        except KeyedError as exc:
            raise self._err(str(exc), exc.key) from None
        if self.simulation.get("engine", "pinocchio") == "mujoco":  # before any planning
            from .mujoco_surfaces import check_surface

            try:
                check_surface(surface)
            except ConfigurationError as exc:
                key = "surface.file" if "file" in self.surface else "surface.shape"
                raise self._err(str(exc), key) from None
        # the truth the plant sees (a Plane, or any Surface; moving with [surface.motion],
        # which the controller is not told: the task is built on the surface at rest)
        plane = surface if "motion" not in self.surface else self._moving(surface, robot)
        contact = self._contact_model()
        belief = self._belief_model(contact)
        task = surface_task(self, surface, path, force, belief, robot)
        s = self.simulation
        try:
            config = SimulationConfig(
                duration=self.duration,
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
                **self._engine_kwargs(),
            )
        except ConfigurationError as exc:
            raise self._err(str(exc), "simulation") from None
        est = preflight.estimate_run(
            self.duration, config.control_rate, robot.nq, robot.nv, config.log_every
        )
        ref_mode = self.reference_mode(est.samples)
        if ref_mode == "streaming":  # a few samples in memory, whatever the duration
            est = dataclasses.replace(est, reference_bytes=0.0)
        try:
            preflight.check_memory(est, robot.nq, robot.nv, config.log_every)
        except ResourceLimit as exc:
            raise ScenarioError(str(exc), key="duration", file=self.file) from None
        if on_note is not None and ref_mode == "planned":
            t_plan, _ = preflight.estimate_seconds(robot, est.samples)
            if t_plan > 60.0:
                on_note(
                    f"planning the reference: {est.samples:,} samples, about "
                    f"{t_plan / 60:.2g} min (rough)"
                )
        q0, q_plan, R_target = self._start(robot, task)
        if plane is not surface:  # a moving surface: can the arm follow it from there?
            self._moving(surface, robot, q_plan)
        planned = ref_mode == "planned"
        bar = preflight.progress_bar(est.samples, "planning", progress) if planned else None
        try:
            traj = joint_reference(
                robot,
                task,
                self.duration,
                config.control_rate,
                q_plan,
                mode=ref_mode,
                R_target=R_target,
                progress=None if bar is None else bar.update_to,
                # the compiled planner unless the run asks for the Python path
                backend="python" if config.backend == "python" else "auto",
            )
        except TTCAFError as exc:
            r = self.robot  # the seed _start used (seed, else q0, else the posture)
            seed = (
                robot.q_from_angles(r["seed"] if "seed" in r else r["q0"])
                if {"seed", "q0"} & set(r)
                else None
            )
            advice = reach_hints.orientation_advice(
                robot, task, self.task.get("orientation", "normal"), seed, self.duration
            )
            if advice is None:
                raise self._err(str(exc), "task", exc) from None
            raise self._err(f"{exc}; {advice}", "task.orientation", exc) from None
        finally:
            if bar is not None:
                bar.close()
        ref, q0 = self._approach(robot, task, traj, q0)
        controller = self._controller(robot, ref, traj, q0)
        # the simulated arm (never given to the controller)
        perr = self._plant_error()
        plant_model, friction = None, None
        if perr is not None:
            try:
                plant_model = perr.model(robot)
                friction = perr.friction(robot.nv)
            except TTCAFError as exc:
                raise self._err(str(exc), "plant") from None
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
            plant_error=perr,
            plant_model=plant_model,
            friction=friction,
        )

    def reference_mode(self, samples: int) -> str:
        """``"planned"`` or ``"streaming"``: ``task.reference``, with ``"auto"`` resolved
        for a run of ``samples`` control samples (:func:`~ttcaf_pin.reference.joint_reference`)."""
        mode = self.task.get("reference", "auto")
        if mode == "auto":
            return "planned" if samples <= AUTO_PLANNED_SAMPLES else "streaming"
        return mode

    def _controller(self, robot, task, traj, q0, model_robot=None, joint_friction=None):
        """The controller; ``model_robot`` (default ``robot``) is the dynamic model it uses.

        Gains always come from the URDF ``robot``, so that a calibrated and an
        uncalibrated run differ by the model only.
        """
        c = self.controller
        gains = self._gains(robot, q0, task)
        est_params = {k: v for k, v in self.estimator.items() if k != "type"}
        ctype = c.get("type", "ttcaf")
        cls = CONTROLLERS[ctype]
        etype = self.estimator.get("type") or cls.default_estimator
        try:
            estimator = make_estimator(etype, **est_params)
        except ConfigurationError as exc:
            raise self._err(str(exc), "estimator") from None
        from .realdata.probe import probed_estimator  # the gain from the measured noise

        estimator = probed_estimator(
            estimator, self.simulation.get("measurement", "exact"), task, self.duration
        )
        # a controller on the bare protocol may take neither an estimator nor gains
        law_kw = _law_kwargs(cls, estimator, gains, self.estimator.get("type"))
        if isinstance(law_kw, str):
            raise self._err(law_kw, "estimator.type")
        loop_kw = {k: c[k] for k in ("k_f", "gamma", "c0_scale", "loop") if k in c}
        if joint_friction is not None:
            loop_kw["joint_friction"] = joint_friction
        idt = self.identification_settings()
        identifier = None
        if idt.get("model", "none") != "none" and ctype in IDENTIFIED_CONTROLLERS:
            try:
                identifier = make_identifier(
                    idt["model"], **{k: v for k, v in idt.items() if k != "model"}
                )
            except ConfigurationError as exc:
                raise self._err(str(exc), "identification") from None
            loop_kw["identifier"] = identifier
        try:
            return make_controller(
                ctype,
                model_robot or robot,
                task,
                traj,
                **law_kw,
                **loop_kw,
                **self._controller_params(),
            )
        except ConfigurationError as exc:
            raise self._err(str(exc), "identification" if identifier else "controller") from None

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
            raise self._err(msg, key, exc) from None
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

    def _gains(self, robot, q0, task=None) -> Gains:
        c = self.controller
        over = {}
        for k in ("K", "Lambda", "K_delta"):
            if k in c:
                over[k] = c[k] if len(c[k]) > 1 else c[k][0]
        for k in ("rho", "rho_max", "rho_r_min", "W", "rho_bound_force_error", "rho_gain_max"):
            if k in c:
                over[k] = c[k]
        scale = {k: c[k] for k in ("kappa", "lam") if k in c}
        identified = self.identification_settings().get("model", "none") != "none"
        if task is not None and "lam" not in c and "Lambda" not in c and not identified:
            # lam follows the believed contact stiffness (Gains.default_for); an
            # identified stiff-contact law sizes its own gains on the inner law
            b = task.belief
            scale.update(stiffness=b.stiffness(b.penetration_for(task.force.max)),
                         normal=task.plane.normal)  # fmt: skip
        try:
            dt = 1.0 / self.simulation.get("control_rate", 1000.0)
            return Gains.default_for(robot, q0, dt=dt, **scale, **over)
        except ConfigurationError as exc:
            raise self._err(str(exc), "controller") from None

    def user_gains(self) -> set[str]:
        """Dotted keys of the gains this scenario sets (the check refuses, never lowers, them)."""
        out = {"estimator.gain"} if {"gain", "gain_ratio"} & set(self.estimator) else set()
        out |= {f"controller.{k}" for k in ("K", "kappa", "k_f", "gamma") if k in self.controller}
        return out

    def check_built(self, built: dict, *, auto_lower: bool = True, inner: bool = True):
        """The pre-run check of :mod:`ttcaf_pin.check` on objects of :meth:`build`."""
        from .check import check_built

        return check_built(built, self.duration, user_set=self.user_gains(), auto_lower=auto_lower,
                           inner=inner)  # fmt: skip

    def preflight(self, b: dict, on_note=None) -> list[str]:
        """Checks of built objects (:meth:`build`) before the first sample: the
        plant step (raises :class:`~ttcaf_pin.exceptions.UnstableStep`), a time
        estimate for ``on_note`` when the run looks long, and the warnings of
        :func:`~ttcaf_pin.preflight.scenario_warnings` (returned)."""
        config = b["config"]
        sp = plan_plant_step(b["robot"], b["plane"], b["contact"], b["task"], config, b["q0"])
        if on_note is not None:
            n = int(round(self.duration * config.control_rate)) + 1
            _, t_sim = preflight.estimate_seconds(b["robot"], n, sp.substeps)
            if t_sim > 60.0:
                on_note(
                    f"simulating {n:,} control steps x {sp.substeps} plant substeps: about "
                    f"{t_sim / 60:.2g} min (rough)"
                )
        out = preflight.scenario_warnings(
            b["robot"],
            b["plane"],
            b["task"],
            b["q0"],
            duration=self.duration,
            control_rate=b["config"].control_rate,
            m_eff=sp.m_eff,
            k_contact=sp.k_probe,
        )
        ctype = self.controller.get("type", "ttcaf")
        etype = self.estimator.get("type")
        identified = self.identification_settings().get("model", "none") != "none"
        if (
            etype
            and etype != "sensor"
            and not identified  # sensorless on purpose: the identified law closes the loop
            and default_estimator_of(ctype) == "sensor"
        ):
            out.append(
                f"controller.type = {ctype!r} is built on a force sensor, but estimator.type "
                f"= {etype!r} replaces the sensor: this run measures no force (it feeds "
                f"{etype!r} estimates to the {ctype!r} law); remove [estimator] type for the "
                "sensor, or use a sensorless controller (ttcaf, ttcaf-fb)"
            )
        r, traj = self.robot, b["trajectory"]
        if "q0" in r and "seed" not in r and self.task.get("orientation", "normal") != "keep":
            q_ref0 = traj.q[0] if hasattr(traj, "q") else traj.sample(0)[0]
            w = preflight.start_rotation_warning(b["robot"], b["q0"], q_ref0)
            out += [w] if w else []
        return out

    def run(
        self, *, progress: bool = False, on_warning=None, on_note=None, check: bool = True
    ) -> Result:
        """Build, check and simulate; returns a :class:`~ttcaf_pin.simulation.Result`.

        The stability check of :mod:`ttcaf_pin.check` runs first unless ``check=False``
        (or ``simulation.check = false``): what it found is in ``metrics["check"]``, a
        default gain it lowered in ``metrics["warnings"]``; it raises
        :class:`~ttcaf_pin.exceptions.GainRefused` for an unstable gain the file sets.

        The warnings of :meth:`preflight` go to ``on_warning(message)`` before
        the simulation starts (when given) and into ``metrics["warnings"]``.
        Without ``on_warning``, every warning of the finished run (those and the
        run's own, e.g. "the run does not track") is also issued as a
        :class:`~ttcaf_pin.exceptions.RunWarning` through :mod:`warnings`.
        ``on_note(message)`` receives time estimates of long runs.
        """
        b = self.build(progress=progress, on_note=on_note)
        warns = self.preflight(b, on_note=on_note)
        if on_warning is not None:  # before the check, which may refuse the run
            for w in warns:
                on_warning(w)
        check = check and self.simulation.get("check", True)
        if check and not isinstance(b["controller"], Controller):
            # the check linearises the built-in law: a controller on the bare protocol has none
            check = False
            warns = [*warns, f"check: skipped for controller {b['controller'].name!r} (the "
                     "stability check covers the built-in laws only)"]  # fmt: skip
        report = self.check_built(b, inner=False) if check else None
        if report is not None:
            if on_warning is not None:
                for w in report.warnings:
                    on_warning(w)
            warns = [*warns, *report.warnings]
        window = tuple(self.window) if self.window else None
        cal = None
        if self.robot.get("calibration"):  # a calibration from a recorded log (issue 27)
            from .realdata.store import load_calibration

            path = self.resolve_path(self.robot["calibration"])
            try:
                rid, fr, _, _ = load_calibration(path, b["robot"])
            except ConfigurationError as exc:
                raise self._err(str(exc), "robot.calibration") from None
            b["controller"] = self._controller(  # the sensor's offsets stay out of the law
                b["robot"], b["task"], b["trajectory"], b["q0"], rid, fr.without_offset()
            )
        if self.task.get("calibrate", False):
            cal = self.run_calibration(b)
            b["controller"] = self._controller(
                b["robot"], b["task"], b["trajectory"], b["q0"], cal.robot, cal.friction
            )
        result = simulate(
            b["robot"],
            b["plane"],
            b["contact"],
            b["controller"],
            b["config"],
            b["q0"],
            name=self.name,
            window=window,
            progress=progress,
            plant_model=b["plant_model"],
            friction=b["friction"],
        )
        if b["plant_error"] is not None:
            result.metrics["plant"] = b["plant_error"].params()
        if cal is not None:
            result.metrics["calibration"] = cal.info
            result.extra_logs["calibration"] = cal.log
        if report is not None:
            result.metrics["check"] = report.to_dict()
        after = result.metrics.get("warnings", [])  # the run's own, after the pre-run ones
        result.metrics["warnings"] = []
        for w in [*warns, *after]:
            preflight.add_warning(result.metrics, w)
        if on_warning is None:  # a Python user sees them too, not only metrics.json
            import warnings as _w

            for w in result.metrics["warnings"]:
                _w.warn(w, RunWarning, stacklevel=2)
        return result

    def run_calibration(self, built: dict | None = None):
        """The free-space calibration phase before ``t = 0`` on this scenario's plant.

        :func:`~ttcaf_pin.calibration.calibrate` about the start pose; returns
        its :class:`~ttcaf_pin.calibration.Calibration`.
        """
        b = built or self.build()
        cfg = b["config"]
        return calibrate(
            b["robot"],
            b["contact"],
            b["q0"],
            dt=cfg.dt,
            config=self._calibration_config(),
            plant_model=b["plant_model"],
            friction=b["friction"],
            integrator=cfg.integrator,
            q_noise=cfg.q_noise,
            v_noise=cfg.v_noise,
            seed=cfg.seed,
        )


# ------------------------------------------------------------ plug-ins in workers
#: The pluggable families, by registry kind.
REGISTRIES: dict[str, Registry] = {r.kind: r for r in (CONTROLLERS, ESTIMATORS, CONTACT_MODELS)}


def _plugin_names(d: dict) -> list[tuple[Registry, list[str]]]:
    ctype = d.get("controller", {}).get("type", "ttcaf")
    etype = d.get("estimator", {}).get("type")
    if etype is None and ctype in CONTROLLERS:
        etype = CONTROLLERS[ctype].default_estimator
    return [
        (CONTROLLERS, [ctype]),
        (ESTIMATORS, [etype] if etype else []),
        (CONTACT_MODELS, [d.get("environment", {}).get("model", "spring")]),
    ]


def plugins_for(scenarios: Iterable[dict]) -> bytes | None:
    """The user classes a set of scenario dicts names, serialised for worker processes.

    None when every class is built in or named by import path. Send the
    result with each task and call :func:`install_plugins_in_worker` there.

    Raises:
        ConfigurationError: A class that cannot reach the workers (the message
            says what to do).
    """
    wanted: dict[str, tuple[Registry, set]] = {}
    for d in scenarios:
        for reg, names in _plugin_names(d):
            wanted.setdefault(reg.kind, (reg, set()))[1].update(names)
    return plugin_payload((reg, sorted(names)) for reg, names in wanted.values())


def install_plugins_in_worker(payload: bytes | None) -> None:
    """Register the classes of :func:`plugins_for` (once per payload and process)."""
    install_plugins(payload, REGISTRIES)


def read_toml(path: str | os.PathLike, what: str = "scenario") -> dict:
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


def set_dotted(d: dict, key: str, val: Any) -> None:
    """Set ``d["a"]["b"] = val`` for ``key = "a.b"`` (creating tables)."""
    parts = key.split(".")
    cur = d
    for p in parts[:-1]:
        nxt = cur.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise ScenarioError(f"{p!r} is not a table", key=key)
        cur = nxt
    cur[parts[-1]] = val


def load_scenario(spec: str | os.PathLike) -> Scenario:
    """``"paper"`` or a path to a scenario file."""
    if str(spec) == "paper":
        return paper_scenario()
    return Scenario.from_toml(spec)


def paper_scenario(controller: str = "ttcaf", force_frequency: float = 1.0, **dotted) -> Scenario:
    """The paper preset (docs/theory.md): planar-2link against the wall at x = 1.2 m.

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
    # The paper's adaptation gain, 1000 N/m on its 86.9 N/m beam, written as that
    # ratio (gain_ratio = 1000 / 86.9, times the believed secant stiffness: the
    # paper's 1000 to the last bit of the rule it was first computed with),
    # belongs to the fuzzy estimator whichever controller uses it.
    cls = CONTROLLERS.get(controller)
    etype = d["estimator"].get("type") or (cls.default_estimator if cls else None)
    if "estimator.gain_ratio" not in dotted:
        if etype == "fuzzy" and "estimator.gain" not in dotted:
            d["estimator"].setdefault("gain_ratio", PAPER_GAIN_RATIO)
        else:
            d["estimator"].pop("gain_ratio", None)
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
