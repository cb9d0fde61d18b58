"""The built-in modes that used to fall back to the Python loop, on the compiled path.

The controller's own joint friction model (``JointFrictionTerm``: a calibrated run's
identified friction). Per step on random states (the compiled law of ``simulate`` and the
robot loop's compiled ``Controller.step``) to 1e-12 relative, and a closed loop sample by
sample to 1e-9 (the ``rho r`` term amplifies round-off along a run).
"""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest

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


def _close(a, b, what):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(float(np.linalg.norm(a)), 1e-9)
    err = float(np.linalg.norm(a - b))
    assert err <= RTOL * scale, f"{what}: |python - native| = {err:.3g}, |python| = {scale:.3g}"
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
