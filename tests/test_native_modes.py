"""The built-in modes that used to fall back to the Python loop, on the compiled path.

The controller's own joint friction model (``JointFrictionTerm``: a calibrated run's
identified friction). Per step on random states (the compiled law of ``simulate`` and the
robot loop's compiled ``Controller.step``) to 1e-12 relative, and a closed loop sample by
sample to 1e-9 (the ``rho r`` term amplifies round-off along a run). The streaming joint
reference, tabulated for ``simulate``: the table bitwise equal to the lookups in any order
(restarts included) and to the Python run's reference samples, the closed loop sample by
sample to 1e-9.
"""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest
from wall_cases import wall_task

from ttcaf_pin import native
from ttcaf_pin.plant_model import JointFriction
from ttcaf_pin.scenario import paper_scenario
from ttcaf_pin.simulation import Plant, simulate

if not native.available():
    if os.environ.get("CI") == "true":
        raise RuntimeError(f"CI needs the compiled extension: {native.unavailable_reason()}")
    pytest.skip(
        f"compiled extension absent: {native.unavailable_reason()}", allow_module_level=True
    )

RTOL = 1e-12


def _close(a, b, what, rtol=RTOL):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(float(np.linalg.norm(a)), 1e-9)
    err = float(np.linalg.norm(a - b))
    assert err <= rtol * scale, f"{what}: |python - native| = {err:.3g}, |python| = {scale:.3g}"
    return err / scale


def _friction_controllers(law, estimator, fr, n=2, **kw):
    sc = paper_scenario(law, duration=0.3, **{"estimator.type": estimator}, **kw)
    b = sc.build()
    out = []
    for _ in range(n):
        c = sc._controller(b["robot"], b["task"], b["trajectory"], b["q0"], joint_friction=fr)
        out.append(c)
    return b, out


FRICTIONS = [
    JointFriction(coulomb=0.2, viscous=0.05, nv=2),
    JointFriction(coulomb=0.0, viscous=[0.05, 0.1], nv=2),  # viscous only (no tanh)
    JointFriction(coulomb=[0.3, 0.0], viscous=0.0, nv=2, v_eps=0.02),
]
LAWS = [("ttcaf", "momentum"), ("ttcaf", "fuzzy"), ("sensor", "sensor"), ("ttca", "momentum")]


@pytest.mark.parametrize("fr", FRICTIONS, ids=["both", "viscous", "coulomb"])
@pytest.mark.parametrize(("law", "estimator"), LAWS)
def test_controller_friction_step_matches_python(law, estimator, fr):
    """The compiled law of simulate (NativeLoop.step) and the robot loop's compiled step
    against Controller.step on the Python path: tau, tau_prev (the observer's input lacks
    the friction torque), f_hat, at random states."""
    rng = np.random.default_rng(11)
    b, (py, own, loop) = _friction_controllers(law, estimator, fr, n=3)
    robot, traj = b["robot"], b["trajectory"]
    q0, v0 = traj.q[0], traj.v[0]
    py.step_backend = "python"
    loop.step_backend = "python"
    for c in (py, own, loop):
        c.reset(0.0, q0, v0)
    assert py.native_support() is None and own.native_support(per_step=True) is None
    nat = native.NativeLoop(loop, Plant(robot, b["plane"], b["contact"]), len(traj))
    assert own.step_backend_reason is None
    for k in range(30):
        q = robot.integrate(traj.q[k], rng.normal(0.0, 0.02, robot.nv))
        v = traj.v[k] + rng.normal(0.0, 0.3, robot.nv)
        f = rng.normal(0.0, 2.0, 3)
        t = k * py.dt
        tau_py = py.step(t, q, v, f).copy()
        tau_own = own.step(t, q, v, f).copy()
        tau_nat = nat.step(k, q, v, f)
        what = f"{law}/{estimator} sample {k}"
        _close(tau_py, tau_nat, f"tau (simulate's law), {what}")
        _close(tau_py, tau_own, f"tau (compiled step), {what}")
        _close(py.tau_prev, own.tau_prev, f"tau_prev (compiled step), {what}")
        _close(py.tau_prev, tau_py - fr.torque(v), f"tau_prev - tau_f, {what}")
        _close(py.f_hat, nat.outputs()["f_hat"], f"f_hat (simulate's law), {what}")
        _close(py.f_hat, own.f_hat, f"f_hat (compiled step), {what}")
        assert py.saturated == own.saturated


