"""The compiled hot path (ttcaf_pin.native) against the Python reference, per step.

On random states of each arm: the controller's torque and force estimate, the
plant's contact force and its next state (every integrator, every built-in
contact law), to 1e-12 relative. A short closed loop is compared sample by
sample (never by long-run metrics: the ``rho r`` term amplifies round-off).
Skipped when the extension is not built, except in CI (``CI=true``), where it must be.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from wall_cases import wall_task

from ttcaf_pin import native
from ttcaf_pin.contact import Friction, HuntCrossley, KelvinVoigt, Plane, Spring
from ttcaf_pin.controllers import TTCAF, Gains, make_controller
from ttcaf_pin.exceptions import ConfigurationError
from ttcaf_pin.reference import CosinePath, ForceProfile, TaskReference, plan_joint_reference
from ttcaf_pin.robot import load_robot
from ttcaf_pin.scenario import paper_scenario
from ttcaf_pin.simulation import Plant, SimulationConfig, simulate

if not native.available():
    if os.environ.get("CI") == "true":
        raise RuntimeError(f"CI needs the compiled extension: {native.unavailable_reason()}")
    pytest.skip(
        f"compiled extension absent: {native.unavailable_reason()}", allow_module_level=True
    )

ARMS = ["planar-2link", "ur5", "panda"]
RTOL = 1e-12
_ROBOTS: dict = {}


def _robot(name):
    if name not in _ROBOTS:
        _ROBOTS[name] = load_robot(name)
    return _ROBOTS[name]


def _close(a, b, what):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(float(np.linalg.norm(a)), 1e-9)
    err = float(np.linalg.norm(a - b))
    assert err <= RTOL * scale, f"{what}: |python - native| = {err:.3g}, |python| = {scale:.3g}"
    return err / scale


_TASKS: dict = {}


def _task(robot, contact):
    key = (robot.name, repr(contact))
    if key not in _TASKS:
        _TASKS[key] = _make_task(robot, contact)
    return _TASKS[key]


def _make_task(robot, contact):
    q0, plane, task = wall_task(robot, contact)
    traj = plan_joint_reference(robot, task, 0.3, 1000.0, q0, check_limits=False)
    return plane, task, traj


def _pair(name, law, estimator, contact=None, **kw):
    """Two identical controllers after reset (one per path) and the native loop."""
    robot = _robot(name)
    contact = contact or Spring(2000.0)
    plane, task, traj = _task(robot, contact)
    gains = Gains.paper() if name == "planar-2link" else Gains.default_for(robot, traj.q[0])
    q, v = traj.q[0].copy(), traj.v[0].copy()
    ctrls = []
    for _ in range(2):
        c = make_controller(law, robot, task, traj, gains=gains, estimator=estimator, **kw)
        c.step_backend = "python"  # the reference (not the compiled Controller.step)
        c.reset(0.0, q, v)
        ctrls.append(c)
    plant = Plant(robot, plane, contact)
    return robot, ctrls[0], native.NativeLoop(ctrls[1], plant, len(traj)), plant, traj


CASES = [
    ("ttcaf", "fuzzy"),
    ("ttcaf", "momentum"),
    ("sensor", "sensor"),
    ("no-force", "none"),
    ("spr", "sensor"),
    ("ttc", "sensor"),
    ("ttca", "sensor"),
    ("ttcaf-fb", "fuzzy"),
]


@pytest.mark.parametrize(
    "name", [ARMS[0], *(pytest.param(a, marks=pytest.mark.slow) for a in ARMS[1:])]
)
def test_controller_step_matches_python_on_random_states(name):
    rng = np.random.default_rng(7)
    worst = 0.0
    for law, est in CASES:
        robot, py, nat, _, traj = _pair(name, law, est)
        for k in range(25):
            q = robot.integrate(traj.q[k], rng.normal(0.0, 0.02, robot.nv))
            v = traj.v[k] + rng.normal(0.0, 0.2, robot.nv)
            f = rng.normal(0.0, 2.0, 3)
            tau_py = py.step(k * py.dt, q, v, f).copy()
            tau_nat = nat.step(k, q, v, f)
            out = nat.outputs()
            what = f"{name} {law}/{est} sample {k}"
            worst = max(worst, _close(tau_py, tau_nat, f"tau, {what}"))
            worst = max(worst, _close(py.f_hat, out["f_hat"], f"f_hat, {what}"))
            _close(py.e, out["e"], f"e, {what}")
            assert py.saturated == out["saturated"]
    print(f"\n{name}: worst relative tau / f_hat difference {worst:.2e}")


def test_fuzzy_variants_and_noisy_sensor_match():
    """Tangential fuzzy components, bounds, the contact gate; a noisy low-passed sensor."""
    rng = np.random.default_rng(3)
    from ttcaf_pin.estimators import FuzzyEstimator, SensorEstimator

    ests = [
        FuzzyEstimator(tangential=True, bounds=(0.0, 3.0)),
        FuzzyEstimator(contact_gate=True, init="table"),
        SensorEstimator(noise_std=0.3, bias=(0.1, 0.0, -0.2), cutoff_hz=50.0, seed=4),
    ]
    for est_py in ests:
        est_nat = type(est_py)(**est_py.params())
        robot = _robot("ur5")
        contact = Spring(2000.0)
        plane, task, traj = _task(robot, contact)
        gains = Gains.default_for(robot, traj.q[0])
        q, v = traj.q[0].copy(), traj.v[0].copy()
        law = "sensor" if est_py.name == "sensor" else "ttcaf"
        py = make_controller(law, robot, task, traj, gains=gains, estimator=est_py)
        py.step_backend = "python"
        cn = make_controller(law, robot, task, traj, gains=gains, estimator=est_nat)
        py.reset(0.0, q, v)
        cn.reset(0.0, q, v)
        nat = native.NativeLoop(cn, Plant(robot, plane, contact), len(traj))
        for k in range(30):
            q = robot.integrate(traj.q[k], rng.normal(0.0, 0.005, robot.nv))
            v = traj.v[k] + rng.normal(0.0, 0.1, robot.nv)
            f = rng.normal(0.0, 2.0, 3)
            _close(py.step(k * py.dt, q, v, f), nat.step(k, q, v, f), f"tau {est_py!r} {k}")
            _close(py.f_hat, nat.outputs()["f_hat"], f"f_hat {est_py!r} {k}")


CONTACTS = [
    Spring(2000.0),
    KelvinVoigt(2000.0, 5.0, friction=Friction(0.3, 0.5)),
    HuntCrossley(5e4, 0.3, 1.5, friction=0.2),
]


@pytest.mark.parametrize("name", ARMS)
def test_plant_step_matches_python(name):
    rng = np.random.default_rng(11)
    robot = _robot(name)
    for contact in CONTACTS:
        plane, task, traj = _task(robot, contact)
        plant = Plant(robot, plane, contact)
        py_c = make_controller("no-force", robot, task, traj)
        py_c.reset(0.0, traj.q[0], traj.v[0])
        nat = native.NativeLoop(py_c, plant, len(traj))
        touched = 0
        for _ in range(20):
            q = robot.integrate(traj.q[0], rng.normal(0.0, 2e-3, robot.nv))
            v = rng.normal(0.0, 0.3, robot.nv)
            tau = rng.normal(0.0, 1.0, robot.nv)
            f, delta, _, _ = plant.contact_force(q, v)
            fn, dn, pn = nat.contact_force(q, v)
            touched += delta > 0
            _close(f, fn, f"contact force {contact.name}")
            assert abs(delta - dn) <= 1e-15
            _close(plant.point, pn, "contact point")
            for integ, sub in (("rk4", 1), ("rk4", 3), ("semi-implicit-euler", 2)):
                qp, vp = plant.advance(q, v, tau, 1e-3 / sub, sub, integ)
                qn, vn = nat.advance(q, v, tau, 1e-3 / sub, sub, integ)
                _close(qp, qn, f"q after {integ}, {contact.name}")
                _close(vp, vn, f"v after {integ}, {contact.name}")
        assert touched > 3  # the states straddle the surface


def _paper_pair(controller, duration, **cfg):
    out = {}
    for backend in ("python", "native"):
        b = paper_scenario(controller, duration=duration).build()
        config = replace(b["config"], backend=backend, **cfg)
        out[backend] = simulate(
            b["robot"], b["plane"], b["contact"], b["controller"], config, b["q0"]
        )
    return out["python"], out["native"]


def _same_logs(py, nat, keys=("q", "v", "tau", "f", "f_hat", "e", "edot", "v_d", "p", "delta")):
    assert py.metrics["backend"] == "python" and nat.metrics["backend"] == "native"
    assert nat.metrics.get("backend_reason") is None
    for key in keys:
        a, b = getattr(py, key), getattr(nat, key)
        assert a.shape == b.shape
        for k in range(len(a)):  # round-off grows along a run: 1e-9 over 150 samples
            err = float(np.linalg.norm(np.atleast_1d(a[k] - b[k])))
            assert err <= 1e-9 * max(float(np.abs(a).max()), 1e-9), (key, k, err)
    assert np.array_equal(py.saturated, nat.saturated)


@pytest.mark.parametrize(
    ("controller", "noise"), [("ttcaf", True), ("ttca", True), ("ttcaf", False)]
)
def test_closed_loop_matches_python_sample_by_sample(controller, noise):
    # exact measurement: the compiled plant's first RK4 stage uses the law's M and h
    cfg = {"q_noise": 1e-4, "v_noise": 1e-3} if noise else {}
    py, nat = _paper_pair(controller, 0.3, log_every=2, **cfg)
    _same_logs(py, nat)


@pytest.mark.parametrize(
    "name", [ARMS[0], *(pytest.param(a, marks=pytest.mark.slow) for a in ARMS[1:])]
)
def test_exact_measurement_closed_loop_on_each_arm(name):
    """M^-1 (tau - h) with the law's terms as the first RK4 stage == aba, along a run."""
    results = []
    model = _robot(name).model
    if name == "planar-2link":  # with rotor inertia, which both M and aba include
        model.armature = np.full(model.nv, 0.2)
    try:
        for backend in ("python", "native"):
            robot, ctrl, _, plant, traj = _pair(name, "ttcaf", "momentum")
            config = SimulationConfig(duration=0.15, backend=backend, substeps=2)
            results.append(simulate(robot, plant.plane, plant.contact, ctrl, config, traj.q[0]))
    finally:
        model.armature = np.zeros(model.nv)
    _same_logs(*results)


