"""Issue 4 oracles: the simulator (plant, integrators, sampling, failures, metrics, saving).

* the plant's acceleration is the closed-form 2-link forward dynamics
  ``M^-1 (tau - h - J^T f)`` with the spring force of the paper's wall;
* RK4 converges at order 4, semi-implicit Euler at order 1 (free swing);
* zero-order hold: between two samples the plant integrates the logged
  torque, held constant, with ``substeps`` plant steps;
* divergence raises :class:`SimulationDiverged` with the time; a plant step
  too large for a stiff contact raises :class:`UnstableStep` with the number
  of substeps that would do, and ``substeps = "auto"`` picks enough;
* :func:`compute_metrics` on synthetic arrays equals hand-computed values;
  :meth:`Result.save` writes the SPEC 9 keys and never leaves a
  ``metrics.json`` next to files it does not describe.
"""

from __future__ import annotations

import json
import math
import os
import re

import numpy as np
import pytest
from two_link import G, J_cf, M_cf, h_cf  # noqa: F401

import ttcaf_pin.simulation as simulation
from ttcaf_pin.contact import Plane, Spring
from ttcaf_pin.controllers import Gains, make_controller
from ttcaf_pin.estimators import ForceEstimator
from ttcaf_pin.exceptions import SimulationDiverged, UnstableStep
from ttcaf_pin.robot import load_robot
from ttcaf_pin.scenario import paper_scenario
from ttcaf_pin.simulation import Plant, compute_metrics, simulate

KF = 86.9
WALL = Plane([1.2, 0.0, 0.0], [-1.0, 0.0, 0.0])

SPEC9_KEYS = (
    "controller", "estimator", "force_error_peak_pct", "force_error_rms_pct",
    "force_estimate_rms_error", "position_error_peak", "window", "duration",
    "control_rate", "wall_time_s", "real_time_factor",
)  # fmt: skip

# ------------------------------------------------------------ closed forms (SPEC 2)


def x_tip(q):
    return math.cos(q[0]) + math.cos(q[0] + q[1])


def m_eff_cf(q, n=WALL.normal):
    Jn = n @ J_cf(q)
    return 1.0 / float(Jn @ np.linalg.solve(M_cf(q), Jn))


# ---------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def robot():
    return load_robot("planar-2link")


@pytest.fixture(scope="module")
def short_run():
    """0.2 s of the paper preset (TTCAF), 4 RK4 substeps: (Result, built objects)."""
    sc = paper_scenario(**{"duration": 0.2, "simulation.substeps": 4})
    b = sc.build()
    res = simulate(b["robot"], b["plane"], b["contact"], b["controller"], b["config"], b["q0"])
    return res, b


# ----------------------------------------------------------------------- plant


def test_plant_acceleration_is_closed_form_forward_dynamics(robot):
    plant = Plant(robot, WALL, Spring(KF))
    rng = np.random.default_rng(11)
    in_contact = 0
    for _ in range(200):
        q = rng.uniform(-math.pi, math.pi, 2)
        v = rng.normal(0.0, 2.0, 2)
        tau = rng.normal(0.0, 20.0, 2)
        delta = x_tip(q) - 1.2  # (p0 - p) . n with n = -x
        f = np.array([KF * delta, 0.0, 0.0]) if delta > 0 else np.zeros(3)
        in_contact += delta > 0
        a_ref = np.linalg.solve(M_cf(q), tau - h_cf(q, v) - J_cf(q).T @ f)
        np.testing.assert_allclose(plant.acceleration(q, v, tau), a_ref, rtol=1e-10, atol=1e-10)
        f_plant, d_plant, _, _ = plant.contact_force(q, v)
        np.testing.assert_allclose(f_plant, f, atol=1e-12)
        assert d_plant == pytest.approx(delta, abs=1e-14)
    assert 20 < in_contact < 180  # both branches exercised
    q = np.array([0.3, 1.1])
    assert plant.effective_mass(q) == pytest.approx(m_eff_cf(q), rel=1e-12)


def _free_swing(plant, h, integrator, T=0.5):
    q, v = np.array([0.3, 1.2]), np.array([0.5, -1.0])
    tau = np.array([2.0, -1.0])
    for _ in range(int(round(T / h))):
        q, v = plant.step(q, v, tau, h, integrator)
    return np.concatenate([q, v])


