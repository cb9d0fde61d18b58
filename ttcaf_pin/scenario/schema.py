"""The scenario file's keys: one table per section, each key with its kind and its doc line.

:data:`SCHEMA` (``section -> key -> (kind, required, constraint)``) drives the
validation (:mod:`ttcaf_pin.scenario.validate`); :data:`KEY_DOCS` (one line per
``"section.key"``, ``"key"`` at the top level, units in brackets) feeds the
generated key reference of the documentation (``tools/docs_hooks.py``). Both
come from the one literal below: add a key there, with its doc line.

Kinds: number, integer, string, boolean, vec3, numbers, strings, table (a
sub-table), substeps (an integer >= 1 or "auto"), log_every (an integer >= 1),
orientation ("normal", "keep", a 3x3 rotation or rpy), points (a list of
[x, y, z]). Constraints: positive, non-negative, or None.
"""

from __future__ import annotations

from ..paths.keys import FORCE_KEYS, PATH_KEY_DOCS, TASK_KEYS
from ..surfaces.keys import SURFACE_KEY_DOCS, SURFACE_KEYS
from ..surfaces.motion import MOTION_KEY_DOCS, MOTION_KEYS

__all__ = [
    "SCHEMA",
    "KEY_DOCS",
    "OPEN_SECTIONS",
    "CONTROLLER_RESERVED",
    "IDENTIFIED_CONTROLLERS",
    "NUM",
    "INT",
    "STR",
    "BOOL",
    "VEC3",
    "NUMS",
    "STRS",
    "TABLE",
    "POS",
    "NONNEG",
]

NUM, INT, STR, BOOL = "number", "integer", "string", "boolean"
VEC3, NUMS, STRS, TABLE = "vec3", "numbers", "strings", "table"
POS, NONNEG = "positive", "non-negative"


def _family(keys: dict, docs: dict, section: str, skip=()) -> dict:
    """The keys of a family module (surfaces, paths, motion) with their doc lines."""
    return {k: (*v, docs[f"{section}.{k}"]) for k, v in keys.items() if k not in skip}


