"""The controller protocol (issue 14): BaseController, the step record, the watchdog."""

from __future__ import annotations

import numpy as np
import pytest
from two_link import h_cf

from ttcaf_pin import make_controller, paper_scenario, simulate
from ttcaf_pin.controllers import CONTROLLERS, register_controller
from ttcaf_pin.exceptions import ConfigurationError, InvalidSample, ReferenceEnded, ScenarioError
from ttcaf_pin.protocol import BaseController, StepRecord
from ttcaf_pin.watchdog import Watchdog


class PD(BaseController):
    """Joint PD plus gravity on the bare protocol: no estimator, no gains object."""

    name = "test-pd"

    def __init__(self, robot, task, trajectory, *, kp: float = 400.0, kd: float = 40.0):
        super().__init__(robot, task, trajectory)
        self.kp, self.kd = kp, kd
        self._data = robot.model.createData()

    def reset(self, t0, q, v):
        self.last.q_d[:] = self.traj.q[0]

    def step(self, t, q, v, f_measured=None, *, dt=None, tau_measured=None):
        import pinocchio as pin

        k = int(round(t / self.dt))
        rec = self.last
        rec.q_d, rec.v_d = self.traj.q[k], self.traj.v[k]
        np.subtract(rec.q_d, q, out=rec.e)
        np.subtract(rec.v_d, v, out=rec.edot)
        g = pin.computeGeneralizedGravity(self.robot.model, self._data, q)
        tau = g + self.kp * rec.e + self.kd * rec.edot
        rec.tau = tau
        return tau


@pytest.fixture
def pd():
    register_controller(PD)
    yield PD
    CONTROLLERS.pop("test-pd", None)


def test_registry_refuses_classes_off_the_protocol():
    class Half(BaseController):  # no step
        name = "test-half"

        def reset(self, t0, q, v):
            pass

    with pytest.raises(ConfigurationError, match="abstract method.*step"):
        register_controller(Half)
    with pytest.raises(ConfigurationError, match="BaseController subclass"):
        register_controller(type("Duck", (), {"name": "test-duck", "step": None}))
    assert "test-half" not in CONTROLLERS and "test-duck" not in CONTROLLERS


def test_a_protocol_controller_runs_from_a_scenario_and_is_logged_from_its_record(pd):
    sc = paper_scenario("test-pd", **{"controller.kp": 300.0, "duration": 0.3})
    b = sc.build()
    assert type(b["controller"]) is PD and b["controller"].kp == 300.0
    r = sc.run()
    assert r.controller == "test-pd" and r.estimator == "none"
    # the log is the record: e = q_d - q and tau = g(q) + kp e + kd edot, sample by sample
    traj = b["trajectory"]
    np.testing.assert_allclose(r.e, traj.q[: len(r.t)] - r.q, atol=1e-15)
    g = np.array([h_cf(q, np.zeros(2)) for q in r.q])
    np.testing.assert_allclose(r.tau, g + 300.0 * r.e + 40.0 * r.edot, rtol=1e-12, atol=1e-9)
    assert np.all(r.f_hat == 0.0)
    with pytest.raises(ScenarioError, match="takes no estimator"):
        paper_scenario("test-pd", **{"estimator.type": "momentum", "duration": 0.1}).build()


def test_a_protocol_controller_runs_in_a_serial_sweep(pd):
    from ttcaf_pin.sweep import run_sweep

    spec = {
        "base": "paper",
        "set": {"duration": 0.2, "window": [0.1, 0.2], "controller.type": "test-pd"},
        "axes": {"controller.kp": [200.0, 400.0]},
    }
    table = run_sweep(spec, executor="serial")
    assert table.stats["failed"] == 0, table.rows
    peaks = [row["force_error_peak_pct"] for row in table]
    assert len(peaks) == 2 and all(np.isfinite(peaks))


def test_a_protocol_controller_runs_in_a_comparison(pd):
    from ttcaf_pin.compare import comparison_table, run_rows

    sc = paper_scenario(**{"duration": 0.2})
    res = run_rows(sc, rows=["no-force", "test-pd"])
    assert res["test-pd"].controller == "test-pd" and res["test-pd"].estimator == "none"
    assert "test-pd" in comparison_table(res, paper=False)


def test_the_record_is_one_object_filled_in_place():
    b = paper_scenario(duration=0.05).build()
    ctrl, q0 = b["controller"], b["q0"]
    ctrl.reset(0.0, q0, np.zeros(2))
    rec = ctrl.last
    assert isinstance(rec, StepRecord)
    tau = ctrl.step(0.0, q0, np.zeros(2))
    tau2 = ctrl.step(1e-3, q0, np.zeros(2))
    assert ctrl.last is rec and rec.tau is tau2 and tau is not tau2
    # the old attribute names read the record
    assert ctrl.f_hat is rec.f_hat and ctrl.q_d is rec.q_d and ctrl.saturated is rec.saturated
    kept = rec.copy()
    ctrl.step(2e-3, q0, np.zeros(2))
    assert not np.shares_memory(kept.f_hat, rec.f_hat)


