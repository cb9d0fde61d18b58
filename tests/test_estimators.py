"""Force estimators (SPEC sections 4 and 6): exact oracles and a closed loop on the paper's arm."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ttcaf_pin.contact import Plane, Spring
from ttcaf_pin.estimation import (
    ESTIMATORS,
    FuzzyEstimator,
    MomentumObserver,
    NoEstimator,
    SensorEstimator,
    TaskHints,
    available_estimators,
    make_estimator,
)
from ttcaf_pin.exceptions import ConfigurationError, UnknownName
from ttcaf_pin.robot import load_robot

WALL = Plane([1.2, 0.0, 0.0], [-1.0, 0.0, 0.0])  # the paper's wall, n = -x
KF = 86.9  # N/m
DT = 1e-3  # s


@pytest.fixture(scope="module")
def robot():
    return load_robot("planar-2link")


def _ik(x: float, z: float) -> np.ndarray:
    """Elbow-up (q2 > 0) inverse kinematics of the paper's arm (l1 = l2 = 1 m)."""
    c2 = (x * x + z * z - 2.0) / 2.0
    q2 = math.acos(c2)
    return np.array([math.atan2(z, x) - math.atan2(math.sin(q2), 1.0 + c2), q2])


# ------------------------------------------------------------------- momentum
@pytest.mark.parametrize("gain", [100.0, 1000.0, 1500.0])  # K_O T = 0.1, 1 (dead-beat), 1.5
def test_momentum_observer_exact_step_response_at_rest(robot, gain):
    """Arm at rest under constant tau_ext: r_k = (1 - (1 - K_O T)^k) tau_ext, to 1e-12.

    At rest M v = 0 and the plant balance is tau + tau_ext = g, so the applied
    torque is tau = g(q) - tau_ext.
    """
    q = np.array([0.3, 1.2])
    v = np.zeros(2)
    tau_ext = np.array([0.7, -0.4])
    obs = MomentumObserver(gain=gain)
    obs.reset(robot, WALL, DT, q, v)
    terms = robot.compute(q, v)
    g = robot.gravity_torque(q)
    np.testing.assert_allclose(terms.h, g, atol=1e-14)
    tau = g - tau_ext
    kt = gain * DT
    obs.update(0.0, terms, v, np.zeros(2), np.zeros(2), None)
    np.testing.assert_array_equal(obs.residual, 0.0)  # r_0 = 0
    worst = 0.0
    for k in range(1, 300):
        terms = robot.compute(q, v)
        obs.update(k * DT, terms, v, np.zeros(2), tau, None)
        expect = (1.0 - (1.0 - kt) ** k) * tau_ext
        worst = max(worst, float(np.max(np.abs(obs.residual - expect))))
    assert worst < 1e-12


def test_momentum_observer_force_from_residual(robot):
    """tau_ext = -J^T f at rest: the damped pseudo-inverse recovers the planar force."""
    q = np.array([0.3, 1.2])
    v = np.zeros(2)
    f_true = np.array([0.5, 0.0, -0.2])  # in the arm's plane (world x-z)
    J = robot.compute(q, v).J.copy()
    tau = robot.gravity_torque(q) + J.T @ f_true  # = g - tau_ext
    obs = MomentumObserver(gain=1000.0)  # dead-beat
    obs.reset(robot, WALL, DT, q, v)
    for k in range(3):
        f_hat = obs.update(k * DT, robot.compute(q, v), v, np.zeros(2), tau, None)
    np.testing.assert_allclose(f_hat, f_true, atol=1e-5)
    assert abs(f_hat[1]) < 1e-9  # the planar arm cannot push along y


def test_momentum_observer_gain_check(robot):
    obs = MomentumObserver(gain=100.0)
    with pytest.raises(ConfigurationError, match=r"K_O T = 3.*gain < 66\.6667"):
        obs.reset(robot, WALL, 0.03, np.zeros(2), np.zeros(2))
    with pytest.raises(ConfigurationError, match="0 < K_O T < 2"):
        MomentumObserver(gain=2000.0).reset(robot, WALL, DT, np.zeros(2), np.zeros(2))
    MomentumObserver(gain=1999.0).reset(robot, WALL, DT, np.zeros(2), np.zeros(2))
    with pytest.raises(ConfigurationError, match="gain must be finite and > 0"):
        MomentumObserver(gain=-1.0)


# ---------------------------------------------------------------------- fuzzy
def _contact_state(robot, depth=0.004, z=0.5):
    q = _ik(1.2 + depth, z)
    v = np.array([0.05, -0.08])
    return q, v, robot.compute(q, v)


