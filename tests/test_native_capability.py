"""Which controllers and estimators the compiled paths cover: by capability, not exact type.

A user subclass of a built-in law that changes only a rule (here the gain rule) keeps the
compiled loop of ``simulate`` and the compiled robot-loop step, with the Python path's
results per step; a user estimator, or a subclass of a built-in one that overrides its
math, falls back to Python with a reason that names it.
"""

from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest

from ttcaf_pin import native
from ttcaf_pin.control import TTCAF, Controller, Gains, Watchdog
from ttcaf_pin.estimators import ForceEstimator, MomentumObserver
from ttcaf_pin.exceptions import ConfigurationError
from ttcaf_pin.paths.force import PiecewiseLinearForce
from ttcaf_pin.reference import TaskReference
from ttcaf_pin.scenario import paper_scenario
from ttcaf_pin.simulation import simulate

if not native.available():
    if os.environ.get("CI") == "true":
        raise RuntimeError(f"CI needs the compiled extension: {native.unavailable_reason()}")
    pytest.skip(
        f"compiled extension absent: {native.unavailable_reason()}", allow_module_level=True
    )

KAPPA = 60.0  # 1/s: the user's gain rule (the default is 0.1 / dt = 100 1/s)


class SofterTTCAF(TTCAF):
    """A user law: TTCAF with another gain rule (not registered)."""

    name = "softer-ttcaf-test"

    def default_gains(self, robot, task, trajectory, identifier):
        return Gains.default_for(robot, trajectory.q[0], kappa=KAPPA, dt=trajectory.dt)


class QuietEstimator(ForceEstimator):
    """A user estimator: no compiled form."""

    name = "quiet-estimator-test"

    def update(self, t, terms, v, r, tau_prev, f_measured):
        self.f_hat[:] = 0.0
        return self.f_hat


class SlowMomentum(MomentumObserver):
    """A built-in estimator with its own math: update overridden."""

    name = "slow-momentum-test"

    def update(self, t, terms, v, r, tau_prev, f_measured):
        return super().update(t, terms, v, r, tau_prev, f_measured)


class RetunedMomentum(MomentumObserver):
    """A built-in estimator with only another tuning rule: compiled."""

    name = "retuned-momentum-test"

    def reset(self, robot, plane, dt, q, v, hints=None):
        self.bandwidth = 0.3
        super().reset(robot, plane, dt, q, v, hints)


@pytest.fixture(scope="module")
def paper():
    return paper_scenario("ttcaf", duration=0.15).build()


def _law(paper, cls=SofterTTCAF, **kw):
    c = paper["controller"]
    return cls(c.robot, c.task, c.traj, **kw)


def _run(paper, ctrl, backend):
    config = replace(paper["config"], backend=backend)
    return simulate(paper["robot"], paper["plane"], paper["contact"], ctrl, config, paper["q0"])


def test_a_subclass_with_its_own_gain_rule_runs_the_compiled_loop(paper):
    ctrl = _law(paper)
    robot, q0 = paper["robot"], paper["controller"].traj.q[0]
    M = robot.compute(q0, np.zeros(robot.nv)).M
    np.testing.assert_allclose(ctrl.gains.K, KAPPA * 0.5 * (M + M.T))  # the user's rule
    nat = _run(paper, ctrl, "native")
    assert nat.metrics["backend"] == "native" and "backend_reason" not in nat.metrics
    assert ctrl.native_support() is None  # (after its reset: the tuned estimator)
    py = _run(paper, _law(paper), "python")
    for key in ("q", "v", "tau", "f_hat", "e"):
        a, b = getattr(py, key), getattr(nat, key)
        scale = max(float(np.abs(a).max()), 1e-9)
        for k in range(len(a)):  # round-off grows along a run (as tests/test_native.py)
            assert float(np.linalg.norm(a[k] - b[k])) <= 1e-9 * scale, (key, k)


