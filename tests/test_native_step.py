"""The compiled ``Controller.step`` (ttcaf_pin.native_step) against the Python path, per step.

Two identical controllers see the same samples of a closed loop (the Python one's
plant), at jittered times with the measured ``dt`` of each sample and, every few
samples, a measured torque: torque, estimate, record, carried state to 1e-12
relative, on the 2-link, the UR5 and the Panda. Also: interleaved Python steps and
``set_state`` see one state, ``reset`` restarts the compiled state, a sample past
the reference raises ``ReferenceEnded`` on both paths, and what is not covered says why.
"""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest
from wall_cases import wall_task

from ttcaf_pin import native
from ttcaf_pin.contact import Spring
from ttcaf_pin.controllers import Gains, make_controller
from ttcaf_pin.exceptions import ConfigurationError, InvalidSample, ReferenceEnded
from ttcaf_pin.reference import plan_joint_reference
from ttcaf_pin.robot import load_robot
from ttcaf_pin.simulation import Plant, SimulationConfig, simulate

if not native.available():
    if os.environ.get("CI") == "true":
        raise RuntimeError(f"CI needs the compiled extension: {native.unavailable_reason()}")
    pytest.skip(
        f"compiled extension absent: {native.unavailable_reason()}", allow_module_level=True
    )

ARMS = ["planar-2link", "ur5", "panda"]
RTOL = 1e-12
_CACHE: dict = {}


def _setup(name):
    if name not in _CACHE:
        robot = load_robot(name)
        contact = Spring(2000.0)
        q0, plane, task = wall_task(robot, contact)
        traj = plan_joint_reference(robot, task, 0.4, 1000.0, q0, check_limits=False)
        _CACHE[name] = robot, plane, contact, task, traj
    return _CACHE[name]


def _pair(name, law, estimator):
    robot, plane, contact, task, traj = _setup(name)
    gains = Gains.paper() if name == "planar-2link" else Gains.default_for(robot, traj.q[0])
    out = []
    for backend in ("python", "native"):
        c = make_controller(law, robot, task, traj, gains=gains, estimator=estimator)
        c.step_backend = backend
        out.append(c)
    return robot, Plant(robot, plane, contact), out[0], out[1]