def test_fuzzy_update_is_forward_euler_of_the_adaptation_law(robot):
    """f_hat_k = -n zeta(x_k)^T phi_k, then phi_{k+1} = phi_k + dt gain zeta(x_k) (B^T J r).

    B = -n (normal component only).
    """
    est = FuzzyEstimator(gain=1000.0, delta_max=0.01, v_max=0.02, init="table")
    q, v, terms = _contact_state(robot)
    est.reset(robot, WALL, DT, q, v, TaskHints(f_max=0.5, delta_max=0.005, delta_dot_max=0.01))
    phi0 = est.phi.copy()
    assert phi0.shape == (1, 25) and phi0.max() == pytest.approx(0.5)
    r = np.array([0.3, -0.2])
    f_hat = est.update(0.0, terms, v, r, np.zeros(2), None).copy()
    x = (WALL.penetration(terms.p), WALL.penetration_rate(terms.pdot))
    assert x[0] == pytest.approx(0.004, abs=1e-12)
    zeta = est.system.basis(np.array(x))
    n = WALL.normal
    np.testing.assert_allclose(f_hat, -n * (zeta @ phi0[0]), rtol=1e-14, atol=1e-16)
    s = (-n) @ (terms.J @ r)
    np.testing.assert_allclose(est.phi[0], phi0[0] + DT * 1000.0 * zeta * s, rtol=1e-14, atol=1e-16)
    assert est.f_hat is not None and np.all(est.f_hat == f_hat)


def test_fuzzy_layout_from_hints(robot):
    """delta_max = 2 hints.delta_max, v_max = 1.5 hints.delta_dot_max.

    Paper preset: 11.5 mm and 21.7 mm/s.
    """
    hints = TaskHints(f_max=0.5, delta_max=0.5 / KF, delta_dot_max=0.2 * 2 * math.pi / KF)
    est = make_estimator("fuzzy")
    q, v, _ = _contact_state(robot)
    est.reset(robot, WALL, DT, q, v, hints)
    d = est.system.inputs[0]
    r = est.system.inputs[1]
    assert d.centers[-1] == pytest.approx(2 * 0.5 / KF) and d.centers[0] == 0.0
    assert r.centers[-1] == pytest.approx(1.5 * 0.4 * math.pi / KF)
    assert d.sigmas[0] == pytest.approx(0.6 * d.centers[-1] / 4)
    assert r.sigmas[0] == pytest.approx(0.7 * 2 * r.centers[-1] / 4)
    p = est.params()
    assert p["delta_max"] == pytest.approx(0.011507, rel=1e-4)
    assert p["v_max"] == pytest.approx(0.021692, rel=1e-4)
    again = make_estimator("fuzzy", **p)
    again.reset(robot, WALL, DT, q, v, None)  # explicit ranges: no hints needed
    np.testing.assert_allclose(again.system.inputs[1].centers, r.centers)
    # constant force (zero reference rate): v_max floors at delta_max / 1 s
    est.reset(robot, WALL, DT, q, v, TaskHints(1.0, 0.01, 0.0))
    assert est.system.inputs[1].centers[-1] == pytest.approx(0.02)
    with pytest.raises(ConfigurationError, match="task hints"):
        FuzzyEstimator().reset(robot, WALL, DT, q, v, None)
    with pytest.raises(ConfigurationError, match="f_max > 0"):
        FuzzyEstimator(init="table").reset(robot, WALL, DT, q, v, TaskHints(0.0, 0.01, 0.0))


def test_fuzzy_bounds_and_gate(robot):
    q, v, terms = _contact_state(robot)
    hints = TaskHints(0.5, 0.005, 0.01)
    est = FuzzyEstimator(bounds=(0.0, 0.3))
    est.reset(robot, WALL, DT, q, v, hints)
    r_in = np.linalg.lstsq(terms.J, -WALL.normal * 10.0, rcond=None)[0]  # J r pushes into the wall
    for k in range(500):
        est.update(k * DT, terms, v, r_in, np.zeros(2), None)
    assert est.phi.max() == pytest.approx(0.3) and est.phi.min() >= 0.0
    for k in range(500):
        est.update(k * DT, terms, v, -r_in, np.zeros(2), None)
    assert est.phi.min() == pytest.approx(0.0) and est.phi.max() <= 0.3
    # gate: out of contact the estimate is zero and nothing adapts
    gated = FuzzyEstimator(contact_gate=True, init="table")
    q_out = _ik(1.19, 0.5)
    gated.reset(robot, WALL, DT, q_out, v, hints)
    phi0 = gated.phi.copy()
    f = gated.update(0.0, robot.compute(q_out, v), v, r_in, np.zeros(2), None)
    assert np.all(f == 0.0) and np.all(gated.phi == phi0)
    ungated = FuzzyEstimator(init="table")
    ungated.reset(robot, WALL, DT, q_out, v, hints)
    assert np.any(ungated.update(0.0, robot.compute(q_out, v), v, r_in, np.zeros(2), None) != 0)