def _same_logs(py, nat, keys=("q", "v", "tau", "f", "f_hat", "e", "edot", "v_d", "p", "delta")):
    assert py.metrics["backend"] == "python" and nat.metrics["backend"] == "native"
    assert nat.metrics.get("backend_reason") is None
    worst = 0.0
    for key in keys:
        a, b = getattr(py, key), getattr(nat, key)
        assert a.shape == b.shape
        scale = max(float(np.abs(a).max()), 1e-9)
        for k in range(len(a)):  # round-off grows along a run: 1e-9 over 150 samples
            err = float(np.linalg.norm(np.atleast_1d(a[k] - b[k])))
            assert err <= 1e-9 * scale, (key, k, err)
            worst = max(worst, err / scale)
    assert np.array_equal(py.saturated, nat.saturated)
    return worst


@pytest.mark.parametrize(("law", "estimator"), [("ttcaf", "momentum"), ("ttca", "fuzzy")])
def test_controller_friction_closed_loop_matches_python_sample_by_sample(law, estimator):
    """A friction-compensating controller on an arm with joint friction, both paths."""
    fr = JointFriction(coulomb=0.1, viscous=0.05, nv=2)
    runs = {}
    for backend in ("python", "native"):
        b, (ctrl,) = _friction_controllers(
            law, estimator, fr, n=1, **{"plant.joint_friction": {"coulomb": 0.1, "viscous": 0.05}}
        )
        config = replace(b["config"], backend=backend, log_every=2)
        assert b["friction"] is not None
        runs[backend] = simulate(
            b["robot"], b["plane"], b["contact"], ctrl, config, b["q0"], friction=b["friction"]
        )
    worst = _same_logs(runs["python"], runs["native"])
    print(f"\n{law}/{estimator} with controller friction: worst relative {worst:.2e}")


# ------------------------------------------------------------ the streaming reference
def _streaming_case(name, duration):
    from ttcaf_pin.contact import Spring
    from ttcaf_pin.robot import load_robot
    from ttcaf_pin.task.streaming import StreamingTrajectory

    robot = load_robot(name)
    q0, plane, task = wall_task(robot, Spring(2000.0))

    def stream():
        return StreamingTrajectory(robot, task, duration, 1000.0, q0, check_limits=False)

    return robot, plane, task, q0, stream


def _table(ctrl, n):
    cfg = ctrl.native_spec(n)
    return [np.asarray(cfg[k]) for k in ("Q", "V", "A", "P")]


@pytest.mark.parametrize("name", ["planar-2link", "panda"])  # panda: redundant (a difference)
def test_streaming_table_is_bitwise_the_lookups_restarts_included(name):
    """The table simulate builds holds the numbers of any order of lookups (a restart
    solves again from sample 0)."""
    from ttcaf_pin.controllers import make_controller

    robot, _, task, q0, stream = _streaming_case(name, 0.06)
    traj = stream()
    ctrl = make_controller("ttcaf", robot, task, traj, estimator="momentum")
    ctrl.reset(0.0, traj.q[0], traj.v[0])
    assert ctrl.native_support() is None
    assert "simulate only" in ctrl.native_support(per_step=True)
    n = len(traj)
    tables = _table(ctrl, n + 5)  # a run past the reference's end: its n samples
    assert all(len(t) == n for t in tables)
    assert len(_table(ctrl, 10)[0]) == 10
    other = stream()
    order = np.random.default_rng(1).permutation(n).tolist() + [n - 1, 0, 3, 40, 2, n - 1]
    for k in order:  # out of order: restarts from sample 0 on the way
        for table, col in zip(tables, (other.q, other.v, other.a, other.p), strict=True):
            assert np.array_equal(table[k], col[k]), (k, table[k] - col[k])


