"""Issue 4 oracles: the control laws of SPEC sections 4 and 5.

* ``Controller.step`` of ``ttcaf`` equals an independent implementation of
  SPEC section 4's law written here from the closed-form 2-link ``M``, ``h``,
  ``Mdot``, ``J`` (SPEC section 2, world x-z placement) and a textbook
  Gaussian fuzzy basis, at random states (diagonal and full gain matrices);
* the ``rho r`` term: its value for a known ``Delta_f`` and ``Delta_f_dot``,
  its saturation at ``rho_max`` and at ``||J^T Delta_f||``, switched off below
  ``rho_r_min`` and by the ablation flag;
* ``no-force`` has no ``J^T f`` term, ``sensor`` feeds the measured force
  forward exactly, torque saturation clips to the effort limits and flags it;
* one step of the fuzzy adaptation is ``phi += dt gain zeta (B^T J r)``, ``B = -n``;
* the outer force loops (SPR, TTC, TTCA) on an ideal inner loop
  ``f_n = k_e delta_c`` against SPEC section 5's closed-form steady-state error
  amplitudes (and the exact forward-Euler frequency response).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from two_link import G, J_cf, M_cf, Mdot_cf, h_cf, p_cf  # noqa: F401

from ttcaf_pin.controllers import ForceLoop, Gains, make_controller
from ttcaf_pin.estimators import ForceEstimator, make_estimator
from ttcaf_pin.scenario import paper_scenario

KF = 86.9
N_WALL = np.array([-1.0, 0.0, 0.0])  # outward normal of the paper's wall (x = 1.2 m)
EFFORT = 500.0  # N m, the bundled URDF's effort limit

# ------------------------------------------------------------ closed forms (SPEC 2)


def law_cf(q, v, q_d, v_d, a_d, K, Lam, f_ff=None):
    """SPEC section 4 without rho: M (qdd_d + Lambda e_dot) + h + (0.5 Mdot + K) r [+ J^T f]."""
    e = q_d - q
    ed = v_d - v
    r = ed + Lam @ e
    tau = M_cf(q) @ (a_d + Lam @ ed) + h_cf(q, v) + (0.5 * Mdot_cf(q, v) + K) @ r
    if f_ff is not None:
        tau = tau + J_cf(q).T @ f_ff
    return tau, r


def gaussian_basis(x, dmax, vmax, wd=0.6, wv=0.7):
    """zeta_L = prod mu / sum prod mu, 5 x 5 evenly spaced sets, rule L = 5 i_delta + i_rate.

    Evaluated with the exponents shifted by their maximum (the same value,
    without 0/0 far outside the sets).
    """
    cd, cv = np.linspace(0.0, dmax, 5), np.linspace(-vmax, vmax, 5)
    sd, sv = wd * dmax / 4.0, wv * 2.0 * vmax / 4.0
    ex = -(((x[0] - cd) / sd) ** 2)[:, None] - (((x[1] - cv) / sv) ** 2)[None, :]
    w = np.exp(ex - ex.max())
    return (w / w.sum()).reshape(-1)


# ---------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def paper():
    """The paper preset, 1 s long (the law does not depend on the duration)."""
    return paper_scenario(**{"duration": 1.0}).build()


class Prescribed(ForceEstimator):
    """Returns whatever ``value`` is set to (to drive the law with a known f_hat)."""

    name = "prescribed"

    def __init__(self):
        super().__init__()
        self.value = np.zeros(3)

    def update(self, t, terms, v, r, tau_prev, f_measured):
        self.f_hat[:] = self.value
        return self.f_hat


def _build(paper, name, estimator=None, **gains):
    g = Gains.make(2, **{"K": np.diag([100.0, 80.0]), "Lambda": np.eye(2), **gains})
    ctrl = make_controller(
        name, paper["robot"], paper["task"], paper["trajectory"], estimator=estimator, gains=g
    )
    ctrl.reset(0.0, paper["q0"], np.zeros(2))
    return ctrl


def _random_state(traj, rng):
    k = int(rng.integers(0, len(traj)))
    q = traj.q[k] + rng.normal(0.0, 0.3, 2)
    v = rng.normal(0.0, 1.0, 2)
    return k, k * traj.dt, q, v


def _spd(rng, n=2, lo=1.0, hi=100.0):
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return Q @ np.diag(rng.uniform(lo, hi, n)) @ Q.T


# ---------------------------------------------------------------- the TTCAF law


@pytest.mark.parametrize("full_gains", [False, True], ids=["paper-gains", "full-matrices"])
def test_ttcaf_law_and_adaptation_match_closed_form(paper, full_gains):
    """60 random states: tau and one adaptation step against SPEC 4 in closed form."""
    rng = np.random.default_rng(4 if full_gains else 3)
    K = _spd(rng, lo=20.0, hi=150.0) if full_gains else np.diag([100.0, 80.0])
    Lam = _spd(rng, lo=0.5, hi=5.0) if full_gains else np.eye(2)
    dmax, vmax, gain = 0.0115, 0.0217, 1000.0
    # the law itself, unprojected (random consequents reach past the default +-2 F)
    est = make_estimator("fuzzy", gain=gain, delta_max=dmax, v_max=vmax, bound_ratio=None)
    ctrl = _build(paper, "ttcaf", est, K=K, Lambda=Lam, rho=False)
    traj, dt = paper["trajectory"], paper["trajectory"].dt
    worst_tau = worst_phi = 0.0
    for _ in range(60):
        k, t, q, v = _random_state(traj, rng)
        phi0 = rng.uniform(-1.0, 2.0, 25)
        est.phi[0][:] = phi0
        # inputs of the fuzzy system: penetration and its rate at the wall x = 1.2 m
        p, pdot = p_cf(q), J_cf(q) @ v
        x = np.array([p[0] - 1.2, pdot[0]])
        zeta = gaussian_basis(x, dmax, vmax)
        f_hat = -N_WALL * (zeta @ phi0)
        tau_ref, r = law_cf(q, v, traj.q[k], traj.v[k], traj.a[k], K, Lam, f_hat)
        tau = ctrl.step(t, q, v).copy()
        np.testing.assert_allclose(ctrl.f_hat, f_hat, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(ctrl.r, r, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(tau, tau_ref, rtol=1e-10, atol=1e-9)
        assert not ctrl.saturated
        # phi_{k+1} - phi_k = dt gain zeta (B^T J r), B = -n
        dphi = dt * gain * zeta * float(-N_WALL @ (J_cf(q) @ r))
        np.testing.assert_allclose(est.phi[0] - phi0, dphi, rtol=1e-9, atol=1e-14)
        worst_tau = max(worst_tau, float(np.abs(tau - tau_ref).max()))
        worst_phi = max(worst_phi, float(np.abs(est.phi[0] - phi0 - dphi).max()))
    print(f"\n[ttcaf law] max |tau - closed form| = {worst_tau:.3g} N m, dphi {worst_phi:.3g} N")


def test_no_force_has_no_feedforward(paper):
    """no-force: the inner law alone, whatever an estimator would say."""
    est = Prescribed()
    ctrl = _build(paper, "no-force", est)
    rng = np.random.default_rng(5)
    traj, K = paper["trajectory"], np.diag([100.0, 80.0])
    for _ in range(50):
        k, t, q, v = _random_state(traj, rng)
        est.value = rng.normal(0.0, 5.0, 3)
        tau_ref, _ = law_cf(q, v, traj.q[k], traj.v[k], traj.a[k], K, np.eye(2))
        np.testing.assert_allclose(ctrl.step(t, q, v), tau_ref, rtol=1e-10, atol=1e-9)


def test_sensor_feeds_the_measured_force_forward(paper):
    ctrl = _build(paper, "sensor")
    rng = np.random.default_rng(6)
    traj, K = paper["trajectory"], np.diag([100.0, 80.0])
    for _ in range(50):
        k, t, q, v = _random_state(traj, rng)
        f = rng.normal(0.0, 2.0, 3)
        tau_ref, _ = law_cf(q, v, traj.q[k], traj.v[k], traj.a[k], K, np.eye(2), f)
        tau = ctrl.step(t, q, v, f)
        np.testing.assert_array_equal(ctrl.f_hat, f)
        np.testing.assert_allclose(tau, tau_ref, rtol=1e-10, atol=1e-9)


def test_torque_saturation_clips_and_flags(paper):
    ctrl = _build(paper, "no-force")
    traj, K = paper["trajectory"], np.diag([100.0, 80.0])
    k = 300
    t, q_d, v_d, a_d = k * traj.dt, traj.q[k], traj.v[k], traj.a[k]
    # a large velocity error: K r ~ 4000 N m on joint 1, ~ -3200 N m on joint 2
    q, v = q_d.copy(), v_d - np.array([40.0, -40.0])
    tau_ref, _ = law_cf(q, v, q_d, v_d, a_d, K, np.eye(2))
    assert np.all(np.abs(tau_ref) > EFFORT)
    tau = ctrl.step(t, q, v)
    assert ctrl.saturated
    np.testing.assert_allclose(tau, np.clip(tau_ref, -EFFORT, EFFORT), atol=1e-12)
    assert np.all(np.abs(tau) <= EFFORT)
    # one joint over the limit: only that one is clipped
    v = v_d - np.array([8.0, 0.0])
    tau_ref, _ = law_cf(q, v, q_d, v_d, a_d, K, np.eye(2))
    assert abs(tau_ref[0]) > EFFORT > abs(tau_ref[1])
    tau = ctrl.step(t, q, v)
    assert ctrl.saturated
    np.testing.assert_allclose(tau, [math.copysign(EFFORT, tau_ref[0]), tau_ref[1]], atol=1e-9)
    # within the limits: untouched, not flagged
    v = v_d - np.array([0.5, 0.2])
    tau_ref, _ = law_cf(q, v, q_d, v_d, a_d, K, np.eye(2))
    tau = ctrl.step(t, q, v)
    assert not ctrl.saturated
    np.testing.assert_allclose(tau, tau_ref, rtol=1e-10, atol=1e-9)


# ------------------------------------------------------------------- rho r term

K_DELTA = np.diag([2.0, 1.0, 0.5])


def _two_steps(paper, r_target, f1, f2, k=200, **gains):
    """Two consecutive samples with f_hat = f1 then f2, the second at error e = 0, e_dot = r.

    Returns (tau, tau without rho, Delta_f, Delta_f_dot, J) of the second sample.
    """
    est = Prescribed()
    ctrl = _build(paper, "ttcaf", est, K_delta=K_DELTA, **gains)
    traj, task, dt = paper["trajectory"], paper["task"], paper["trajectory"].dt
    t1, t2 = k * dt, (k + 1) * dt
    est.value = f1
    ctrl.step(t1, traj.q[k], traj.v[k])
    est.value = f2
    q, v = traj.q[k + 1].copy(), traj.v[k + 1] - r_target  # r = e_dot + Lambda e = r_target
    tau = ctrl.step(t2, q, v).copy()
    np.testing.assert_allclose(ctrl.r, r_target, atol=1e-14)
    base, _ = law_cf(q, v, traj.q[k + 1], traj.v[k + 1], traj.a[k + 1], np.diag([100.0, 80.0]),
                     np.eye(2), f2)  # fmt: skip
    df1 = -N_WALL * task.force.value(t1) - f1
    df2 = -N_WALL * task.force.value(t2) - f2
    return tau, base, df2, (df2 - df1) / dt, J_cf(q)


F1 = np.array([0.25, 0.0, 0.03])
F2 = np.array([0.27, 0.0, -0.01])


def test_rho_term_value(paper):
    """rho r with rho = (Delta_f_dot^T K_Delta Delta_f + W) / ||r||^2, unsaturated."""
    r = np.array([0.4, -0.3])
    W = 0.05
    tau, base, df, ddf, _ = _two_steps(
        paper, r, F1, F2, rho_max=1e6, rho_bound_force_error=False, W=W
    )
    rho = (ddf @ K_DELTA @ df + W) / (r @ r)
    assert abs(rho) * np.linalg.norm(r) > 1e-2  # a term that matters in this check
    np.testing.assert_allclose(tau - base, rho * r, rtol=1e-9, atol=1e-12)
    print(f"\n[rho] rho = {rho:.4g}, ||rho r|| = {abs(rho) * np.linalg.norm(r):.4g} N m")


def test_rho_term_first_sample_uses_the_desired_force_rate(paper):
    """At the first sample f_hat is taken as steady: Delta_f_dot = -n f_d'(t)."""
    est = Prescribed()
    est.value = F2
    ctrl = _build(paper, "ttcaf", est, K_delta=K_DELTA, rho_max=1e6, rho_bound_force_error=False)
    traj, task = paper["trajectory"], paper["task"]
    k = 100
    t = k * traj.dt
    r = np.array([0.2, 0.5])
    q, v = traj.q[k].copy(), traj.v[k] - r
    tau = ctrl.step(t, q, v).copy()
    base, _ = law_cf(q, v, traj.q[k], traj.v[k], traj.a[k], np.diag([100.0, 80.0]), np.eye(2), F2)
    df = -N_WALL * task.force.value(t) - F2
    ddf = -N_WALL * task.force.rate(t)
    rho = (ddf @ K_DELTA @ df) / (r @ r)
    np.testing.assert_allclose(tau - base, rho * r, rtol=1e-9, atol=1e-12)