def test_fuzzy_tangential_components(robot):
    """Two more components along t1, t2 with inputs (delta, v_t . t_k); sign of adaptation."""
    est = FuzzyEstimator(gain=1000.0, tangential=True)
    q, v, terms = _contact_state(robot)
    est.reset(robot, WALL, DT, q, v, TaskHints(0.5, 0.005, 0.01, speed_max=0.1))
    assert est.phi.shape == (3, 25)
    t1, t2 = WALL.tangents.T
    np.testing.assert_allclose(est.B, np.column_stack([-WALL.normal, t1, t2]))
    assert est.tangential_system.inputs[1].centers[-1] == pytest.approx(0.15)
    # J r along +t1 (world z for this wall): only phi[1] grows
    r = np.linalg.lstsq(terms.J, t1 * 0.01, rcond=None)[0]
    np.testing.assert_allclose(terms.J @ r, t1 * 0.01, atol=1e-14)
    est.update(0.0, terms, v, r, np.zeros(2), None)
    assert est.phi[1].min() >= 0.0 and est.phi[1].sum() == pytest.approx(DT * 1000 * 0.01)
    assert np.max(np.abs(est.phi[0])) < 1e-15 and np.all(est.phi[2] == 0.0)
    f = est.update(DT, terms, v, r, np.zeros(2), None)
    assert f @ t1 > 0.0 and f @ t2 == 0.0


# --------------------------------------------------------------------- sensor
def test_sensor_lowpass_is_exact_at_samples(robot):
    """Step of (1, 2, 3) N after the first sample: y_k = (1 - exp(-2 pi f_c k dt)) u."""
    fc = 5.0
    sen = SensorEstimator(cutoff_hz=fc)
    sen.reset(robot, WALL, DT, np.zeros(2), np.zeros(2))
    terms = robot.compute(np.zeros(2), np.zeros(2))
    u = np.array([1.0, 2.0, 3.0])
    sen.update(0.0, terms, None, None, None, np.zeros(3))
    for k in range(1, 400):
        y = sen.update(k * DT, terms, None, None, None, u)
        np.testing.assert_allclose(y, (1.0 - math.exp(-2 * math.pi * fc * k * DT)) * u, rtol=1e-12)


def test_sensor_bias_and_noise_statistics(robot):
    bias = (0.1, -0.2, 0.05)
    sen = SensorEstimator(noise_std=0.1, bias=bias, seed=7)
    assert sen.needs_measurement
    terms = robot.compute(np.zeros(2), np.zeros(2))
    f = np.array([0.5, 0.0, 0.0])

    def run():
        sen.reset(robot, WALL, DT, np.zeros(2), np.zeros(2))
        return np.array(
            [sen.update(k * DT, terms, None, None, None, f).copy() for k in range(20000)]
        )

    Y = run()
    np.testing.assert_allclose(Y.mean(axis=0), f + bias, atol=0.005)  # 5 sigma of the mean
    np.testing.assert_allclose(Y.std(axis=0), 0.1, rtol=0.03)
    np.testing.assert_array_equal(run(), Y)  # reproducible after reset
    ideal = SensorEstimator()
    ideal.reset(robot, WALL, DT, np.zeros(2), np.zeros(2))
    np.testing.assert_array_equal(ideal.update(0.0, terms, None, None, None, f), f)
    with pytest.raises(ConfigurationError, match="f_measured is None"):
        ideal.update(0.0, terms, None, None, None, None)
    with pytest.raises(ConfigurationError, match="bias must be 3 finite numbers"):
        SensorEstimator(bias=(0, 0))
    with pytest.raises(ConfigurationError, match="cutoff_hz"):
        SensorEstimator(cutoff_hz=0.0)


def test_none_estimator(robot):
    est = make_estimator("none")
    assert isinstance(est, NoEstimator) and not est.needs_measurement
    q, v, terms = _contact_state(robot)
    est.reset(robot, WALL, DT, q, v)
    np.testing.assert_array_equal(est.update(0.0, terms, v, np.ones(2), np.ones(2), None), 0.0)