def _with_armature(name, seed):
    """A fresh copy of the arm with rotor inertia on every joint (crba and aba add it)."""
    robot = load_robot(name)
    robot.model.armature = np.random.default_rng(seed).uniform(0.05, 0.5, robot.nv)
    return robot


def test_compiled_terms_match_pinocchio_on_every_listed_arm():
    """One computeCoriolisMatrix pass gives M (crba), h = C v + g and the point terms."""
    from ttcaf_pin.robot import available_robots

    rng = np.random.default_rng(3)
    arms = [_robot(name) for name in available_robots()]
    for robot in [*arms, _with_armature("panda", 1), _with_armature("planar-2link", 2)]:
        name = robot.name
        plane = Plane(robot.frame_position(robot.posture), np.array([0.0, 0.0, 1.0]))
        path = CosinePath(plane.point, plane.point, 1.0)
        task = TaskReference(plane, path, ForceProfile(1.0, 0.0, 0.0), Spring(1e3))
        traj = plan_joint_reference(robot, task, 0.002, 1000.0, robot.posture, check_limits=False)
        ctrl = make_controller("ttcaf", robot, task, traj, estimator="momentum")
        ctrl.reset(0.0, traj.q[0], traj.v[0])
        nat = native.NativeLoop(ctrl, Plant(robot, plane, Spring(1000.0)), len(traj))
        for _ in range(5):
            q = robot.integrate(robot.posture, rng.normal(0.0, 0.5, robot.nv))
            v = rng.normal(0.0, 1.0, robot.nv)
            t = robot.compute(q, v)
            M, h, Mdot, J, p, pdot = nat.terms(q, v)
            for a, b, what in ((t.M, M, "M"), (t.h, h, "h"), (t.Mdot, Mdot, "Mdot"),
                               (t.J, J, "J"), (t.p, p, "p"), (t.pdot, pdot, "pdot")):  # fmt: skip
                _close(np.asarray(a), b, f"{what}, {name}")


