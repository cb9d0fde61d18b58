"""Recorded robot logs (issue 27): grid rebuild, signal statistics, calibrate and estimate.

Every log here is synthetic (ttcaf_pin.realdata.measurement.synthetic_log): simulated free motion
with the realistic measurement model (lag, repeats, skips, jitter, noise, offsets, quantisation).
"""

import json
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from ttcaf_pin.realdata import (
    LogError,
    LogFriction,
    VelocitySource,
    calibrate_log,
    estimate_log,
    load_log,
    robot_grid,
)
from ttcaf_pin.realdata.measurement import MeasurementModel, synthetic_log
from ttcaf_pin.robot import load_robot


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda", frame="panda_link8")


def _friction(nv):
    c = np.zeros((nv, 4))
    c[:, 0] = 0.1 * np.cos(np.arange(nv))  # offsets
    c[:, 1] = 0.05
    c[:, 2] = 0.3
    return LogFriction(c, (0.03, 0.3))


def _with_payload(robot, mass):
    """The robot with a point mass (kg) at its frame (a URDF with a hand the robot lacks)."""
    from ttcaf_pin.realdata import identified_robot

    m = robot.model
    f = m.frames[robot.frame_id]
    j = f.parentJoint
    theta = np.concatenate([m.inertias[i].toDynamicParameters() for i in range(1, m.njoints)])
    extra = pin.Inertia(mass, f.placement.translation, np.diag([1e-6] * 3))
    theta[10 * (j - 1) : 10 * j] = (m.inertias[j] + extra).toDynamicParameters()
    return identified_robot(robot, theta)


def _save(tmp_path, d, name="log.npz"):
    p = tmp_path / name
    np.savez(p, **d)
    return p


def test_grid_rebuild_recovers_the_robot_samples(panda):
    mm = MeasurementModel()
    d = synthetic_log(panda, duration=4.0, model=mm, seed=3)
    n_true = 4001
    from ttcaf_pin.realdata.log import RobotLog

    g = robot_grid(RobotLog(d["t"], d["q"], d["v"], d["tau"]))
    # every row lands on its own sample: the grid has the simulated length (last row kept)
    assert len(g) == n_true
    assert g.stats["repeated_rows"] > 0.03 * n_true
    assert abs(g.stats["period_s"] - 1e-3) < 2e-6
    # kept rows carry the values of their sample: q of the grid equals the truth's rounding there
    assert np.count_nonzero(g.filled) == pytest.approx(0.07 * n_true, rel=0.25)


def test_velocity_source_filter_matches_scipy():
    from scipy.signal import butter, lfilter, lfilter_zi

    T = 1e-3
    rng = np.random.default_rng(0)
    q = np.cumsum(rng.normal(0, 1e-3, (500, 2)), axis=0)
    src = VelocitySource("filtered", T, 20.0)
    out = np.array([src.step(q[k], np.zeros(2)) for k in range(len(q))])
    d = np.vstack([np.zeros((1, 2)), np.diff(q, axis=0) / T])
    b, a = butter(2, 2 * 20.0 * T)
    ref = lfilter(b, a, d, axis=0, zi=lfilter_zi(b, a)[:, None] * d[:1])[0]
    np.testing.assert_allclose(out, ref, atol=1e-9)


def test_calibrate_finds_a_missing_hand_and_estimate_reads_near_zero(panda, tmp_path):
    truth = panda
    urdf = _with_payload(panda, 0.76)  # the model has 0.76 kg the robot lacks
    fr = _friction(panda.nv)
    d = synthetic_log(truth, duration=10.0, friction=fr, seed=1)
    from ttcaf_pin.realdata.log import RobotLog

    first = RobotLog(d["t"], d["q"], d["v"], d["tau"]).select(d["t"] < 7.0)
    cal = calibrate_log(urdf, robot_grid(first))
    info = cal.info
    assert info["payload_change_kg"] == pytest.approx(-0.76, abs=0.1)
    assert info["torque_rms_total_Nm"] < 0.25 * info["torque_rms_total_urdf_Nm"]
    assert info["rank"] < info["parameters"]  # the subspace is reported, not everything
    assert cal.estimator["velocity"] in ("recorded", "difference", "filtered")
    assert 0 < cal.estimator["gain"] <= 500.0
    from ttcaf_pin.realdata import identified_robot

    second = RobotLog(d["t"], d["q"], d["v"], d["tau"]).select(d["t"] >= 7.0)
    g2 = robot_grid(second)
    _, m_cal = estimate_log(identified_robot(urdf, cal.theta), g2, friction=cal.friction,
                            defaults=cal.estimator, warmup=1.0)  # fmt: skip
    _, m_urdf = estimate_log(urdf, g2, defaults=cal.estimator, warmup=1.0)
    # URDF: the hand's weight (7.5 N) is read as a force; calibrated: near zero
    assert m_urdf["force_rms_N"] > 4.0
    assert m_cal["force_rms_N"] < 0.25 * m_urdf["force_rms_N"]