# ------------------------------------------------------------------- registry
def test_registry():
    assert {"fuzzy", "momentum", "sensor", "none"} <= set(available_estimators())
    for name, cls in ESTIMATORS.items():
        est = make_estimator(name)
        assert isinstance(est, cls) and est.name == name
        assert make_estimator(name, **est.params()).params() == est.params()
    assert ESTIMATORS["sensor"].needs_measurement and not ESTIMATORS["momentum"].needs_measurement
    with pytest.raises(UnknownName, match="fuzzy, momentum, sensor, none"):
        make_estimator("kalman")
    with pytest.raises(ConfigurationError, match="valid parameters: gain, bandwidth, damping"):
        make_estimator("momentum", gian=1.0)
    with pytest.raises(ConfigurationError, match="init must be 'zeros' or 'table'"):
        make_estimator("fuzzy", init="random")
    with pytest.raises(ConfigurationError, match="phi_min < phi_max"):
        make_estimator("fuzzy", bounds=(1.0, 0.0))
    with pytest.raises(ConfigurationError, match="delta_max must be finite and >= 0"):
        TaskHints(1.0, -0.1, 0.0)


# ---------------------------------------------------------------- closed loop
def _press_spring(robot, est, duration, depth=0.5 / KF, z=0.5, substeps=2):
    """The paper's arm held at a fixed reference with the tip ``depth`` inside the wall.

    Control at 1 kHz (zero-order hold), the paper's law with a constant reference:
    ``tau = M Lambda e_dot + h + (0.5 Mdot + K) r + J^T f_hat``, ``K = diag(100, 80)``,
    ``Lambda = I``. Plant ``aba`` with ``tau - J^T f`` and the true spring (86.9 N/m),
    RK4 at 0.5 ms. Returns rows ``(t, f (3), f_hat (3))``.
    """
    contact = Spring(KF)
    q_d = _ik(1.2 + depth, z)
    q, v = q_d.copy(), np.zeros(2)
    lam, K = np.eye(2), np.diag([100.0, 80.0])
    est.reset(robot, WALL, DT, q, v, TaskHints(f_max=KF * depth, delta_max=depth, delta_dot_max=0))
    tau_prev = np.zeros(2)
    h = DT / substeps

    def acc(q, v, tau):
        p, pdot, J = robot.contact_kinematics(q, v)
        f, _, _ = contact.force(WALL, p, pdot)
        return robot.forward_dynamics(q, v, tau, f, J)

    out = []
    for i in range(int(round(duration / DT))):
        terms = robot.compute(q, v)
        e, edot = q_d - q, -v
        r = edot + lam @ e
        f_true = contact.force(WALL, terms.p, terms.pdot)[0]
        f_hat = est.update(i * DT, terms, v, r, tau_prev, f_true).copy()
        tau = terms.M @ (lam @ edot) + terms.h + (0.5 * terms.Mdot + K) @ r + terms.J.T @ f_hat
        out.append(np.concatenate([[i * DT], f_true, f_hat]))
        for _ in range(substeps):
            a1 = acc(q, v, tau)
            q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
            a2 = acc(q2, v2, tau)
            q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
            a3 = acc(q3, v3, tau)
            q4, v4 = q + h * v3, v + h * a3
            a4 = acc(q4, v4, tau)
            q = q + h / 6 * (v + 2 * v2 + 2 * v3 + v4)
            v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        tau_prev = tau
    return np.array(out)


def test_fuzzy_estimate_converges_on_a_static_press(robot):
    """Paper gains (adaptation gain 1000, zero initial consequents), tip 5.75 mm inside the
    86.9 N/m wall (0.5 N): |f_hat - f| < 1 % of f over t in [2, 3] s, and the arm creeps back
    to its reference (|f - 0.5 N| < 2 % at 3 s, shrinking). Normal-only: no y/z components."""
    H = _press_spring(robot, FuzzyEstimator(), 3.0)
    late = H[:, 0] >= 2.0
    f, f_hat = H[late, 1:4], H[late, 4:7]
    assert np.max(np.abs(f_hat[:, 0] - f[:, 0]) / f[:, 0]) < 0.01
    err = np.abs(f[:, 0] - 0.5)
    assert err[-1] < 0.01 and err[-1] < 0.5 * err[0]
    assert np.all(H[:, 5:7] == 0.0)
    assert abs(H[0, 4]) == 0.0  # f_hat(0) = 0