def _close(a, b, what, ref=None, floor=1e-9):
    """``|a - b| <= RTOL max(|ref|, floor)`` (``ref``: ``a``, or what ``a`` is a difference of)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(float(np.linalg.norm(a if ref is None else ref)), floor)
    err = float(np.linalg.norm(a - b))
    assert err <= RTOL * scale, f"{what}: |python - compiled| = {err:.3g}, |python| = {scale:.3g}"
    return err / scale


def _compare(py, nat, what):
    worst = 0.0
    rec = py.last
    # e = q_d - q and edot = v_d - v, relative to what they are differences of
    refs = {"e": rec.q_d, "edot": rec.v_d}
    for field in ("tau", "f_hat", "e", "edot", "q_d", "v_d"):
        a, b = getattr(py.last, field), getattr(nat.last, field)
        # f_hat near 0: the momentum residual follows the torque (K_O T = 0.5), so its
        # round-off is the torque's (tens of N m) through J: 1e-12 of 50 mN
        floor = 0.05 if field == "f_hat" else 1e-9
        worst = max(worst, _close(a, b, f"{field} {what}", refs.get(field), floor))
    assert py.last.saturated == nat.last.saturated, what
    assert abs(py.last.delta_c - nat.last.delta_c) <= RTOL * max(abs(py.last.delta_c), 1e-9), what
    # r = edot + Lambda e: relative to what edot and e are differences of (v_d, q_d)
    lam = float(np.abs(np.asarray(py.gains.Lambda)).max())
    _close(py.r, nat.r, f"r {what}", np.abs(rec.v_d) + lam * np.abs(rec.q_d))
    _close(py.tau_prev, nat.tau_prev, f"tau_prev {what}")
    worst = max(worst, _close(py.get_state(), nat.get_state(), f"state {what}"))
    # carried state outside get_state, by the public names the extension writes
    started = getattr(py.estimator, "started", None)
    assert started == getattr(nat.estimator, "started", None), what
    a, b = py.rho_r_term.dfd_prev, nat.rho_r_term.dfd_prev
    assert (a is None) == (b is None), what
    if a is not None:
        # f_d - f_hat: the round-off of f_hat, relative to it as above
        _close(a, b, f"dfd_prev {what}", np.abs(rec.f_hat) + abs(py.task.force.max), 0.05)
    return worst


def _run(name, law, est, n=300, seed=0, sync=False):
    """Both paths over ``n`` jittered samples of the Python controller's closed loop.

    ``sync``: the compiled controller starts each sample from the Python one's
    state (``set_state``), for a law whose own recursion amplifies round-off.
    """
    robot, plant, py, nat = _pair(name, law, est)
    _, _, _, _, traj = _setup(name)
    rng = np.random.default_rng(seed)
    q, v = traj.q[0].copy(), traj.v[0].copy() + 0.01
    py.reset(0.0, q, v)
    nat.reset(0.0, q, v)
    assert py.step_backend_reason == "step_backend = 'python'"
    assert nat.step_backend_reason is None
    dt = py.dt
    t_prev, worst = 0.0, 0.0
    for k in range(n):
        t = k * dt + (rng.uniform(-0.04, 0.04) * dt if k else 0.0)  # the robot's clock
        dt_k = t - t_prev if k else None
        t_prev = t
        f, _, _, _ = plant.contact_force(q, v)
        tm = None
        if k % 7 == 3:  # a measured torque now and then (tau_measured)
            tm = py.tau_prev + rng.normal(0.0, 0.05, robot.nv)
        if sync and k:  # (set_state also ends the observer's first sample)
            nat.set_state(py.get_state())
        tau_py = py.step(t, q, v, f, dt=dt_k, tau_measured=tm)
        tau_nat = nat.step(t, q, v, f, dt=dt_k, tau_measured=tm)
        assert tau_nat is nat.last.tau and tau_nat is nat.tau_prev
        worst = max(worst, _compare(py, nat, f"{name} {law}/{est} sample {k}"))
        lim = robot.effort_limit
        q, v = plant.advance(q, v, np.clip(tau_py, -lim, lim), dt, 1, "rk4")
    return worst, py, nat


CASES = [("ttcaf", "momentum"), ("ttcaf", "fuzzy")]


@pytest.mark.parametrize("law,est", CASES)
@pytest.mark.parametrize("name", ARMS)
def test_compiled_step_matches_python_per_step_with_jittered_dt(name, law, est):
    worst, py, nat = _run(name, law, est)
    assert np.abs(py.f_hat).max() > 0.1  # the loop is in contact: the estimate moves
    print(f"\n{name} {law}/{est}: worst relative difference {worst:.2e}")


@pytest.mark.parametrize(
    "law,est", [("ttc", "sensor"), ("ttca", "sensor"), ("spr", "fuzzy"), ("ttcaf-fb", "fuzzy"),
                ("no-force", "none"), ("sensor", "sensor")],
)  # fmt: skip
def test_other_builtin_laws_match_on_the_ur5(law, est):
    _run("ur5", law, est, n=120, seed=1)


def test_ttca_with_the_momentum_observer_matches_from_the_same_state():
    """This law's own recursion (force loop on the observer's estimate, the observer on
    the last torque) amplifies a 1e-15 change of the start by about 2.5 per sample on
    this UR5 task, on the Python path alone; so per step, from the same state."""
    _run("ur5", "ttca", "momentum", n=120, seed=2, sync=True)


def test_interleaved_python_steps_and_set_state_see_one_state():
    robot, plant, py, nat = _pair("panda", "ttcaf", "momentum")
    _, _, _, _, traj = _setup("panda")
    q, v = traj.q[0].copy(), traj.v[0].copy()
    for c in (py, nat):
        c.reset(0.0, q, v)
    f = np.array([0.3, -0.2, 1.5])
    for k in range(40):
        if k % 5 == 4:  # a Python step on the compiled controller
            nat.step_backend = "python"
        if k == 20:  # a state set from outside, on both
            x = py.get_state() * 1.01
            py.set_state(x)
            nat.set_state(x)
        py.step(k * py.dt, traj.q[k], traj.v[k], f)
        nat.step(k * nat.dt, traj.q[k], traj.v[k], f)
        nat.step_backend = "native"
        _compare(py, nat, f"sample {k}")
    # the estimator's own arrays are the compiled state's
    _close(py.estimator.residual, nat.estimator.residual, "residual")


def test_reset_restarts_the_compiled_state():
    robot, plant, py, nat = _pair("ur5", "ttcaf", "fuzzy")
    _, _, _, _, traj = _setup("ur5")
    f = np.array([0.0, 0.0, 2.0])
    q0, v0 = traj.q[0].copy(), traj.v[0].copy()
    nat.reset(0.0, q0, v0)
    for k in range(30):
        nat.step(k * nat.dt, traj.q[k], traj.v[k], f)
    nat.reset(0.0, q0, v0)
    py.reset(0.0, q0, v0)
    for k in range(30):
        py.step(k * py.dt, traj.q[k], traj.v[k], f)
        nat.step(k * nat.dt, traj.q[k], traj.v[k], f)
        _compare(py, nat, f"sample {k} after reset")


def test_bad_samples_raise_and_leave_the_compiled_state_unchanged():
    robot, plant, py, nat = _pair("planar-2link", "ttcaf", "momentum")
    _, _, _, _, traj = _setup("planar-2link")
    for c in (py, nat):
        c.reset(0.0, traj.q[0], traj.v[0])
        c.step(0.0, traj.q[0], traj.v[0])
    s0 = nat.get_state()
    bad = [
        dict(q=np.array([np.nan, 0.0])),
        dict(q=np.zeros(3)),
        dict(dt=1.5e-3),
        dict(tau_measured=np.array([np.inf, 0.0])),
    ]
    for b in bad:
        args = dict(q=traj.q[1], v=traj.v[1], dt=None, tau_measured=None) | b
        msgs = []
        for c in (py, nat):
            with pytest.raises(InvalidSample) as exc:
                c.step(
                    py.dt, args["q"], args["v"], dt=args["dt"], tau_measured=args["tau_measured"]
                )  # noqa: E501
            msgs.append(str(exc.value))
        assert msgs[0] == msgs[1]
    np.testing.assert_array_equal(nat.get_state(), s0)


def test_a_sample_past_the_reference_raises_on_both_paths():
    robot, plant, py, nat = _pair("planar-2link", "ttcaf", "fuzzy")
    _, _, _, _, traj = _setup("planar-2link")
    msgs = []
    for c in (py, nat):
        c.reset(0.0, traj.q[0], traj.v[0])
        with pytest.raises(ReferenceEnded) as exc:
            c.step(len(traj) * c.dt, traj.q[0], traj.v[0])
        msgs.append(str(exc.value))
        with pytest.raises(ReferenceEnded):
            c.step(-0.01, traj.q[0], traj.v[0])
    assert msgs[0] == msgs[1]


def test_simulate_past_the_reference_raises_on_both_backends():
    """The compiled loop used to clamp the reference sample where Python raised."""
    robot, plane, contact, task, traj = _setup("planar-2link")
    msgs = []
    for backend in ("python", "native"):
        ctrl = make_controller("ttcaf", robot, task, traj, gains=Gains.paper())
        config = SimulationConfig(duration=len(traj) * traj.dt + 0.05, backend=backend)
        with pytest.raises(ReferenceEnded) as exc:
            simulate(robot, plane, contact, ctrl, config, traj.q[0])
        msgs.append(str(exc.value))
    assert msgs[0] == msgs[1]


def test_what_is_not_covered_says_why_and_native_refuses_it():
    robot, plane, contact, task, traj = _setup("ur5")
    c = make_controller("ttcaf", robot, task, traj, estimator="momentum-corrected")
    c.reset(0.0, traj.q[0], traj.v[0])
    assert "momentum-corrected" in c.step_backend_reason
    c.step_backend = "native"
    with pytest.raises(ConfigurationError, match="momentum-corrected"):
        c.reset(0.0, traj.q[0], traj.v[0])
    c.step_backend = "fast"
    with pytest.raises(ConfigurationError, match="step_backend"):
        c.reset(0.0, traj.q[0], traj.v[0])


def test_simulate_python_loop_keeps_the_python_step_and_the_users_choice():
    robot, plane, contact, task, traj = _setup("planar-2link")
    ctrl = make_controller("ttcaf", robot, task, traj, gains=Gains.paper())
    config = SimulationConfig(duration=0.05, backend="python")
    r = simulate(robot, plane, contact, ctrl, config, traj.q[0])
    assert r.metrics["backend"] == "python"
    assert ctrl.step_backend == "auto" and "step_backend" not in ctrl.__dict__
    ctrl.step_backend = "native"
    simulate(robot, plane, contact, ctrl, replace(config, backend="python"), traj.q[0])
    assert ctrl.step_backend == "native"


def test_lists_strided_arrays_and_a_missing_measurement_take_the_checked_entry():
    robot, plant, py, nat = _pair("ur5", "ttcaf", "fuzzy")
    _, _, _, _, traj = _setup("ur5")
    for c in (py, nat):
        c.reset(0.0, traj.q[0], traj.v[0])
    wide = np.repeat(traj.q[:40], 2, axis=1)  # rows whose [::2] is a strided view of q
    for k in range(40):
        qs = wide[k, ::2] if k % 2 else traj.q[k].tolist()
        f = [0.1, 0.0, 1.0 + 0.01 * k]
        tau_py = py.step(k * py.dt, qs, traj.v[k], f, dt=py.dt)
        tau_nat = nat.step(k * nat.dt, qs, traj.v[k], f, dt=nat.dt)
        _close(tau_py, tau_nat, f"tau sample {k}")
        _compare(py, nat, f"sample {k}")
    robot, plant, py, nat = _pair("ur5", "sensor", "sensor")
    msgs = []
    for c in (py, nat):
        c.reset(0.0, traj.q[0], traj.v[0])
        with pytest.raises(ConfigurationError) as exc:
            c.step(0.0, traj.q[0], traj.v[0])
        msgs.append(str(exc.value))
    assert msgs[0] == msgs[1] and "f_measured" in msgs[0]


def test_a_copied_or_pickled_controller_steps_on_from_the_copied_state():
    import copy
    import pickle

    robot, plant, py, nat = _pair("planar-2link", "ttcaf", "momentum")
    _, _, _, _, traj = _setup("planar-2link")
    for c in (py, nat):
        c.reset(0.0, traj.q[0], traj.v[0])
        for k in range(10):
            c.step(k * c.dt, traj.q[k], traj.v[k], np.array([0.5, 0.0, 0.0]))
    # the reference keeps the Robot: a copied Robot's compute() gives another h (its
    # scratch arrays no longer alias its Data), which is not this test's subject
    keep = {id(robot): robot}
    for clone in (copy.deepcopy(nat, dict(keep)), pickle.loads(pickle.dumps(nat))):
        py2 = copy.deepcopy(py, dict(keep))
        assert clone.step_backend_reason is None
        for k in range(10, 20):
            f = np.array([0.5, 0.0, 0.0])
            py2.step(k * py.dt, traj.q[k], traj.v[k], f)
            clone.step(k * py.dt, traj.q[k], traj.v[k], f)
            _compare(py2, clone, f"copied, sample {k}")