def test_divergence_is_reported_with_the_same_time_and_message():
    from ttcaf_pin.exceptions import SimulationDiverged

    msgs = []
    for backend in ("python", "native"):
        b = paper_scenario("ttcaf", duration=0.2).build()
        config = replace(b["config"], backend=backend, max_position_error=2e-5)
        with pytest.raises(SimulationDiverged) as exc:
            simulate(b["robot"], b["plane"], b["contact"], b["controller"], config, b["q0"])
        msgs.append(str(exc.value))
    assert msgs[0] == msgs[1]


def test_backend_native_refuses_what_it_does_not_cover():
    class MyLaw(TTCAF):  # a law of its own: it overrides the math (step)
        name = "my-ttcaf-native-test"

        def step(self, t, q, v, f_measured=None, *, dt=None, tau_measured=None):
            return super().step(t, q, v, f_measured, dt=dt, tau_measured=tau_measured)

    b = paper_scenario("ttcaf", duration=0.01).build()
    c = b["controller"]
    mine = MyLaw(c.robot, c.task, c.traj, gains=c.gains)
    config = replace(b["config"], backend="native")
    with pytest.raises(ConfigurationError, match="MyLaw is not a built-in law"):
        simulate(b["robot"], b["plane"], b["contact"], mine, config, b["q0"])
    r = simulate(
        b["robot"], b["plane"], b["contact"], mine, replace(config, backend="auto"), b["q0"]
    )
    assert r.metrics["backend"] == "python"
    assert "MyLaw" in r.metrics["backend_reason"]
    with pytest.raises(ConfigurationError, match="auto, native, python"):
        replace(config, backend="fast")