@pytest.mark.parametrize(
    "integrator, steps, order",
    [("rk4", (0.02, 0.01, 0.005), 4.0), ("semi-implicit-euler", (0.004, 0.002, 0.001), 1.0)],
)
def test_integrator_convergence_order(robot, integrator, steps, order):
    """Free swing (no contact) over 0.5 s; reference: RK4 at 1e-4 s (error ~1e-15)."""
    plant = Plant(robot, Plane([10.0, 0, 0], [-1.0, 0, 0]), Spring(KF))
    ref = _free_swing(plant, 1e-4, "rk4")
    errs = [float(np.abs(_free_swing(plant, h, integrator) - ref).max()) for h in steps]
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(len(errs) - 1)]
    shown = ", ".join(f"{e:.3g}" for e in errs)
    print(f"\n[{integrator}] errors {shown}, orders {[round(p, 3) for p in orders]}")
    for p in orders:
        assert p == pytest.approx(order, abs=0.15)


def test_semi_implicit_euler_step_is_velocity_first(robot):
    """One step: v1 = v0 + h a(q0, v0), then q1 = q0 + h v1 (not h v0), in contact."""
    plant = Plant(robot, WALL, Spring(KF))
    q0, v0, tau, h = np.array([0.1, 1.2]), np.array([0.3, -0.7]), np.array([5.0, 1.0]), 1e-3
    assert x_tip(q0) > 1.2
    a0 = np.linalg.solve(M_cf(q0), tau - h_cf(q0, v0) - J_cf(q0).T @ [KF * (x_tip(q0) - 1.2), 0, 0])
    q1, v1 = plant.step(q0, v0, tau, h, "semi-implicit-euler")
    np.testing.assert_allclose(v1, v0 + h * a0, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(q1, q0 + h * (v0 + h * a0), rtol=1e-13, atol=1e-15)


def test_zero_order_hold_between_samples(short_run):
    """From each logged (q_k, v_k), ``substeps`` plant steps under the logged tau_k give
    (q_{k+1}, v_{k+1}): the torque is held over the whole period."""
    res, b = short_run
    sub, h = res.metrics["substeps"], res.metrics["plant_step_s"]
    assert sub == 4 and h == pytest.approx(1e-3 / 4)
    plant = Plant(b["robot"], b["plane"], b["contact"])
    worst = 0.0
    for k in range(len(res.t) - 1):
        q, v = res.q[k].copy(), res.v[k].copy()
        for _ in range(sub):
            q, v = plant.step(q, v, res.tau[k], h, "rk4")
        worst = max(
            worst, float(np.abs(q - res.q[k + 1]).max()), float(np.abs(v - res.v[k + 1]).max())
        )
    assert worst <= 1e-14
    # ... and not a torque interpolated towards the next sample
    k = len(res.t) // 2
    q, v = res.q[k].copy(), res.v[k].copy()
    tau_next = res.tau[k + 1]
    for i in range(sub):
        w = (i + 0.5) / sub
        q, v = plant.step(q, v, (1 - w) * res.tau[k] + w * tau_next, h, "rk4")
    assert np.abs(v - res.v[k + 1]).max() > 1e3 * max(worst, 1e-16)
    # the run is a contact run (the hold is tested with the contact force in the loop)
    assert res.f_n.max() > 0.1


# ------------------------------------------------------------------- failures


class NaNAfter(ForceEstimator):
    """A broken estimator: zero, then NaN from ``t_bad`` on."""

    name = "nan-after"

    def __init__(self, t_bad):
        super().__init__()
        self.t_bad = t_bad

    def update(self, t, terms, v, r, tau_prev, f_measured):
        self.f_hat[:] = np.nan if t >= self.t_bad - 1e-12 else 0.0
        return self.f_hat


def test_non_finite_torque_is_a_divergence_with_its_time():
    """A NaN torque at sample k makes the state non-finite at t_{k+1}: that is the time."""
    b = paper_scenario(**{"duration": 0.1}).build()
    ctrl = make_controller(
        "sensor", b["robot"], b["task"], b["trajectory"], estimator=NaNAfter(0.025),
        gains=Gains.paper(),
    )  # fmt: skip
    with pytest.raises(SimulationDiverged) as info:
        simulate(b["robot"], b["plane"], b["contact"], ctrl, b["config"], b["q0"])
    assert info.value.time == pytest.approx(0.026, abs=1e-12)
    assert "t = 0.0260 s" in str(info.value)
    assert "non-finite" in str(info.value)


def test_unstable_discrete_loop_diverges_with_its_time():
    """K = 1e5 I at 1 kHz: dt K / M >> 2, the sampled loop is unstable (effort unlimited)."""
    b = paper_scenario(**{"duration": 0.2}).build()
    robot = load_robot("planar-2link")
    robot.effort_limit = np.full(2, np.inf)  # no saturation to hide the instability
    ctrl = make_controller(
        "ttcaf", robot, b["task"], b["trajectory"], gains=Gains.paper(K=np.diag([1e5, 1e5]))
    )
    with pytest.raises(SimulationDiverged) as info:
        simulate(robot, b["plane"], b["contact"], ctrl, b["config"], b["q0"])
    t = info.value.time
    print(f"\n[divergence] {info.value}")
    assert 0.0 < t <= 0.02
    assert abs(t / 1e-3 - round(t / 1e-3)) < 1e-9  # a sample time
    assert f"t = {t:.4f} s" in str(info.value) and "joint speed" in str(info.value)


@pytest.mark.parametrize("integrator, limit", [("rk4", 2.0 * math.sqrt(2.0)),
                                               ("semi-implicit-euler", 2.0)])  # fmt: skip
def test_unstable_step_is_refused_with_the_substeps_needed(integrator, limit):
    """A 1e8 N/m wall at 1 kHz: omega = sqrt(k / m_eff), stable steps h < limit / omega."""
    k, dt = 1e8, 1e-3
    # The loop itself is unstable on such a wall (ttcaf_pin.check refuses it, see
    # test_check.py): the check is off here, this test is about the plant step.
    over = {
        "duration": 0.03,
        "environment.stiffness": k,
        "simulation.integrator": integrator,
        "simulation.check": False,
    }
    b = paper_scenario(**over).build()
    omega = math.sqrt(k / m_eff_cf(b["q0"]))
    h_max = limit / omega
    need = math.ceil(dt / (0.9 * h_max))
    too_few = math.floor(dt / h_max)  # h = dt / too_few > h_max
    for sub in (1, too_few):
        with pytest.raises(UnstableStep) as info:
            paper_scenario(**over, **{"simulation.substeps": sub}).run()
        msg = str(info.value)
        assert f"substeps >= {need}" in msg, msg
        assert f"{h_max:.3g} s" in msg, msg
        assert int(re.search(r"substeps >= (\d+)", msg).group(1)) * h_max > dt
    # the suggestion is enough ...
    res = paper_scenario(**over, **{"simulation.substeps": need}).run()
    assert res.metrics["plant_step_s"] <= h_max
    # ... and "auto" takes the fewest steps with omega h <= 0.3 (accuracy, not just stability)
    res = paper_scenario(**over, **{"simulation.substeps": "auto"}).run()
    sub, h = res.metrics["substeps"], res.metrics["plant_step_s"]
    print(f"\n[{integrator}] h_max {h_max:.3g} s, suggested {need}, auto {sub} substeps")
    assert sub >= need
    assert omega * h <= 0.3 + 1e-12
    assert omega * dt / (sub - 1) > 0.3
    assert np.all(np.isfinite(res.q)) and np.abs(res.v).max() < 1.0


# -------------------------------------------------------------------- metrics


def test_compute_metrics_on_synthetic_arrays():
    t = np.arange(9) * 0.5  # 0, 0.5, ..., 4.0; window [2, 4]: the last 5 samples
    fd = np.array([9.0, 9.0, 9.0, 9.0, 1.0, 2.0, 3.0, 2.0, 1.0])
    e = np.array([50.0, 50.0, 50.0, 100.0, 0.1, -0.3, 0.2, 0.0, 0.1])  # f_d - f_n
    fn = fd - e
    f = np.zeros((9, 3))
    f_hat = np.zeros((9, 3))
    f_hat[:4] = 7.0  # outside the window: ignored
    f_hat[6] = [3.0, 4.0, 0.0]  # |f_hat - f| = 5 once in the window
    p = np.zeros((9, 3))
    p_ref = np.zeros((9, 3))
    p_ref[3] = [1.0, 0.0, 0.0]  # outside
    p_ref[5] = [0.0, 0.002, 0.0]
    p_ref[8] = [0.001, 0.0, 0.0]
    m = compute_metrics(t, fn, fd, f, f_hat, p, p_ref, (2.0, 4.0))
    assert m["force_error_peak_pct"] == pytest.approx(100.0 * 0.3 / 3.0, rel=1e-12)  # 10 %
    assert m["force_error_peak_N"] == pytest.approx(0.3, rel=1e-12)
    rms_e = math.sqrt((0.01 + 0.09 + 0.04 + 0.0 + 0.01) / 5)
    rms_fd = math.sqrt((1 + 4 + 9 + 4 + 1) / 5)
    assert m["force_error_rms_pct"] == pytest.approx(100.0 * rms_e / rms_fd, rel=1e-12)
    assert m["force_estimate_rms_error"] == pytest.approx(math.sqrt(25.0 / 5), rel=1e-12)
    assert m["position_error_peak"] == pytest.approx(0.002, rel=1e-12)
    # window bounds are inclusive; a window of the first two samples only
    m = compute_metrics(t, fn, fd, f, f_hat, p, p_ref, (0.0, 0.5))
    assert m["force_error_peak_pct"] == pytest.approx(100.0 * 50.0 / 9.0)
    assert m["force_estimate_rms_error"] == pytest.approx(7.0 * math.sqrt(3.0))
    assert m["position_error_peak"] == 0.0


# ---------------------------------------------------------------------- saving


def test_save_writes_spec9_metrics(short_run, tmp_path):
    res, _ = short_run
    out = tmp_path / "run"
    info = res.save(out, figures=False, animation=False)
    data = json.loads((out / "metrics.json").read_text())
    for key in SPEC9_KEYS:
        assert key in data, key
    assert data["controller"] == "ttcaf" and data["estimator"] == "fuzzy"
    assert data["window"] == [0.1, 0.2]
    assert data["duration"] == 0.2 and data["control_rate"] == 1000.0
    assert data["real_time_factor"] == pytest.approx(0.2 / data["wall_time_s"], rel=1e-12)
    m = compute_metrics(res.t, res.f_n, res.f_d_n, res.f, res.f_hat, res.p, res.p_ref, (0.1, 0.2))
    for key, val in m.items():
        assert data[key] == pytest.approx(val, rel=1e-12, abs=1e-15), key
    assert str(out / "metrics.json") in info["files"]
    assert (out / "log.npz").is_file()
    assert not [p for p in out.iterdir() if p.name.startswith(".staging")]
    with np.load(out / "log.npz") as log:
        np.testing.assert_array_equal(log["f_n"], res.f_n)


def test_failed_save_into_existing_folder_leaves_no_metrics(short_run, tmp_path, monkeypatch):
    """A failure while the outputs are made (after log.npz is staged): no metrics.json."""
    res, _ = short_run
    out = tmp_path / "existing"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")

    def boom(*args, **kwargs):
        raise RuntimeError("recorder exploded")

    monkeypatch.setattr(simulation.Result, "animation_html", boom)
    with pytest.raises(RuntimeError, match="exploded"):
        res.save(out, figures=False, animation=True)
    assert not (out / "metrics.json").exists()
    assert (out / "notes.txt").read_text() == "keep me"
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]  # no staging left over