# section -> key -> (kind, required, constraint, doc line)
# fmt: off
_KEYS: dict[str, dict[str, tuple]] = {
    "": {
        "name": (STR, False, None, "Run name (default: the file's stem); names the output."),
        "duration": (NUM, True, POS, "Simulated time [s]."),
        "window": (NUMS, False, None, "Metric window [t0, t1] [s]; default the second half, "
                   "[duration/2, duration]."),
        "robot": (TABLE, True, None, "Which arm and contact frame."),
        "surface": (TABLE, True, None, "The contact surface (the truth the plant sees): a plane "
                    "by default."),
        "environment": (TABLE, True, None, "The contact law of the surface; extra keys are "
                        "parameters of the model class."),
        "task": (TABLE, True, None, "Path along the surface and desired force."),
        "controller": (TABLE, False, None, "Controller and its gains; extra keys are "
                       "constructor parameters of the controller class."),
        "estimator": (TABLE, False, None, "Force estimator; extra keys are constructor "
                      "parameters of the estimator class."),
        "simulation": (TABLE, False, None, "Sampling, integration, noise and divergence limits."),
        "belief": (TABLE, False, None, "What the controller is told about the surface and its "
                   "contact law; each key defaults to the truth in [surface] / [environment]."),
        "identification": (TABLE, False, None, "Online identification of the contact law (see "
                           "the identification page)."),
        "plant": (TABLE, False, None, "How the simulated arm differs from the URDF (the "
                  "controller never sees it)."),
        "calibration": (TABLE, False, None, "Settings of the free-space calibration "
                        "(`task.calibrate = true`)."),
        "hardware": (TABLE, False, None, "Run on a robot instead of the simulator (see the On a "
                     "robot page); [surface] and [environment] are then beliefs."),
    },
    "robot": {
        "model": (STR, False, None, "Bundled or example-robot-data name (see `ttcaf-pin "
                  "robots`); give exactly one of `model` and `urdf`."),
        "urdf": (STR, False, None, "Path of a URDF file, relative to the scenario file."),
        "package_dirs": (STRS, False, None, "Folders that hold the `package://` packages of the "
                         "URDF (the parent of each package folder), relative to the scenario "
                         "file."),
        "frame": (STR, False, None, "The contact frame (a Pinocchio frame; `ttcaf-pin frames "
                  "ROBOT` lists them); default the robot's known contact frame."),
        "gravity": (VEC3, False, None, "Gravity [m/s^2], world axes; default the robot's (9.8 "
                    "for planar-2link, 9.81 otherwise)."),
        "q0": (NUMS, False, None, "Initial joint values, one per degree of freedom [rad or m] "
               "(continuous joints too); default: inverse kinematics onto the path start."),
        "locked_joints": (STRS, False, None, "Joints held at their neutral value; default: the "
                          "joints that do not move the contact frame (gripper fingers)."),
        # geometry (issue 12): the IK seed, apart from the initial state q0
        "seed": (NUMS, False, None, "Seed of the inverse kinematics onto the path start, one "
                 "value per degree of freedom [rad or m]; default the robot's posture (several "
                 "seeds are tried). Apart from `q0`, the initial state."),
        # issue 27: calibration.npz from `ttcaf-pin calibrate` (the controller's model)
        "calibration": (STR, False, None, "A `calibration.npz` written by `ttcaf-pin calibrate` "
                        "(relative to this file): the controller uses its identified dynamics "
                        "and joint friction."),
        "tool_offset": (VEC3, False, None, "The contact point in `robot.frame` [m] (a tool "
                        "without a URDF frame; default [0, 0, 0])."),
        "armature": (NUMS, False, None, "Rotor inertia reflected at each joint [kg m^2 or kg]: "
                     "one value or one per degree of freedom (a URDF has none; default the "
                     "model's)."),
    },
    "surface": {
        "point": (VEC3, False, None, "A point of the plane, or of the cylinder's axis [m], "
                  "world axes."),
        "normal": (VEC3, False, None, "Outward normal (towards the robot); any non-zero vector, "
                   "normalised."),
        # the other shapes' keys (point and normal, the plane's, are described above)
        **_family(SURFACE_KEYS, SURFACE_KEY_DOCS, "surface", skip=("point", "normal")),
        "motion": (TABLE, False, None, MOTION_KEY_DOCS["surface.motion"]),
    },
    "environment": {
        "model": (STR, False, None, "Contact law: a registered name (`spring`, `kelvin-voigt`, "
                  "`hunt-crossley`, ...) or an import path `package.module:Class`."),
        "stiffness": (NUM, False, POS, "Stiffness k [N/m, or N/m^exponent for hunt-crossley]."),
        "damping": (NUM, False, NONNEG, "Damping [N s/m for kelvin-voigt, s/m for "
                    "hunt-crossley]."),
        "exponent": (NUM, False, POS, "Hunt-Crossley exponent n (1.5 for a sphere on a plane)."),
        "friction": (NUM, False, NONNEG, "Coulomb friction coefficient mu (0: no friction)."),
        "friction_viscous": (NUM, False, NONNEG, "Viscous friction b_t [N s/m]."),
        "friction_v_eps": (NUM, False, POS, "Regularisation speed of the Coulomb term [m/s] "
                           "(default 1e-3)."),
    },
    "task": {
        "start": (VEC3, False, None, "Path start on the surface [m], world axes."),
        "end": (VEC3, False, None, "Path end [m]: p(t) = start + (end - start)(1 - cos(2 pi t / "
                "period)) / 2."),
        "period": (NUM, False, POS, "Period of the back-and-forth path [s]."),
        "force": (TABLE, True, None, "Desired normal force f_d(t) = offset + amplitude sin(2 pi "
                  "frequency t)."),
        # geometry (issue 12): tool orientation and the approach phase
        "orientation": ("orientation", False, None, 'Tool orientation along the path: `"normal"` '
                        '(default: the tool axis points into the surface), `"keep"` (the '
                        "orientation at the initial state), a 3x3 rotation matrix (9 numbers, "
                        "row-major) or roll-pitch-yaw [rad]."),
        "tool_axis": (VEC3, False, None, "Approach axis of the contact frame, in that frame "
                      "(default per arm; see the any-arm page)."),
        "approach": (NUM, False, NONNEG, "Start this far off the surface [m] and move in along "
                     "the normal, detect contact from the estimate, ramp the force, then track "
                     "(0: start in contact)."),
        "approach_speed": (NUM, False, POS, "Cruise speed of the approach [m/s] (default "
                           "min(0.05, approach / 0.5 s))."),
        "contact_speed": (NUM, False, POS, "Speed at which the tool creeps into the surface "
                          "[m/s] (default from the believed stiffness and the arm's inertia "
                          "along the normal)."),
        "contact_threshold": (NUM, False, POS, "Estimated normal force that counts as contact "
                              "[N] (default 0.2 f_d(0))."),
        "ramp_time": (NUM, False, POS, "Longest duration of the force ramp after contact [s] "
                      "(default 0.5)."),
        "contact_search": (NUM, False, POS, "An unknown surface (`belief.shape = \"unknown\"`): "
                           "how far past the guessed plane the approach keeps creeping in "
                           "for a contact [m] (default the approach distance); none found: "
                           "a warning, the ramp starts there."),
        # the path family (issue 23)
        **_family(TASK_KEYS, PATH_KEY_DOCS, "task"),
        # how the joint reference is computed (issue 14): one of reference.REFERENCE_MODES
        "reference": (STR, False, None, 'The joint reference: `"planned"` (solved for every '
                      'sample before the first step), `"streaming"` (solved sample by sample '
                      "during the run: starts at once, memory does not grow with duration) or "
                      '`"auto"` (default: planned up to 60 001 samples, 60 s at 1 kHz, streaming '
                      "beyond). Streaming adds one inverse-kinematics sample to every control "
                      "step, finds an unreachable point only when the run gets there, and the "
                      "pre-run check (`simulation.check`) still walks the whole path once."),
        "calibrate": (BOOL, False, None, "Run a free-space calibration of the arm's own "
                      "parameters (gravity, payload, joint friction) before the task; the "
                      "controller then uses the identified model."),
    },
    "task.force": {
        "offset": (NUM, False, NONNEG, "Mean desired force [N] (>= |amplitude|)."),
        "amplitude": (NUM, False, None, "Amplitude of the desired force [N] (default 0)."),
        "frequency": (NUM, False, NONNEG, "Frequency of the desired force [Hz] (default 0)."),
        **_family(FORCE_KEYS, PATH_KEY_DOCS, "task.force"),
    },
    "controller": {
        "type": (STR, False, None, "A registered controller (`ttcaf`, `no-force`, `sensor`, "
                 "`spr`, `ttc`, `ttca`, `ttcaf-fb`, ...) or an import path "
                 "`package.module:Class`; default `ttcaf`."),
        "nominal_stiffness": (NUM, False, POS, "The controller's belief k_nominal [N/m]: a "
                              "linear law that replaces the true one when the reference "
                              "penetration is computed (default: the true model)."),
        "K": (NUMS, False, None, "Gain K [N m s/rad]: one value or one per degree of freedom "
              "(diagonal)."),
        "Lambda": (NUMS, False, None, "Gain Lambda [1/s]: one value or one per degree of "
                   "freedom (diagonal)."),
        "K_delta": (NUMS, False, None, "Weight K_Delta of the rho term: one value or three "
                    "(diagonal)."),
        "kappa": (NUM, False, POS, "Default-gain scale: K = kappa M(q0) [1/s] (default 50)."),
        "lam": (NUM, False, POS, "Default-gain scale: Lambda = lam I [1/s] (default 10)."),
        "rho": (BOOL, False, None, "Use the rho r term of the paper (default true for ttcaf)."),
        "rho_max": (NUM, False, NONNEG, "Saturation of |rho r| [N m]."),
        "rho_r_min": (NUM, False, NONNEG, "rho r is off below this |r| [rad/s]."),
        "rho_bound_force_error": (BOOL, False, None, "Also bound |rho r| by |J^T (f_d - f_hat)| "
                                  "(default true)."),
        "rho_gain_max": (NUM, False, NONNEG, "Bound on the scalar rho of the rho r term [N m "
                         "s/rad] (default lambda_min(K) / 2 for arms other than the paper's; "
                         "inf: none)."),
        "W": (NUM, False, NONNEG, "Bound W of the rho term [N m rad/s] (default 0)."),
        "k_f": (NUM, False, POS, "Outer force-loop gain [1/s] (spr, ttc, ttca, ttcaf-fb)."),
        "gamma": (NUM, False, POS, "Compliance adaptation gain of ttca."),
        "c0_scale": (NUM, False, POS, "Nominal compliance c0 as a multiple of 1 / k_nominal "
                     "(default 1)."),
        "loop": (STR, False, None, "Outer force loop (`spr`, `ttc` or `ttca`) added to any "
                 "controller."),
    },
    "simulation": {
        "control_rate": (NUM, False, POS, "Controller sampling rate [Hz] (zero-order hold; "
                         "default 1000)."),
        "integrator": (STR, False, None, "Plant integrator: `rk4` (default) or "
                       "`semi-implicit-euler`."),
        "substeps": ("substeps", False, None, 'Plant steps per control period, or "auto" '
                     "(default: from the contact stiffness)."),
        "seed": (INT, False, None, "Seed of the measurement noise (default 0)."),
        "q_noise": (NUM, False, NONNEG, "Standard deviation of the noise on measured q [rad or "
                    "m]."),
        "v_noise": (NUM, False, NONNEG, "Standard deviation of the noise on measured v [rad/s "
                    "or m/s]."),
        "measurement": (STR, False, None, "`exact` (default) or `realistic`: what a real "
                        "robot's sensors give (velocity lag 5 ms and noise, position "
                        "quantisation, repeated and lost samples; defaults measured on a real "
                        "Panda, `ttcaf_pin.realdata.measurement`)."),
        "max_speed": (NUM, False, POS, "A joint speed above this is a divergence [rad/s] "
                      "(default 10x the largest URDF velocity limit)."),
        "max_position_error": (NUM, False, POS, "A contact point farther than this from its "
                               "reference is a divergence [m] (default 0.5)."),
        # keep every N-th control sample in the log (long runs)
        "log_every": ("log_every", False, None, "Keep every N-th control sample in the log "
                      "(default 1: all); the loop still runs every sample. Bounds the memory of "
                      "long runs."),
        # the stability check before the run (ttcaf_pin.check)
        "check": (BOOL, False, None, "Run the stability check of the sampled loop before the "
                  "run (default true; see `ttcaf-pin check`)."),
        # the plant engine (issue 13): MuJoCo instead of the library's own plant
        "engine": (STR, False, None, 'Plant engine: `"pinocchio"` (default, the library\'s own '
                   'plant), `"mujoco"` (extra `ttcaf-pin[mujoco]`; see the MuJoCo page), a '
                   'name registered with `register_engine`, or an import path '
                   '`"package.module:Class"` of an `Engine` subclass (the file\'s folder is '
                   'on the import path).'),
        "mujoco_contact": (STR, False, None, 'MuJoCo\'s contact: `"calibrated"` (default: soft '
                           'contact matched to the contact law), `"native"` (the `mujoco_*` '
                           'keys) or `"law"` (the contact law applied as a force).'),
        "mujoco_solref": (NUMS, False, None, "MuJoCo `solref` (2 numbers) for `mujoco_contact = "
                          '"native"`.'),
        "mujoco_solimp": (NUMS, False, None, "MuJoCo `solimp` (5 numbers) for `mujoco_contact = "
                          '"native"`.'),
        "mujoco_friction": (NUMS, False, None, "MuJoCo geom `friction` (1 to 5 numbers) for "
                            '`mujoco_contact = "native"`.'),
        "mujoco_condim": (INT, False, None, "MuJoCo `condim` (1, 3, 4 or 6) for `mujoco_contact "
                          '= "native"`.'),
        # the compiled hot path (issue 16): who runs the closed loop
        "backend": (STR, False, None, 'Who runs the closed loop: `"auto"` (default: the '
                    'compiled loop when it covers the run, else Python), `"native"` (the '
                    'compiled loop, or an error naming what it does not cover) or `"python"` '
                    "(the reference loop). `metrics.json` records `backend` and `backend_reason`."),
    },
    "surface.motion": {
        **_family(MOTION_KEYS, MOTION_KEY_DOCS, "surface.motion"),
    },
    "estimator": {
        "type": (STR, False, None, "A registered estimator (`fuzzy`, `momentum`, `sensor`, "
                 "`none`, ...) or an import path `package.module:Class`; default: the "
                 "controller's."),
    },
    # plant error and calibration: the simulated arm is not the URDF
    "plant": {
        "link_mass_scale": (TABLE, False, None, "Link name -> factor on its mass and rotational "
                            "inertia (about its centre of mass) in the simulated arm."),
        "payload": (TABLE, False, None, "A rigid payload fixed to the contact frame of the "
                    "simulated arm."),
        "joint_friction": (TABLE, False, None, "Joint friction of the simulated arm."),
    },
    "plant.payload": {
        "mass": (NUM, True, POS, "Payload mass [kg]."),
        "com": (VEC3, False, None, "Payload centre of mass in the contact frame [m] (default "
                "the origin)."),
        "inertia": (NUMS, False, None, "Payload rotational inertia about its centre of mass [kg "
                    "m^2]: 3 diagonal values or 9 (row-major); default zero (a point mass)."),
    },
    "plant.joint_friction": {
        "coulomb": (NUMS, False, None, "Coulomb friction [N m or N], one value or one per joint."),
        "viscous": (NUMS, False, None, "Viscous friction [N m s/rad or N s/m], one value or one "
                    "per joint."),
        "v_eps": (NUM, False, POS, "Velocity scale of the smooth Coulomb term [rad/s] (default "
                  "0.01)."),
    },
    "calibration": {
        "duration": (NUM, False, POS, "Excitation time [s] (default 5)."),
        "amplitude": (NUM, False, POS, "Largest joint excursion from the start pose [rad or m] "
                      "(default 0.3; reduced to stay inside the joint limits)."),
        "bandwidth": (NUM, False, POS, "Natural frequency of the excitation's tracking loop "
                      "[rad/s] (default 20)."),
        "ridge": (NUM, False, NONNEG, "Relative ridge weight toward the URDF's parameters "
                  "(default 1e-8)."),
        "friction": (BOOL, False, None, "Also identify joint friction, Coulomb and viscous per "
                     "joint (default true)."),
        "smoothing": (NUM, False, NONNEG, "Moving-average window on regressor and torque for "
                      "noisy measurements [s] (default 0.02; 0: none)."),
    },
    # [belief] and [identification] (issue 11): what the controller is told (each key
    # defaults to the truth in [surface] / [environment]; controller.nominal_stiffness
    # keeps its meaning, a linear belief, and cannot be combined with belief.model), and
    # the online identification of the contact law
    "belief": {
        "shape": (STR, False, None, '`"plane"` (default: the plane of `point` and `normal`) or '
                  '`"unknown"`: the controller is not told the surface; it approaches along '
                  "the tool axis (`task.approach`, default 0.02 m), estimates the normal and "
                  "the surface position online from the contact and follows them (`point` / "
                  "`normal` are then the initial guess; default the path start and minus the "
                  "tool axis at the start pose). A plane truth, the pinocchio engine and "
                  "`ttcaf` only."),
        "point": (VEC3, False, None, "Believed surface point [m], world axes."),
        "normal": (VEC3, False, None, "Believed outward normal; any non-zero vector, normalised."),
        "model": (STR, False, None, "Believed contact law (a registered contact model name)."),
        "stiffness": (NUM, False, POS, "Believed stiffness [N/m, or N/m^exponent for "
                      "hunt-crossley]; `controller.nominal_stiffness` means the same for a "
                      "linear belief."),
        "damping": (NUM, False, NONNEG, "Believed damping [N s/m for kelvin-voigt, s/m for "
                    "hunt-crossley]."),
        "exponent": (NUM, False, POS, "Believed Hunt-Crossley exponent."),
    },
    "identification": {
        "model": (STR, False, None, '`"none"`, `"linear"` (stiffness and surface offset), '
                  '`"hunt-crossley"` (a richer basis), `"auto"` (picked by fit) or `"track"` '
                  "(the believed law with the position of a plane tracked online: a moving "
                  'plane); default `"track"` on a moving plane, `"auto"` when a [belief] differs '
                  'from the truth, else `"none"`.'),
        "source": (STR, False, None, 'Force signal the fit reads: `"momentum"` (default, its '
                   'own low-gain observer), `"fuzzy"` (the controller\'s estimate) or `"sensor"`.'),
        "forgetting": (NUM, False, POS, "Forgetting factor per accepted sample (default "
                       "0.9995: about 2 s of memory at 1 kHz)."),
        "gain": (NUM, False, POS, "Gain of the identification's own momentum observer [1/s] "
                 "(default 20)."),
        "prior_weight": (NUM, False, NONNEG, "Weight of the ridge prior at the belief, in "
                         "samples."),
        "trust_samples": (INT, False, POS, "Accepted samples needed before the identified law "
                          "is trusted (default 1000)."),
        "trust_tolerance": (NUM, False, POS, "Largest predicted standard deviation of the "
                            "force at the ends of the operating range, as a fraction of the "
                            "largest desired force, for trust."),
        "outlier_sigma": (NUM, False, POS, "Samples farther than this many standard deviations "
                          "from the fit are dropped once trusted."),
        "stiffness_bounds": (NUMS, False, None, "[lo, hi]: the identified stiffness is kept "
                             "within these multiples of the believed one (default [0.1, 10])."),
        "feedforward": (STR, False, None, 'Once trusted: `"model"` (the identified law at the '
                        'measured penetration) or `"estimator"` (the controller\'s estimate).'),
        "k_i": (NUM, False, NONNEG, "Integral gain on f_d - F(measured penetration) [1/s], "
                "normalised by the law's local slope; 0 disables it."),
        "time_constant": (NUM, False, POS, "Time constant of the blend to the identified law "
                          "and of the reference following [s] (default 0.3)."),
        "search_rate": (NUM, False, NONNEG, "Speed at which the reference moves into the "
                        "surface while no force is seen, before trust [m/s]; 0 disables the "
                        "search."),
        "law": (STR, False, None, '`"position"` (reference penetration + feed-forward), '
                '`"force"` (stiff contacts: feed-forward of f_d plus PI on the force error) or '
                '`"auto"`.'),
        "auto_ratio": (NUM, False, POS, 'With model = "auto": the richer basis takes over once '
                       "its residual is below this fraction of the affine fit's (default 0.8)."),
        "bandwidth": (NUM, False, POS, 'With model = "track": bandwidth of the surface '
                      "tracking filter [rad/s] (default 0.03 / T, 30 rad/s at 1 kHz)."),
        "estimate_normal": (BOOL, False, None, 'With model = "track": measure the force along '
                            "a normal estimated online from the contact (default true with "
                            '`belief.shape = "unknown"`, else false).'),
    },
    # on a robot (issue 24, ttcaf_pin.hardware)
    "hardware": {
        "backend": (STR, False, None, 'Robot backend: `"franka"` (pylibfranka, extra '
                    "`ttcaf-pin[franka]`)."),
        "address": (STR, False, None, "The robot's address (default 127.0.0.1)."),
        "torque_rate_limit": (NUM, False, POS, "Clamp of the commanded torque's rate [N m/s] "
                              "(default 1000; the robot's own limit if smaller)."),
        "force_limit": (NUM, False, POS, "Stop when the estimated contact force exceeds this "
                        "[N] (default 30)."),
        "speed_limit": (NUM, False, POS, "Stop when a joint is faster than this [rad/s] "
                        "(default half of each joint's URDF velocity limit)."),
        "move_speed": (NUM, False, POS, "Peak joint speed of the move to the task's start "
                       "[rad/s] (default a tenth of the smallest URDF velocity limit)."),
        "timeout": (NUM, False, POS, "Stop after this long without a usable sample [s] "
                    "(default 0.05)."),
        "command_delay": (INT, False, NONNEG, "Samples between a state and the period its "
                          "torque acts over, for the momentum observer (default the backend's: 1 "
                          "for a Franka)."),
    },
}
# fmt: on

#: ``section -> key -> (kind, required, constraint)``: every key a scenario file may hold.
SCHEMA: dict[str, dict[str, tuple]] = {
    section: {key: spec[:3] for key, spec in table.items()} for section, table in _KEYS.items()
}

#: One line per scenario key, ``"section.key"`` (``"key"`` at the top level),
#: for the generated key reference of the documentation. Units in brackets.
KEY_DOCS: dict[str, str] = {
    (f"{section}.{key}" if section else key): spec[3]
    for section, table in _KEYS.items()
    for key, spec in table.items()
}

#: Sections whose keys beyond :data:`SCHEMA` are parameters of the class they
#: name (``environment.model``, ``estimator.type``, ``controller.type``,
#: ``identification.model``).
OPEN_SECTIONS = ("environment", "estimator", "controller", "identification")

#: Controller constructor parameters a scenario file cannot set directly
#: (they are built from other keys and sections).
CONTROLLER_RESERVED = ("robot", "task", "trajectory", "estimator", "gains", "force_loop")

#: Controllers that use an identifier (the others ignore [identification]).
IDENTIFIED_CONTROLLERS = ("ttcaf", "ttcaf-fb", "ttc", "ttca", "spr")