def test_env_var_forces_the_python_path_with_one_warning_line(tmp_path):
    code = (
        "import json\n"
        "from dataclasses import replace\n"
        "from ttcaf_pin.scenario import paper_scenario\n"
        "from ttcaf_pin.simulation import simulate\n"
        "for _ in range(2):\n"
        "    b = paper_scenario(duration=0.02).build()\n"
        "    cfg = b['config']\n"
        "    r = simulate(b['robot'], b['plane'], b['contact'], b['controller'], cfg, b['q0'])\n"
        "print(json.dumps([r.metrics['backend'], r.metrics['backend_reason']]))\n"
    )
    env = dict(os.environ, TTCAF_PIN_NATIVE="0")
    p = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout) == ["python", "TTCAF_PIN_NATIVE=0"]
    lines = [ln for ln in p.stderr.splitlines() if "compiled hot path" in ln]
    assert lines == [
        "warning: compiled hot path unavailable (TTCAF_PIN_NATIVE=0); running the Python path"
    ]


def test_plant_with_joint_friction_and_a_perturbed_model_matches_python():
    from ttcaf_pin.plant_model import JointFriction, Payload, PlantError

    rng = np.random.default_rng(5)
    robot = _robot("panda")
    contact = Spring(2000.0)
    plane, task, traj = _task(robot, contact)
    perr = PlantError(payload=Payload(0.5, np.array([0.0, 0.0, 0.05])))
    friction = JointFriction(0.5, 0.05, robot.nv)
    plant = Plant(robot, plane, contact, model=perr.model(robot), friction=friction)
    c = make_controller("no-force", robot, task, traj)
    c.reset(0.0, traj.q[0], traj.v[0])
    nat = native.NativeLoop(c, plant, len(traj))
    for _ in range(10):
        q = robot.integrate(traj.q[0], rng.normal(0.0, 2e-3, robot.nv))
        v = rng.normal(0.0, 0.3, robot.nv)
        tau = rng.normal(0.0, 1.0, robot.nv)
        qp, vp = plant.advance(q, v, tau, 5e-4, 2, "rk4")
        qn, vn = nat.advance(q, v, tau, 5e-4, 2, "rk4")
        _close(qp, qn, "q with joint friction")
        _close(vp, vn, "v with joint friction")
