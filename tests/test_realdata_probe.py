"""The momentum observer's gain in a simulated run from the noise it measures (issue 27).

``ttcaf_pin.realdata.probe``: with ``[simulation] measurement = "realistic"`` the
observer keeps its first seconds of signals, measures their noise and lag, and
switches to the gain at which the noise it passes equals its lag on the task's force.
"""

import math
import warnings

import generality as G
import numpy as np
import pytest

from ttcaf_pin.estimators import make_estimator
from ttcaf_pin.realdata.measurement import MeasurementModel
from ttcaf_pin.realdata.probe import (
    ProbedMomentum,
    force_noise,
    probe_choice,
    probe_masses,
    probe_seconds,
    probed_estimator,
    run_gain,
)
from ttcaf_pin.robot import load_robot
from ttcaf_pin.scenario import Scenario


@pytest.fixture(scope="module")
def ur3():
    return load_robot("ur3")


def test_run_gain_balances_noise_and_lag():
    # K sigma = rate / K  ->  K = sqrt(rate / sigma), at most bandwidth / T
    assert run_gain(1e-3, 4.0, 1e-3) == pytest.approx(math.sqrt(4.0 / 1e-3))
    assert run_gain(1e-9, 100.0, 1e-3) == pytest.approx(500.0)
    assert run_gain(1e-9, 100.0, 1e-3, bandwidth=0.2) == pytest.approx(200.0)
    assert probe_seconds(10.0) == 2.5 and probe_seconds(60.0) == 3.0


def test_probe_measures_what_the_loop_receives(ur3):
    """The measurement model on a smooth motion: the probe's noise and lag of the loop's
    velocity (the difference of the quantised q) against the plant's true velocity."""
    robot, T, n = ur3, 1e-3, 2500
    t = np.arange(n) * T
    w = 2.0 * math.pi * 0.7
    amp = 0.05 * (1.0 + np.arange(robot.nv) / robot.nv)
    Q = robot.posture + amp * np.sin(w * t)[:, None]
    V = amp * w * np.cos(w * t)[:, None]
    mm = MeasurementModel()
    mm.start(robot.nv, T, np.random.default_rng(3))
    assert mm.velocity_source == "difference"
    rows = [mm.measure(robot, Q[k], V[k]) for k in range(n)]
    qm = np.array([r[0] for r in rows])
    vm = np.array([r[1] for r in rows])
    c = probe_choice(robot, t, qm, vm, T, rate=5.0)
    assert c["stale_samples"] / n == pytest.approx(mm.repeat + mm.skip, abs=0.02)
    assert c["q_quantum_rad"] == pytest.approx(mm.q_quantum, rel=1e-3)
    assert c["velocity_lag_ms"] == pytest.approx(0.5, abs=0.25)  # a backward difference
    # against the truth, on the same samples (fresh ones)
    fresh = np.ones(n, dtype=bool)
    fresh[1:] = np.any(qm[1:] != qm[:-1], axis=1)
    use = fresh.copy()
    use[: n // 10] = False
    true_err = np.sqrt(np.mean((vm - V)[use] ** 2))
    assert c["velocity_noise_rad_s"] == pytest.approx(true_err, rel=0.3)
    sigma_true = force_noise(probe_masses(robot, qm, use), vm, V, 1e-6)
    assert c["force_noise_Ns"] == pytest.approx(sigma_true, rel=0.3)
    assert c["gain"] == pytest.approx(math.sqrt(5.0 / c["force_noise_Ns"]))
    # a constant desired force: nothing to balance the noise with, the default stays
    c0 = probe_choice(robot, t, qm, vm, T, rate=0.0)
    assert c0["gain"] is None and "constant" in c0["reason"]


def test_hook_only_for_a_default_momentum_gain_with_realistic_measurements():
    class _Task:
        @staticmethod
        def desired_force(t):
            return np.array([0.0, 0.0, -(7.0 + 3.0 * math.sin(math.pi * t))])

    mo = make_estimator("momentum")
    assert probed_estimator(mo, "exact", _Task, 10.0) is mo
    given = make_estimator("momentum", gain=40.0)
    assert probed_estimator(given, "realistic", _Task, 10.0) is given
    fz = make_estimator("fuzzy")
    assert probed_estimator(fz, "realistic", _Task, 10.0) is fz
    p = probed_estimator(mo, "realistic", _Task, 10.0)
    assert isinstance(p, ProbedMomentum) and p.probe == 2.5
    assert p.rate == pytest.approx(3.0 * math.pi / math.sqrt(2.0), rel=1e-3)


def _run(meas, **est):
    d = G.case("planar-2link", "table", "spring", "momentum", robot=load_robot("planar-2link"))
    d["duration"] = 2.0
    d["estimator"].update(est)
    d["simulation"] = {"measurement": meas}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return Scenario.from_dict(d).run()


def test_realistic_run_switches_to_the_derived_gain():
    r = _run("realistic")
    tuned = r.metrics["tuning"]["estimator"]
    c = tuned["gain_choice"]
    assert c["gain"] is not None and 0.0 < c["gain"] < c["default_gain"]
    assert tuned["gain"] == c["gain"] and tuned["gain_rule"].startswith("sqrt(f_dot / sigma_F)")
    for k in ("force_noise_Ns", "momentum_noise_Nms", "velocity_noise_rad_s", "velocity_lag_ms"):
        assert c[k] is not None
    # the residual is kept at the switch: no step in the estimate there
    k = int(round(c["probe_s"] / r.config.dt))  # first sample at the new gain
    df = np.linalg.norm(np.diff(r.f_hat, axis=0), axis=1)
    assert df[k - 1] <= df[k - 101 : k - 1].max()
    # exact measurements, and a gain the scenario sets: no probe
    assert "gain_choice" not in _run("exact").metrics["tuning"]["estimator"]
    assert _run("realistic", gain=40.0).metrics["tuning"]["estimator"]["gain_rule"] == "given"
    assert r.metrics["estimator"] == "momentum"