def test_a_subclass_with_its_own_gain_rule_steps_compiled(paper):
    py, nat = _law(paper), _law(paper)
    py.step_backend = "python"
    traj, plant_f = py.traj, np.array([-0.3, 0.0, 0.05])
    for c in (py, nat):
        c.reset(0.0, traj.q[0], traj.v[0] + 0.01)
    assert nat.step_backend_reason is None and py.step_backend_reason == "step_backend = 'python'"
    rng = np.random.default_rng(2)
    for k in range(60):
        q = paper["robot"].integrate(traj.q[k], rng.normal(0.0, 1e-3, traj.q.shape[1]))
        v = traj.v[k] + rng.normal(0.0, 0.01, len(traj.v[k]))
        t = k * py.dt
        tau_py = py.step(t, q, v, plant_f)
        tau_nat = nat.step(t, q, v, plant_f)
        assert float(np.linalg.norm(tau_py - tau_nat)) <= 1e-12 * float(np.linalg.norm(tau_py))
        assert float(np.linalg.norm(py.f_hat - nat.f_hat)) <= 1e-12 * max(
            float(np.linalg.norm(py.f_hat)), 1e-3
        )
    assert nat.compiled_step is not None and type(nat.compiled_step).__name__ != "_Pending"


def test_a_user_estimator_falls_back_to_python_naming_it(paper):
    ctrl = _law(paper, TTCAF, estimator=QuietEstimator(), gains=paper["controller"].gains)
    r = _run(paper, ctrl, "auto")
    assert r.metrics["backend"] == "python"
    assert "quiet-estimator-test" in r.metrics["backend_reason"], r.metrics["backend_reason"]
    with pytest.raises(ConfigurationError, match="quiet-estimator-test"):
        _run(paper, ctrl, "native")
    ctrl.reset(0.0, ctrl.traj.q[0], ctrl.traj.v[0])
    assert "quiet-estimator-test" in ctrl.step_backend_reason


def test_an_estimator_subclass_that_overrides_update_falls_back_one_that_retunes_does_not(
    paper,
):
    gains = paper["controller"].gains
    slow = _law(paper, TTCAF, estimator=SlowMomentum(), gains=gains)
    slow.reset(0.0, slow.traj.q[0], slow.traj.v[0])
    why = slow.step_backend_reason
    assert "slow-momentum-test" in why and "overrides update" in why, why
    retuned = _law(paper, TTCAF, estimator=RetunedMomentum(), gains=gains)
    retuned.reset(0.0, retuned.traj.q[0], retuned.traj.v[0])
    assert retuned.step_backend_reason is None
    assert retuned.native_spec(None)["mo_gain"] == pytest.approx(0.3 / retuned.dt)


def test_a_law_that_overrides_a_term_falls_back_naming_the_term(paper):
    from ttcaf_pin.control.terms import RhoTerm

    class NoRho(RhoTerm):
        def scale(self, *args):
            return 0.0

    ctrl = _law(paper, TTCAF, gains=paper["controller"].gains)
    ctrl.rho_r_term = NoRho(ctrl.gains, True, 1.0 / ctrl.dt)
    ctrl.reset(0.0, ctrl.traj.q[0], ctrl.traj.v[0])
    assert (
        ctrl.step_backend_reason
        == "not covered by the compiled step: rho term NoRho overrides scale"
    )


def test_wrappers_and_protocol_laws_are_not_covered(paper):
    c = paper["controller"]
    # simulate's loop: a watchdog is compiled with its law (which is asked)
    assert native.controller_supports(Watchdog(c)) == native.controller_supports(c)

    class MyWatchdog(Watchdog):
        pass

    why = native.controller_supports(MyWatchdog(c))
    assert why == "controller MyWatchdog is not a built-in law"
    assert "Watchdog" in native.controller_supports(Watchdog(c), per_step=True)
    assert issubclass(SofterTTCAF, Controller)


def test_a_tabulated_force_profile_steps_in_python_with_a_reason(paper):
    """It used to raise a TypeError at the first compiled step (no per-step table)."""
    c = paper["controller"]
    task = c.task
    pw = PiecewiseLinearForce([0.0, 1.0], [0.2, 0.4])
    task2 = TaskReference(task.plane, task.path, pw, task.belief)
    ctrl = TTCAF(c.robot, task2, c.traj, gains=c.gains)
    ctrl.reset(0.0, c.traj.q[0], c.traj.v[0])
    assert "tabulated force profile" in ctrl.step_backend_reason
    tau = ctrl.step(0.0, c.traj.q[0], c.traj.v[0])
    assert np.all(np.isfinite(tau))
    assert native.controller_supports(ctrl) is None  # simulate tabulates it