def test_failed_save_over_a_previous_result_is_never_mixed(short_run, tmp_path, monkeypatch):
    """Over a previous result: a failure while moving the new files in removes the old
    metrics.json first (the folder no longer looks complete)."""
    res, _ = short_run
    out = tmp_path / "again"
    res.save(out, figures=False, animation=False)
    assert (out / "metrics.json").exists()
    real_replace = os.replace
    calls = []

    def flaky_replace(src, dst):
        calls.append(os.path.basename(dst))
        if os.path.basename(dst) == "metrics.json":
            raise OSError("disk full")
        return real_replace(src, dst)

    from ttcaf_pin import outputs

    monkeypatch.setattr(outputs.os, "replace", flaky_replace)
    with pytest.raises(OSError, match="disk full"):
        res.save(out, figures=False, animation=False)
    assert "log.npz" in calls  # the new log was already moved in
    assert not (out / "metrics.json").exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".staging")]


def test_plant_saturates_torques_the_controller_did_not_clip():
    """URDF effort limits bind in the plant too: a controller that ignores them
    (here one with its own clipping switched off) still drives a saturated arm,
    and every saturated sample is counted."""
    from ttcaf_pin.scenario import paper_scenario
    from ttcaf_pin.simulation import simulate

    sc = paper_scenario(**{"duration": 0.05})
    b = sc.build()
    robot, ctrl = b["robot"], b["controller"]
    robot.effort_limit[:] = 5.0  # gravity alone needs about 20 N m at the shoulder
    ctrl._finite_limit = False
    r = simulate(robot, b["plane"], b["contact"], ctrl, b["config"], b["q0"])
    assert np.abs(r.tau).max() <= 5.0 + 1e-12
    assert r.metrics["saturated_samples"] == len(r.t)