def test_rho_term_saturates_at_rho_max(paper):
    r = np.array([3e-3, -4e-3])  # ||r|| = 5e-3: the raw term is large
    tau, base, df, ddf, _ = _two_steps(paper, r, F1, F2, rho_max=0.05, rho_bound_force_error=False)
    num = ddf @ K_DELTA @ df
    assert abs(num) / np.linalg.norm(r) > 0.05 * 10
    expected = math.copysign(0.05, num) * r / np.linalg.norm(r)
    np.testing.assert_allclose(tau - base, expected, rtol=1e-9, atol=1e-13)


def test_rho_term_saturates_at_the_force_error_torque(paper):
    """With rho_bound_force_error, ||rho r|| <= ||J^T Delta_f|| (the smaller bound wins)."""
    r = np.array([3e-3, -4e-3])
    tau, base, df, ddf, J = _two_steps(paper, r, F1, F2, rho_max=1e6, rho_bound_force_error=True)
    bound = float(np.linalg.norm(J.T @ df))
    num = ddf @ K_DELTA @ df
    assert bound < abs(num) / np.linalg.norm(r)  # the bound is active
    expected = math.copysign(bound, num) * r / np.linalg.norm(r)
    np.testing.assert_allclose(tau - base, expected, rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(np.linalg.norm(tau - base), bound, rtol=1e-9)


def test_rho_term_off_below_r_min_and_by_ablation(paper):
    r = np.array([3e-7, 4e-7])  # ||r|| = 5e-7 < rho_r_min = 1e-6
    tau, base, *_ = _two_steps(paper, r, F1, F2, rho_max=1e6, rho_bound_force_error=False)
    np.testing.assert_allclose(tau, base, rtol=0, atol=1e-9)
    r = np.array([0.4, -0.3])
    tau, base, *_ = _two_steps(paper, r, F1, F2, rho=False, rho_max=1e6)
    np.testing.assert_allclose(tau, base, rtol=0, atol=1e-9)
    # ... and on just above rho_r_min
    r = np.array([3e-6, 4e-6])
    tau, base, *_ = _two_steps(paper, r, F1, F2, rho_max=1e6, rho_bound_force_error=False)
    assert np.linalg.norm(tau - base) > 1e-3


# --------------------------------------------------------- outer force loops (5)

KE = KF  # environment stiffness of the 1-D loop, N/m
A, OFFSET, W_FD = 0.2, 0.3, 2.0 * math.pi  # f_d = 0.3 + 0.2 sin(2 pi t)


def run_loop(loop: ForceLoop, dt: float, T: float):
    """Ideal inner loop: f_n = k_e delta_c. Returns the error e_f = f_n - f_d and c_hat."""
    loop.reset(OFFSET)
    n = int(round(T / dt))
    e = np.zeros(n + 1)
    c_hat = np.zeros(n + 1)
    for k in range(n + 1):
        t = k * dt
        fd, fd_dot = OFFSET + A * math.sin(W_FD * t), A * W_FD * math.cos(W_FD * t)
        f_n = KE * loop.delta_c
        e[k], c_hat[k] = f_n - fd, loop.c_hat
        loop.update(dt, fd, fd_dot, f_n)
    return e, c_hat


def amplitude(e, dt, t_end=None):
    """Half peak-to-peak over the last period (1 s) before ``t_end``."""
    P = int(round(1.0 / dt))
    k1 = len(e) if t_end is None else int(round(t_end / dt))
    seg = e[k1 - P : k1]
    return 0.5 * float(seg.max() - seg.min())


def euler_amplitude(kappa, ff, dt):
    """Exact steady-state amplitude of the forward-Euler loop.

    e_{k+1} = (1 - kappa dt) e_k + ff dt fd'_k - (fd_{k+1} - fd_k), with ``ff``
    the feed-forward gain k_e c (0 for SPR): |E| = A |ff i w dt - (z - 1)| / |z - 1 + kappa dt|.
    """
    z = np.exp(1j * W_FD * dt)
    return A * abs(ff * 1j * W_FD * dt - (z - 1)) / abs(z - 1 + kappa * dt)


@pytest.mark.parametrize("k_f, c_scale", [(20.0, 1.0), (5.0, 2.0)])
def test_spr_steady_state_amplitude(k_f, c_scale):
    """SPR: A w / sqrt(kappa^2 + w^2), kappa = k_e k_f c0."""
    dt = 1e-4
    c0 = c_scale / KE
    kappa = KE * k_f * c0
    e, _ = run_loop(ForceLoop("spr", c0=c0, k_f=k_f), dt, 3.0)
    amp = amplitude(e, dt)
    cont = A * W_FD / math.sqrt(kappa**2 + W_FD**2)
    print(f"\n[spr k_f={k_f}] amplitude {amp:.6g} N, closed form {cont:.6g} N "
          f"({100 * amp / (OFFSET + A):.3g} % of max f_d)")  # fmt: skip
    assert amp == pytest.approx(euler_amplitude(kappa, 0.0, dt), rel=1e-5)
    assert amp == pytest.approx(cont, rel=3e-4)  # forward Euler: O(kappa dt) away
    assert abs(np.mean(e[-int(1 / dt) :])) < 1e-4 * A  # integral action: no offset


@pytest.mark.parametrize("c_scale", [0.5, 1.5])
def test_ttc_steady_state_amplitude_scales_with_compliance_error(c_scale):
    """TTC: |k_e c0 - 1| A w / sqrt(kappa^2 + w^2)."""
    dt, k_f = 1e-4, 20.0
    c0 = c_scale / KE
    kappa = KE * k_f * c0
    e, _ = run_loop(ForceLoop("ttc", c0=c0, k_f=k_f), dt, 3.0)
    amp = amplitude(e, dt)
    cont = abs(KE * c0 - 1.0) * A * W_FD / math.sqrt(kappa**2 + W_FD**2)
    print(f"\n[ttc c0={c_scale}/k_e] amplitude {amp:.6g} N, closed form {cont:.6g} N")
    assert amp == pytest.approx(euler_amplitude(kappa, KE * c0, dt), rel=1e-5)
    assert amp == pytest.approx(cont, rel=5e-4)


def test_ttc_exact_compliance_tracks():
    dt = 1e-4
    e, _ = run_loop(ForceLoop("ttc", c0=1.0 / KE, k_f=20.0), dt, 2.0)
    amp = amplitude(e, dt)
    assert amp == pytest.approx(euler_amplitude(20.0, 1.0, dt), rel=1e-3)
    assert amp < 1e-4  # O(dt) (forward Euler), 0 in continuous time


def test_ttca_converges_to_the_true_compliance():
    """TTCA from c_hat(0) = 0.5 / k_e: c_hat -> 1 / k_e and the error amplitude -> 0.

    gamma = 1 (m/N)/(N^2/s)... in practice: |k_e c_hat - 1| < 1e-3 and the
    error amplitude < 1e-4 N (TTC with the same wrong c0: 0.053 N) within 5 s.
    The residual is the forward-Euler bias, O(dt): 10x larger at dt = 1e-3.
    """
    dt, k_f, c0 = 1e-4, 20.0, 0.5 / KE
    e, c_hat = run_loop(ForceLoop("ttca", c0=c0, k_f=k_f, gamma=1.0), dt, 5.0)
    amp_1s = amplitude(e, dt, 1.0)
    amp = amplitude(e, dt, 5.0)
    err_c = abs(KE * c_hat[-1] - 1.0)
    ttc = 0.5 * A * W_FD / math.sqrt((KE * k_f * c0) ** 2 + W_FD**2)
    print(f"\n[ttca] amplitude over [0,1] s {amp_1s:.3g} N, over [4,5] s {amp:.3g} N "
          f"(TTC with this c0: {ttc:.3g} N); |k_e c_hat - 1| = {err_c:.3g}")  # fmt: skip
    assert err_c < 1e-3
    assert abs(KE * c_hat[int(4.0 / dt)] - 1.0) < 1e-3  # converged, and stays
    assert amp < 1e-4
    assert amp < 1e-2 * ttc
    assert np.all(c_hat > 0)
    # the default gamma = 0.1 gets there too, more slowly
    e, c_hat = run_loop(ForceLoop("ttca", c0=c0, k_f=k_f, gamma=0.1), dt, 15.0)
    assert abs(KE * c_hat[-1] - 1.0) < 1e-3 and amplitude(e, dt) < 1e-4


def test_params_keep_full_gain_matrices(paper):
    rng = np.random.default_rng(3)
    K, Lam = _spd(rng), _spd(rng, lo=1.0, hi=10.0)
    p = _build(paper, "ttcaf", K=K, Lambda=Lam).params()
    np.testing.assert_allclose(p["K"], K, rtol=1e-12)
    np.testing.assert_allclose(p["Lambda"], Lam, rtol=1e-12)
    p = _build(paper, "ttcaf").params()
    assert p["K"] == [100.0, 80.0] and p["Lambda"] == [1.0, 1.0]