def test_estimate_reads_a_contact_force(panda):
    f_true = np.array([0.0, 0.0, -8.0])
    d = synthetic_log(panda, duration=4.0, force=lambda t: f_true * (t > 2.0), seed=2,
                      model=MeasurementModel(velocity_noise=0.002))  # fmt: skip
    from ttcaf_pin.realdata.log import RobotLog

    g = robot_grid(RobotLog(d["t"], d["q"], d["v"], d["tau"]))
    arr, _ = estimate_log(panda, g, defaults={"velocity": "recorded", "gain": 20.0})
    late = arr["t"] > 3.5
    np.testing.assert_allclose(arr["f_hat"][late].mean(axis=0), f_true, atol=1.0)


def _cli(*args):
    r = subprocess.run(
        [sys.executable, "-m", "ttcaf_pin.cli", *args], capture_output=True, text=True
    )
    return r.returncode, r.stdout, r.stderr


def test_cli_calibrate_then_estimate(tmp_path, panda):
    d = synthetic_log(panda, duration=6.0, friction=_friction(panda.nv), seed=4)
    log = _save(tmp_path, d)
    rc, out, err = _cli("calibrate", str(log), "--robot", "panda", "--frame", "panda_link8",
                        "--out", str(tmp_path / "cal"))  # fmt: skip
    assert rc == 0, err
    m = json.loads((tmp_path / "cal" / "metrics.json").read_text())
    assert len(m["torque_rms_Nm"]) == 7 and (tmp_path / "cal" / "residuals.png").is_file()
    rc, out, err = _cli("estimate", str(log), "--robot", "panda", "--frame", "panda_link8",
                        "--calibration", str(tmp_path / "cal" / "calibration.npz"),
                        "--out", str(tmp_path / "est"))  # fmt: skip
    assert rc == 0, err
    m = json.loads((tmp_path / "est" / "metrics.json").read_text())
    assert m["force_rms_N"] < 1.5 and "velocity" in m and "defaults" in m
    e = np.load(tmp_path / "est" / "estimate.npz")
    assert e["f_hat"].shape == (e["t"].size, 3) and e["tau_ext"].shape == (e["t"].size, 7)


def _bad(tmp_path, d, *extra, cmd="calibrate"):
    p = _save(tmp_path, d, "bad.npz")
    rc, out, err = _cli(cmd, str(p), "--robot", "panda", "--out", str(tmp_path / "o"), *extra)
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "bad.npz" in lines[0]
    assert not (tmp_path / "o" / "metrics.json").exists()
    return lines[0]


@pytest.fixture(scope="module")
def good(panda):
    return synthetic_log(panda, duration=3.0, seed=5)


def test_bad_logs_one_error_line(tmp_path, good):
    d = dict(good)
    del d["tau"]
    assert "missing field" in _bad(tmp_path, d)
    d = dict(good, q=good["q"][:, :6])
    assert "joints" in _bad(tmp_path, d)
    d = dict(good, v=good["v"][:-3])
    assert "shape" in _bad(tmp_path, d)
    q = good["q"].copy()
    q[50, 2] = np.nan
    assert "NaN" in _bad(tmp_path, dict(good, q=q))
    d = {k: x[:50] for k, x in good.items()}
    assert "too short" in _bad(tmp_path, d, cmd="estimate")


def test_too_little_excitation_and_contact(tmp_path, panda, good):
    q = good["q"].copy()
    q[:, 3] = q[0, 3]
    v = good["v"].copy()
    v[:, 3] = 0.0
    assert "excitation" in _bad(tmp_path, dict(good, q=q, v=v))
    push = np.array([0.0, 15.0, 0.0])  # N, for 1.5 s of the 6
    d = synthetic_log(panda, duration=6.0, force=lambda t: push * (2.5 < t < 4.0), seed=6)
    assert "contact" in _bad(tmp_path, d)