@pytest.mark.parametrize(("name", "law", "estimator"), [
    ("planar-2link", "ttcaf", "momentum"), ("planar-2link", "ttca", "fuzzy"),
    ("panda", "ttcaf", "momentum"),
])  # fmt: skip
def test_streaming_closed_loop_matches_python_sample_by_sample(name, law, estimator):
    from ttcaf_pin.contact import Spring
    from ttcaf_pin.controllers import Gains, make_controller
    from ttcaf_pin.simulation import SimulationConfig

    duration = 0.15 if name == "panda" else 0.3
    robot, plane, task, q0, stream = _streaming_case(name, duration)
    runs = {}
    for backend in ("python", "native"):
        traj = stream()
        gains = Gains.paper() if name == "planar-2link" else Gains.default_for(robot, traj.q[0])
        ctrl = make_controller(law, robot, task, traj, gains=gains, estimator=estimator)
        config = SimulationConfig(duration=duration, backend=backend)
        runs[backend] = simulate(robot, plane, Spring(2000.0), ctrl, config, traj.q[0])
    py, nat = runs["python"], runs["native"]
    worst = _same_logs(py, nat)
    if ctrl.loop_shift is None:  # the Python run's reference samples are the table's
        traj = stream()
        ctrl = make_controller(law, robot, task, traj, estimator=estimator)
        ctrl.reset(0.0, traj.q[0], traj.v[0])
        _, V, _, P = _table(ctrl, len(py.t))
        assert np.array_equal(py.v_d, V) and np.array_equal(py.p_ref, P)
    print(f"\n{name} {law}/{estimator} streaming: worst relative {worst:.2e}")


# ------------------------------------------------------------ momentum-corrected
def _corrected_pair(name, **est_kw):
    from ttcaf_pin.contact import Spring
    from ttcaf_pin.controllers import Gains, make_controller
    from ttcaf_pin.estimators import make_estimator

    robot, plane, task, q0, stream = _streaming_case(name, 0.3)
    from ttcaf_pin.reference import plan_joint_reference

    traj = plan_joint_reference(robot, task, 0.3, 1000.0, q0, check_limits=False)
    gains = Gains.paper() if name == "planar-2link" else Gains.default_for(robot, traj.q[0])
    ctrls = []
    for _ in range(2):
        est = make_estimator("momentum-corrected", **est_kw)
        c = make_controller("ttcaf", robot, task, traj, gains=gains, estimator=est)
        c.step_backend = "python"
        c.reset(0.0, traj.q[0], traj.v[0])
        ctrls.append(c)
    nat = native.NativeLoop(ctrls[1], Plant(robot, plane, Spring(2000.0)), len(traj))
    return robot, traj, ctrls[0], nat


def _ridge_system(est):
    """The Python fit's Jacobi-normalised ridge system ``(An, rhs, live, dl)``."""
    A, b = est._AA, est._bb
    d = np.sqrt(np.diag(A))
    live = d > 1e-12 * max(float(d.max()), 1e-300)
    dl = d[live]
    An = A[np.ix_(live, live)] / np.outer(dl, dl)
    An[np.diag_indices_from(An)] += est.ridge
    return An, b[live] / dl, live, dl


def _ridge_bound(est) -> float:
    """Round-off times the ridge system's condition number (the forward error's bound)."""
    if not np.any(est._AA):
        return RTOL
    An = _ridge_system(est)[0]
    return max(RTOL, 1e-15 * float(np.linalg.cond(An)))


def _ridge_backward(est, theta) -> float:
    """The relative residual of ``theta`` in the Python fit's normalised system."""
    if not np.any(est._AA) or not np.any(theta):
        return 0.0
    An, rhs, live, dl = _ridge_system(est)
    x = np.asarray(theta)[live] * dl
    return float(np.linalg.norm(An @ x - rhs) / (np.linalg.norm(An) * np.linalg.norm(x)))


