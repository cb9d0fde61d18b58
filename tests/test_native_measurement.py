"""The realistic measurement model on the compiled loop (src/measurement.hpp, issue 25).

``[simulation] measurement = "realistic"`` (:class:`~ttcaf_pin.realdata.measurement.
MeasurementModel`) runs compiled: its random numbers are drawn upfront in the Python loop's
order (``MeasurementModel.native_spec``), and the momentum observer's probe
(:class:`~ttcaf_pin.realdata.probe.ProbedMomentum`) is recorded by the compiled loop, which
stops after the probe's last sample for Python to choose the gain and resumes with it.

* The measurement itself, per sample: the true states of a Python run through the compiled
  model give bitwise the ``(q, v)`` the Python model gives (the same stream, the same
  interpolation, quantisation and differences; continuous joints on the Kinova).
* The closed loop, sample by sample to 1e-9, up to the first sample where the two runs'
  *measured* signals differ. The quantised measurement makes the loop discontinuous: the
  controller does not see the plant's round-off (the exact loop's feedback corrects it),
  which grows until a true joint angle of one run crosses a rounding boundary of
  ``q_quantum`` that the other's does not, and from there the runs differ by a quantum
  step. Two *Python* runs whose starts differ by 1e-15 rad do the same (the approach case
  below: contact detected at 2.229 / 2.231 s, peak error 3.85-4.03 %), so after that
  sample the compiled run's metrics are compared with that spread, measured.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ttcaf_pin import native
from ttcaf_pin.realdata.measurement import MeasurementModel
from ttcaf_pin.scenario import Scenario, paper_scenario
from ttcaf_pin.sim.plant import Plant
from ttcaf_pin.simulation import simulate

pytestmark = [
    pytest.mark.skipif(not native.available(), reason="no compiled extension"),
    pytest.mark.filterwarnings("ignore::ttcaf_pin.exceptions.RunWarning"),  # short runs
]

ROOT = Path(__file__).resolve().parents[1]
LOGS = ("q", "v", "tau", "f", "f_hat", "e", "edot", "v_d", "p", "delta")
REAL = {"simulation.measurement": "realistic"}


def _ur5():
    return Scenario.from_toml(ROOT / "examples" / "ur5_table.toml").replace(duration=1.5, **REAL)


def _tilted():
    return Scenario.from_toml(ROOT / "examples" / "tilted_plane.toml").replace(
        duration=6.0, window=[3.0, 6.0], **REAL
    )


def _paper():
    return paper_scenario(duration=2.0).replace(**REAL)


def _kinova():
    import generality as G

    d = G.case("kinova", "wall", "kelvin-voigt", "momentum")
    return Scenario.from_dict({**d, "duration": 1.0, "simulation": {"measurement": "realistic"}})


def _build(sc: Scenario, backend: str, dq0: float = 0.0):
    """One build of ``sc`` (its joint reference planned by the Python planner for both
    backends: the compiled planner's differs by round-off), the run's backend ``backend``."""
    b = sc.replace(**{"simulation.backend": "python"}).build()
    b["config"] = replace(b["config"], backend=backend)
    q0 = np.array(b["q0"], dtype=float)
    q0[min(1, q0.size - 1)] += dq0
    return b, q0


def _run(sc: Scenario, backend: str, dq0: float = 0.0):
    b, q0 = _build(sc, backend, dq0)
    window = None if sc.window is None else tuple(sc.window)
    r = simulate(b["robot"], b["plane"], b["contact"], b["controller"], b["config"], q0,
                 window=window)  # fmt: skip
    assert r.metrics["backend"] == backend, r.metrics.get("backend_reason")
    return r, b


def _measured(robot, config, r, n=None, model=None):
    """The Python model's measured ``(q, v)`` of each sample from ``r``'s true states."""
    mm = model or MeasurementModel()
    mm.start(robot.nv, config.dt, np.random.default_rng(config.seed))
    n = len(r.t) if n is None else n
    out = [mm.measure(robot, r.q[k], r.v[k]) for k in range(n)]
    return np.array([o[0] for o in out]), np.array([o[1] for o in out])


@pytest.mark.parametrize("make", [_ur5, _tilted, _paper, _kinova], ids=lambda f: f.__name__[1:])
@pytest.mark.parametrize("lag", [0.005, 0.0004], ids=("difference", "recorded"))
def test_the_compiled_measurement_is_the_python_one_bitwise(make, lag):
    """Default model (the loop's velocity the difference of the measured q) and one whose
    lag is below half a period (the recorded velocity: interpolated, its noise added)."""
    sc = make()
    r, b = _run(sc, "python")
    robot, config = b["robot"], b["config"]
    model = MeasurementModel(velocity_lag=lag)
    assert model.loop_velocity(config.dt) == ("difference" if lag > 0.001 else "recorded")
    qm, vm = _measured(robot, config, r, model=MeasurementModel(velocity_lag=lag))
    spec = model.native_spec(robot, config.dt, len(r.t), np.random.default_rng(config.seed))
    assert 0.08 < np.mean(spec["stale"]) < 0.18  # repeat + skip: 13 %
    b2, _ = _build(sc, "native")
    ctrl = b2["controller"]
    ctrl.reset(0.0, b2["q0"], np.zeros(robot.nv))
    loop = native.NativeLoop(ctrl, Plant(robot, b2["plane"], b2["contact"]), len(r.t))
    for k in range(len(r.t)):
        q_c, v_c = loop.measure(spec if k == 0 else None, k, r.q[k], r.v[k])
        np.testing.assert_array_equal(q_c, qm[k], err_msg=f"q, sample {k}")
        np.testing.assert_array_equal(v_c, vm[k], err_msg=f"v, sample {k}")
    if robot.nq != robot.nv:  # continuous joints: cos / sin of a rounded angle
        a = robot.angles_from_qs(qm)
        np.testing.assert_allclose(a, np.round(a / 1e-6) * 1e-6, rtol=0, atol=1e-12)


def _first_flip(robot, config, py, nat) -> int:
    """The first sample where the two runs' measured signals differ (a rounding boundary
    crossed by one run only), or the run's length."""
    qa, va = _measured(robot, config, py)
    qb, vb = _measured(robot, config, nat)
    bad = np.flatnonzero(np.any(np.abs(qa - qb) > 1e-9, axis=1)
                         | np.any(np.abs(va - vb) > 1e-6, axis=1))  # fmt: skip
    return int(bad[0]) if bad.size else len(py.t)


def _close(a, b, what, upto, rel=1e-9):
    a, b = np.asarray(a, dtype=float)[:upto], np.asarray(b, dtype=float)[:upto]
    scale = max(float(np.abs(a).max()), 1e-9)
    err = np.abs(a - b).reshape(len(a), -1).max(axis=1)
    k = int(np.argmax(err))
    assert err[k] <= rel * scale, (what, k, float(err[k]), scale)


def _choices_equal(a, b):
    assert a.keys() == b.keys()
    for key in a:
        x, y = a[key], b[key]
        if isinstance(x, float):
            assert y == pytest.approx(x, rel=1e-9, abs=1e-12), key
        elif isinstance(x, list):
            np.testing.assert_allclose(y, x, rtol=1e-9, atol=1e-12, err_msg=key)
        else:
            assert x == y, key


@pytest.mark.parametrize("make", [_ur5, _paper], ids=("ur5", "paper"))
def test_a_realistic_run_compiled_equals_python_sample_by_sample(make):
    """No rounding boundary crossed by one run only in these: the whole run to 1e-9, and
    the metrics."""
    sc = make()
    py, b = _run(sc, "python")
    nat, _ = _run(sc, "native")
    assert nat.metrics.get("backend_reason") is None
    n = len(py.t)
    assert _first_flip(b["robot"], b["config"], py, nat) == n
    for key in LOGS:
        _close(getattr(py, key), getattr(nat, key), key, n)
    for key, x in py.metrics.items():
        if isinstance(x, float) and key not in ("wall_time_s", "real_time_factor"):
            assert nat.metrics[key] == pytest.approx(x, rel=1e-7, abs=1e-12), key
    assert nat.metrics["tuning"] == py.metrics["tuning"]


def test_the_probe_and_the_approach_hold_compiled_equal_python():
    """The tilted plane on realistic signals: the approach holds for the probe (0.6 s),
    the probe's gain, its confirmation samples; sample by sample to 1e-9 up to the first
    rounding boundary one run crosses alone, or to where two Python runs whose starts
    differ by 1e-15 rad are 1e-9 apart (the loop on quantised signals amplifies round-off
    about tenfold per 0.2 s there: 1e-12 of q at 1 s, 1e-9 at 1.4 s), after the probe;
    then the metrics within those two runs' spread."""
    sc = _tilted()
    py, b = _run(sc, "python")
    nat, bn = _run(sc, "native")
    assert nat.metrics.get("backend_reason") is None
    est_py, est_nat = b["controller"].estimator, bn["controller"].estimator
    assert type(est_nat).__name__ == "ProbedMomentum" and est_nat.probe_ended
    probe = est_py.probe_samples
    # two Python runs whose starts differ by 1e-15 rad: how far round-off is predictable
    others = [_run(sc, "python", d)[0] for d in (1e-15, -1e-15)]
    flip = _first_flip(b["robot"], b["config"], py, nat)
    for key in LOGS:
        x = getattr(py, key).reshape(len(py.t), -1)
        apart = np.max([np.abs(x - getattr(o, key).reshape(x.shape)).max(axis=1)
                        for o in others], axis=0)  # fmt: skip
        far = np.flatnonzero(apart > 1e-9 * max(float(np.abs(x).max()), 1e-9))
        horizon = min(flip, int(far[0]) if far.size else flip)
        assert horizon > probe + 500, (key, horizon, probe)  # the probe and its switch
        _close(getattr(py, key), getattr(nat, key), key, horizon)
    t_py, t_nat = py.metrics["tuning"]["estimator"], nat.metrics["tuning"]["estimator"]
    _choices_equal(t_py["gain_choice"], t_nat["gain_choice"])
    assert t_nat["gain"] == pytest.approx(t_py["gain"], rel=1e-9)
    assert t_nat["gain"] < t_nat["gain_choice"]["default_gain"]  # the switch happened
    assert est_nat.gain == pytest.approx(est_py.gain, rel=1e-9)
    a_py, a_nat = py.metrics["approach"], nat.metrics["approach"]
    assert a_nat["hold_s"] == a_py["hold_s"] == pytest.approx(0.6)
    confirm = math.ceil(1 / (t_py["gain"] * 1e-3))
    assert a_nat["confirm_samples"] == a_py["confirm_samples"] == confirm
    assert bn["controller"].task.confirm_samples == a_py["confirm_samples"]
    # after the flip: the compiled run within the Python runs' own spread
    spread = [o.metrics for o in others]
    for key in ("force_error_peak_pct", "force_error_rms_pct", "force_estimate_rms_error",
                "contact_detected_s", "first_contact_s", "impact_peak_force_N"):  # fmt: skip
        x = py.metrics[key]
        width = max(abs(m[key] - x) for m in spread)
        assert abs(nat.metrics[key] - x) <= 2.0 * width + 1e-9 * abs(x), (key, x, width)


def test_the_probe_is_simulate_only_and_a_given_gain_needs_none():
    """The robot loop's compiled step does not record a probe; a gain in the file: no probe,
    the realistic measurement compiled all the same."""
    sc = _tilted().replace(duration=1.0, window=[0.5, 1.0])
    b, q0 = _build(sc, "native")
    ctrl = b["controller"]
    ctrl.reset(0.0, q0, np.zeros(b["robot"].nv))
    assert native.controller_supports(ctrl) is None
    assert "simulate only" in native.controller_supports(ctrl, per_step=True)
    r, b = _run(sc.replace(**{"estimator.gain": 40.0}), "native")
    assert type(b["controller"].estimator).__name__ == "MomentumObserver"
    assert r.metrics["tuning"]["estimator"]["gain_rule"] == "given"