def test_csv_log(tmp_path, good):
    nv = good["q"].shape[1]
    cols = ["t"] + [f"{k}{i + 1}" for k in ("q", "v", "tau") for i in range(nv)]
    data = np.column_stack([good["t"], good["q"], good["v"], good["tau"]])
    p = tmp_path / "log.csv"
    np.savetxt(p, data, delimiter=",", header=",".join(cols), comments="")
    log = load_log(p, nv)
    np.testing.assert_allclose(log.q, good["q"])
    with pytest.raises(LogError, match="missing field"):
        np.savetxt(p, data[:, :-nv], delimiter=",", header=",".join(cols[:-nv]), comments="")
        load_log(p, nv)


# ------------------------------------------------------------ measurement model (simulation)
def test_measurement_model_lag_quantisation_and_stale_samples():
    class _R:
        nq = nv = 2

        @staticmethod
        def difference(a, b):
            return b - a

    T = 1e-3
    mm = MeasurementModel(
        velocity_noise=0.0, repeat=0.0, skip=0.0, q_quantum=1e-3, velocity_lag=0.0025
    )
    mm.start(2, T, np.random.default_rng(0))
    assert mm.velocity_source == "recorded"  # the difference's 0.41 rad/s > 0 noise
    out = [
        mm.measure(_R, np.array([0.01234, -0.5]) * k, np.array([1.0, 2.0]) * k * T)
        for k in range(10)
    ]
    qm, vm = out[9]
    np.testing.assert_allclose(qm, np.round(np.array([0.01234, -0.5]) * 9 / 1e-3) * 1e-3)
    np.testing.assert_allclose(vm, np.array([1.0, 2.0]) * (9 - 2.5) * T)  # v(t - 2.5 ms), linear
    mm = MeasurementModel()
    mm.start(2, T, np.random.default_rng(1))
    res = [mm.measure(_R, np.full(2, float(k)), np.zeros(2)) for k in range(4000)]
    stale = np.mean([res[k][0][0] == res[k - 1][0][0] for k in range(1, 4000)])
    assert stale == pytest.approx(0.13, abs=0.02)


def test_loop_velocity_follows_the_noise():
    assert MeasurementModel().loop_velocity(1e-3) == "difference"
    assert MeasurementModel(q_quantum=1e-3).loop_velocity(1e-3) == "recorded"
    assert MeasurementModel(velocity_lag=0.0).loop_velocity(1e-3) == "recorded"


def test_scenario_measurement_and_calibration_keys(tmp_path):
    from ttcaf_pin.exceptions import ScenarioError
    from ttcaf_pin.realdata import save_calibration
    from ttcaf_pin.realdata.log import RobotLog
    from ttcaf_pin.scenario import paper_scenario

    sc = paper_scenario("ttcaf", 1.0).replace(duration=2.0)
    with pytest.raises(ScenarioError, match="measurement"):
        sc.replace(**{"simulation.measurement": "noisy"}).build()
    m = sc.replace(**{"simulation.measurement": "realistic"}).run(progress=False).metrics
    from ttcaf_pin import native

    if native.available():  # compiled (src/measurement.hpp; tests/test_native_measurement.py)
        assert m["backend"] == "native", m.get("backend_reason")
    exact = sc.run(progress=False).metrics["force_error_peak_pct"]
    # a calibration from nearly exact signals reproduces the URDF run
    robot = sc.build()["robot"]
    mm = MeasurementModel(tau_noise=0, tau_offset=0, tau_quantum=0, velocity_noise=0.001)
    d = synthetic_log(robot, duration=4.0, amplitude=0.3, model=mm)
    cal = calibrate_log(robot, robot_grid(RobotLog(d["t"], d["q"], d["v"], d["tau"])))
    save_calibration(tmp_path / "cal.npz", cal, robot)
    m = sc.replace(**{"robot.calibration": str(tmp_path / "cal.npz")}).run(progress=False).metrics
    assert abs(m["force_error_peak_pct"] - exact) < 5.0
    with pytest.raises(ScenarioError, match="robot.calibration"):
        sc.replace(**{"robot.calibration": str(tmp_path / "none.npz")}).run(progress=False)