def test_no_silent_clamping_past_the_end_of_the_reference():
    b = paper_scenario(duration=0.01).build()
    ctrl, q0 = b["controller"], b["q0"]
    ctrl.reset(0.0, q0, np.zeros(2))
    ctrl.step(0.01, q0, np.zeros(2))  # the last sample is inside
    with pytest.raises(ReferenceEnded, match=r"outside the joint reference.*\[0, 0.01\]"):
        ctrl.step(0.0125, q0, np.zeros(2))
    with pytest.raises(ReferenceEnded):
        ctrl.step(-0.002, q0, np.zeros(2))
    traj = b["trajectory"]  # the lookup the controllers use, and the same refusal
    assert traj.index(0.0104) == 10 and traj.index(0.0) == 0
    with pytest.raises(ReferenceEnded):
        traj.index(0.0106)


# ---------------------------------------------------------------- watchdog
def _loop_samples(b, n):
    """The states of a closed loop on the paper arm (the samples a robot would send)."""
    r = simulate(
        b["robot"], b["plane"], b["contact"], b["controller"],
        _config(b, n), b["q0"],
    )  # fmt: skip
    return list(zip(r.t, r.q, r.v, strict=True))


def _config(b, n):
    import dataclasses

    return dataclasses.replace(b["config"], duration=n * 1e-3)


def _fresh(b):
    c = b["controller"]
    return make_controller("ttcaf", b["robot"], b["task"], b["trajectory"], gains=c.gains)


def test_watchdog_holds_gravity_on_a_nan_and_resumes_as_if_it_never_came():
    b = paper_scenario(duration=0.2).build()
    samples = _loop_samples(b, 120)
    bad = 100
    ref = _fresh(b)  # the uninterrupted run: sample 100 never reaches it
    wd = Watchdog(_fresh(b))
    plain = _fresh(b)
    for c in (ref, wd, plain):
        c.reset(0.0, b["q0"], np.zeros(2))
    taus = {"ref": [], "wd": [], "plain": []}
    for k, (t, q, v) in enumerate(samples):
        if k == bad:
            q_nan = np.array([np.nan, q[1]])
            with pytest.raises(InvalidSample, match="non-finite q"):
                plain.step(t, q_nan, v)  # without the watchdog: raises, once
            held = wd.step(t, q_nan, v)
            # gravity at the last valid q, from the closed form
            np.testing.assert_allclose(held, h_cf(samples[k - 1][1], np.zeros(2)), rtol=1e-12)
            assert wd.last.held and wd.last.reason == "invalid sample"
            np.testing.assert_array_equal(wd.last.tau, held)
            continue
        taus["ref"].append(ref.step(t, q, v).copy())
        taus["wd"].append(wd.step(t, q, v).copy())
        taus["plain"].append(plain.step(t, q, v).copy())
        assert not wd.last.held
    after = bad  # index of sample bad + 1 in the lists (sample `bad` is missing)
    assert np.all(np.isfinite(taus["wd"][after]))
    np.testing.assert_allclose(taus["wd"][after], taus["ref"][after], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.array(taus["plain"]), np.array(taus["ref"]), rtol=1e-12)
    assert wd.holds == 1 and wd.consecutive == 0
    # the sample that was skipped matters: a run that saw it differs (the check can fail)
    seen = _fresh(b)
    seen.reset(0.0, b["q0"], np.zeros(2))
    tau_seen = [seen.step(t, q, v) for t, q, v in samples[: bad + 2]][-1]
    assert np.max(np.abs(tau_seen - taus["ref"][after])) > 1e-6


def test_watchdog_missed_deadline_timeout_and_report():
    b = paper_scenario(duration=0.05).build()
    wd = Watchdog(_fresh(b), timeout=0.0025)
    q0 = b["q0"]
    wd.reset(0.0, q0, np.zeros(2))
    wd.step(0.0, q0, np.zeros(2), dt=1e-3)
    tau = wd.step(1e-3, q0, np.zeros(2), dt=3.5e-3)  # woke up late
    np.testing.assert_allclose(tau, h_cf(q0, np.zeros(2)), rtol=1e-12)
    assert wd.last.reason == "missed deadline"
    wd.step(2e-3, [0.0, 0.0, 0.0], np.zeros(2))  # wrong size
    assert wd.consecutive == 2
    with pytest.raises(InvalidSample, match="watchdog: 3 samples held.*timeout"):
        wd.step(3e-3, q0, np.full(2, np.inf))
    assert np.all(np.isfinite(wd.step(4e-3, q0, np.zeros(2), dt=1e-3)))
    assert wd.consecutive == 0 and not wd.last.held
    (msg,) = wd.warnings()
    assert "held the gravity torque on 3 samples" in msg and "missed deadline: 1" in msg


def test_watchdog_in_simulate_reports_its_holds():
    b = paper_scenario(duration=0.1).build()

    class Flaky(Watchdog):
        def step(self, t, q, v, f_measured=None, **kw):
            if abs(t - 0.05) < 1e-9:
                q = np.full(2, np.nan)  # a driver glitch
            return super().step(t, q, v, f_measured, **kw)

    r = simulate(b["robot"], b["plane"], b["contact"], Flaky(b["controller"]), b["config"], b["q0"])
    k = int(round(0.05 / 1e-3))
    np.testing.assert_allclose(r.tau[k], h_cf(r.q[k - 1], np.zeros(2)), rtol=1e-12)
    assert any("watchdog held the gravity torque on 1 samples" in w for w in r.metrics["warnings"])
    assert np.all(np.isfinite(r.tau))