def test_momentum_estimate_converges_on_a_static_press(robot):
    """Gain 100 (K_O T = 0.1): |f_hat - f| < 0.1 % of f over t in [0.2, 1] s (y, z < 1e-3 f)."""
    H = _press_spring(robot, MomentumObserver(gain=100.0), 1.0)
    late = H[:, 0] >= 0.2
    f, f_hat = H[late, 1:4], H[late, 4:7]
    assert np.max(np.abs(f_hat[:, 0] - f[:, 0]) / f[:, 0]) < 1e-3
    assert np.max(np.abs(f_hat[:, 1:])) < 1e-3 * 0.5


def test_fuzzy_default_gain_scales_with_the_believed_stiffness(robot):
    """Default gain = (1000 / 86.9) x secant stiffness f_max / delta_max: the paper's 1000
    on its 86.9 N/m beam, 23 000 on a 2000 N/m wall (same dimensionless ratio)."""
    q, v, _ = _contact_state(robot)
    for k, expected in ((86.9, 1000.0), (2000.0, 1000.0 / 86.9 * 2000.0)):
        est = FuzzyEstimator()
        est.reset(robot, WALL, DT, q, v, TaskHints(5.0, 5.0 / k, 0.01))
        assert est.params()["gain"] == pytest.approx(expected, rel=1e-12)
    fixed = FuzzyEstimator(gain=50.0)
    fixed.reset(robot, WALL, DT, q, v, TaskHints(5.0, 5.0 / 2000.0, 0.01))
    assert fixed.params()["gain"] == 50.0


def test_fuzzy_default_projection_from_the_task(robot):
    """Default bounds +-2 F, F the believed force at delta_max and the task's fastest rate;
    ``bound_ratio = inf`` (or explicit bounds) keeps the law unprojected / as given."""
    q, v, _ = _contact_state(robot)
    hints = TaskHints(0.5, 0.5 / KF, 0.01, stiffness=KF, damping=3.0)
    est = FuzzyEstimator()
    est.reset(robot, WALL, DT, q, v, hints)
    F = 0.5 + KF * (2.0 - 1.0) * 0.5 / KF + 3.0 * 1.5 * 0.01
    assert est.projection == pytest.approx((-2.0 * F, 2.0 * F), rel=1e-12)
    assert est.params()["bounds"] == pytest.approx([-2.0 * F, 2.0 * F], rel=1e-12)
    off = FuzzyEstimator(bound_ratio=math.inf)
    off.reset(robot, WALL, DT, q, v, hints)
    assert off.projection is None and off.params()["bounds"] is None
    given = FuzzyEstimator(bounds=(0.0, 0.3))
    given.reset(robot, WALL, DT, q, v, hints)
    assert given.projection == (0.0, 0.3)
    with pytest.raises(ConfigurationError, match="bound_ratio"):
        FuzzyEstimator(bound_ratio=-1.0)


def _paper_task_at_defaults(**dotted):
    """The paper's task (arm, wall, path, force) with every gain self-tuned."""
    import tomllib

    from ttcaf_pin.scenario import PAPER_TOML, Scenario, set_dotted

    d = tomllib.loads(PAPER_TOML)
    for k in ("K", "Lambda", "rho_max"):
        d["controller"].pop(k)
    d["estimator"].pop("gain_ratio")
    for k, val in dotted.items():
        set_dotted(d, k, val)
    return Scenario.from_dict(d, file=None)


@pytest.mark.slow
def test_default_fuzzy_estimates_on_the_paper_task():
    """Issue 26: with the self-tuned gains (K = kappa M, Lambda = 100 I, derived adaptation
    gain) the fuzzy estimate on the paper's task was 0.268 N RMS off the plant's force (no
    estimate at all: 0.18 N; the paper's gains: 0.028 N): the start's tracking transient
    (the reference starts 3.5 mm inside the wall, closed at 100 1/s) wound the consequents
    up to 28 N, far beyond the 0.5 N the task asks, and they unwound over minutes. With the
    default projection onto +-2 F (here +-2 N) it is 0.011 N; unprojected it still fails."""
    m = _paper_task_at_defaults().run().metrics
    assert m["force_estimate_rms_error"] <= 0.05
    assert m["tuning"]["estimator"]["bounds"] == pytest.approx([-2.0, 2.0], rel=1e-6)
    unprojected = _paper_task_at_defaults(**{"estimator.bound_ratio": math.inf}).run().metrics
    assert unprojected["force_estimate_rms_error"] > 0.2