@pytest.mark.parametrize(
    ("name", "est_kw"),
    [
        ("planar-2link", {}),
        ("planar-2link", {"friction": True}),
        ("planar-2link", {"payload": False}),
        ("panda", {}),
    ],
    ids=["2link", "2link-friction", "2link-no-payload", "panda"],
)
def test_corrected_step_matches_python_along_a_run_of_states(name, est_kw):
    """simulate's compiled law with momentum-corrected against the Python path, per step,
    on noisy states along the reference (warmup 0 and a loose trust test: the correction is
    blended in within the steps compared), the fit's state included."""
    rng = np.random.default_rng(4)
    robot, traj, py, nat = _corrected_pair(name, warmup=0.0, trust=50.0, **est_kw)
    est = py.estimator
    blended, bound = 0, RTOL
    worst = {"fit": 0.0, "backward": 0.0, "theta": 0.0, "tau": 0.0}
    for k in range(200):
        q = robot.integrate(traj.q[k], rng.normal(0.0, 2e-3, robot.nv))
        v = traj.v[k] + rng.normal(0.0, 0.05, robot.nv)
        f = rng.normal(0.0, 2.0, 3)
        tau_py = py.step(k * py.dt, q, v, f).copy()
        tau_nat = nat.step(k, q, v, f)
        out = nat.outputs()
        mc = out["corrected"]
        what = f"{name} {est_kw} sample {k}"
        # the fit's inputs: the normal equations and the filtered regressor, to 1e-12 (once
        # the correction is in the torque, the observer's input carries the solve's bound)
        for key, mine in (("AA", est._AA), ("bb", est._bb), ("Yf", est._Yf)):
            worst["fit"] = max(worst["fit"], _close(mine, mc[key], f"{key}, {what}", bound))
        # the ridge solve: its normal equations are singular (the ridge regularises them),
        # so two correct LU solves of the same numbers differ by up to the condition number
        # times the round-off; the compiled solution solves the Python path's system to
        # round-off (backward error), and it and what depends on it agree to that bound
        if est._k % 10 == 0:  # a solve at this sample (theta is held in between)
            bound = max(bound, _ridge_bound(est))
            worst["backward"] = max(worst["backward"], _ridge_backward(est, mc["theta"]))
        worst["theta"] = max(worst["theta"], _close(est.theta, mc["theta"], what, bound))
        worst["tau"] = max(worst["tau"], _close(tau_py, tau_nat, f"tau, {what}", bound))
        _close(py.f_hat, out["f_hat"], f"f_hat, {what}", bound)
        _close(est.model_torque, mc["model_torque"], f"model_torque, {what}", bound)
        _close(est.correction, mc["correction"], f"correction, {what}", bound)
        assert est.weight == pytest.approx(mc["weight"], rel=1e-12, abs=1e-15), what
        assert est.trusted == mc["trusted"], what
        blended += est.weight > 0.0
    assert blended > 50, blended  # the correction was in the torque for most of the samples
    assert np.linalg.norm(est.theta) > 0.0
    assert worst["backward"] <= 1e-13, worst
    print(
        f"\n{name} {est_kw}: worst relative " + ", ".join(f"{k} {v:.1e}" for k, v in worst.items())
    )


def test_corrected_closed_loop_matches_python_sample_by_sample():
    """The paper preset with momentum-corrected on an arm with a mass error (the fit is
    trusted from 0.4 s and fully blended in by the end), both paths, sample by sample."""
    runs = {}
    for backend in ("python", "native"):
        sc = paper_scenario(
            "ttcaf",
            duration=0.7,
            **{
                "estimator.type": "momentum-corrected",
                "estimator.warmup": 0.3,
                "estimator.trust": 1.0,  # trusted from 0.4 s: blended in by 0.7 s
                "plant.link_mass_scale": {"link2": 1.05},
            },
        )
        b = sc.build()
        config = replace(b["config"], backend=backend, log_every=2)
        runs[backend] = simulate(
            b["robot"], b["plane"], b["contact"], b["controller"], config, b["q0"],
            plant_model=b["plant_model"],
        )  # fmt: skip
        runs[backend + "_est"] = b["controller"].estimator
    worst = _same_logs(runs["python"], runs["native"])
    ep, en = runs["python_est"], runs["native_est"]
    assert ep.weight == en.weight == 1.0 and ep.trusted and en.trusted
    _close(ep.theta, en.theta, "theta after the run", 1e-9)
    print(f"\nmomentum-corrected closed loop: worst relative {worst:.2e}, weight {ep.weight}")
