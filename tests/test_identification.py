"""Online contact identification (issue 11): oracles for its pieces, then the targets.

Oracles: the recursive least squares against the batch weighted ridge solution
and exact recovery of laws in its bases; the matched filter against its closed
form and against the observer it matches in a closed-loop simulation; the
inverse of the identified law; the sampled normal loop of the stiff-contact
law against the exact discrete mass-spring-damper. Then scenario validation,
and the issue's targets on shipped scenario files through the CLI path.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ttcaf_pin.cli import main
from ttcaf_pin.contact import HuntCrossley, Spring
from ttcaf_pin.controllers import NormalForceGains, _normal_loop_matrix, force_law_gains
from ttcaf_pin.estimators import TaskHints
from ttcaf_pin.exceptions import ConfigurationError, ScenarioError
from ttcaf_pin.identification import (
    IDENTIFIERS,
    MatchedMomentumSource,
    RecursiveLeastSquares,
    hunt_crossley_basis,
    linear_basis,
    make_identifier,
)
from ttcaf_pin.robot import load_robot
from ttcaf_pin.scenario import Scenario, paper_scenario

ROOT = Path(__file__).resolve().parents[1]
FILES = ROOT / "examples" / "identification"
rng = np.random.default_rng(7)


# ------------------------------------------------------------------- RLS
def test_rls_matches_batch_weighted_ridge():
    p, N, lam, w = 3, 400, 0.99, 2.5
    theta0 = np.array([0.3, -1.0, 2.0])
    rls = RecursiveLeastSquares(theta0, forgetting=lam, prior_weight=w)
    G = rng.normal(size=(N, p))
    y = G @ np.array([1.0, 2.0, -0.5]) + 0.1 * rng.normal(size=N)
    for g, yy in zip(G, y, strict=True):
        rls.add(g, yy)
    wts = lam ** np.arange(N - 1, -1, -1)
    A = (G * wts[:, None]).T @ G + w * np.eye(p)
    b = (G * wts[:, None]).T @ y + w * theta0
    np.testing.assert_allclose(rls.theta, np.linalg.solve(A, b), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize(
    ("basis", "theta"),
    [
        (linear_basis, np.array([-0.2, 1.3, 0.05])),
        (hunt_crossley_basis, np.array([0.01, 0.4, 0.3, 0.2, 0.05, 0.02])),
    ],
)
def test_rls_recovers_a_law_in_its_basis_exactly(basis, theta):
    rls = RecursiveLeastSquares(np.zeros(theta.size), forgetting=0.9995, prior_weight=0.0)
    phi = np.zeros(theta.size)
    for _ in range(3000):
        d, v = rng.uniform(0.2, 1.2), rng.uniform(-1.0, 1.0)
        basis(d, v, phi)
        rls.add(phi, float(theta @ phi))
    np.testing.assert_allclose(rls.theta, theta, rtol=1e-8, atol=1e-9)


def _fed_identifier(name, truth, belief, n=3000):
    """An identifier fed the exact force of ``truth`` (source ``sensor``)."""
    ident = make_identifier(name, source="sensor", trust_samples=500, prior_weight=0.0)
    robot = load_robot("planar-2link")
    from ttcaf_pin.contact import Plane

    plane = Plane([1.2, 0.0, 0.0], [-1.0, 0.0, 0.0])
    hints = TaskHints(f_max=0.5, delta_max=0.5 / 86.9, delta_dot_max=0.0145)
    ident.reset(robot, plane, belief, 1e-3, hints)
    terms = robot.compute(robot.posture, np.zeros(robot.nv))
    f = np.zeros(3)
    for k in range(n):
        d = (2.3 + 3.45 * (0.5 + 0.5 * math.sin(0.0063 * k))) * 1e-3
        v = 0.01 * math.cos(0.011 * k)
        terms.p[:] = [1.2 + d, 0.0, 0.5]  # normal -x: penetration grows with x
        terms.pdot[:] = [v, 0.0, 0.0]
        f[:] = [truth.normal_force(d, v), 0.0, 0.0]  # pushes along -n = +x
        ident.update(k * 1e-3, terms, np.zeros(2), np.zeros(2), np.zeros(3), f)
    return ident


def test_linear_identifier_recovers_stiffness_offset_and_damping():
    from ttcaf_pin.contact import KelvinVoigt

    # truth: k = 200 N/m with the surface 1 mm further than believed, b = 2 N s/m
    class Shifted(KelvinVoigt):
        def normal_force(self, delta, delta_dot):
            return super().normal_force(delta - 1e-3, delta_dot)

    ident = _fed_identifier("linear", Shifted(200.0, 2.0), Spring(86.9))
    assert ident.trusted
    est = ident.estimates()
    assert est["stiffness"] == pytest.approx(200.0, rel=1e-9)
    assert est["surface_offset"] == pytest.approx(1e-3, abs=1e-12)
    assert est["damping"] == pytest.approx(2.0, rel=1e-8)
    assert est["exponent"] == pytest.approx(1.0, rel=1e-9)


def test_hunt_crossley_identifier_fits_a_true_hunt_crossley_law():
    k = 0.5 / (0.5 / 86.9) ** 1.5
    truth = HuntCrossley(k, 0.3, 1.5)
    ident = _fed_identifier("hunt-crossley", truth, Spring(86.9))
    assert ident.trusted
    for d in np.linspace(2.5e-3, 5.7e-3, 7):
        assert ident.force(d, 0.0) == pytest.approx(truth.normal_force(d, 0.0), rel=2e-4)
        assert ident.force(d, 0.01) == pytest.approx(truth.normal_force(d, 0.01), rel=2e-3)
    est = ident.estimates()
    assert est["exponent"] == pytest.approx(1.5, rel=0.02)  # local, at the operating point
    assert est["surface_offset"] == pytest.approx(0.0, abs=2e-4)


def test_inverse_of_the_identified_law():
    ident = _fed_identifier("auto", HuntCrossley(0.5 / (0.5 / 86.9) ** 1.5, 0.3), Spring(86.9))
    for f in (0.12, 0.3, 0.49):
        d = ident.inverse(f)
        assert ident.force(d) == pytest.approx(f, abs=1e-12)
    # outside the data the richer law continues along its end slope (no cubic extrapolation)
    if ident.basis_in_use() == "hunt-crossley":
        hi = ident.d_hi
        slope = ident.slope(hi)
        assert ident.force(hi + 1e-3) == pytest.approx(ident.force(hi) + slope * 1e-3, rel=1e-9)


# ------------------------------------------------------------- matched filter
def test_matched_filter_closed_form():
    src = MatchedMomentumSource(gain=20.0)
    src.reset(2, 1, 1e-3)
    a = 1.0 - 20.0 * 1e-3
    u = np.array([[1.5], [-0.5]])
    for k in range(1, 200):
        G = src.filter(u).copy()
        expect = u * (1.0 - a ** (k - 1) * (1.0 + a) / 2.0)
        np.testing.assert_allclose(G, expect, rtol=1e-12, atol=1e-15)


def test_observer_constant_torque_closed_form():
    """Arm held at rest (v = 0) under a constant external torque: r_k = (1 - a^(k-1)) tau_ext
    (the first sample initialises, the torque acts from the first period)."""
    robot = load_robot("planar-2link")
    src = MatchedMomentumSource(gain=20.0)
    src.reset(2, 1, 1e-3)
    q = robot.posture.copy()
    v = np.zeros(2)
    terms = robot.compute(q, v)
    g = terms.h.copy()
    tau_ext = np.array([0.3, -0.2])
    a = 1.0 - 20.0 * 1e-3
    src.update(terms, v, np.zeros(2))
    for k in range(1, 100):
        # at rest: tau + tau_ext = g, so the applied torque is g - tau_ext
        r = src.update(terms, v, g - tau_ext)
        np.testing.assert_allclose(r, (1.0 - a**k) * tau_ext, rtol=1e-9, atol=1e-12)


@pytest.mark.slow
def test_matched_filter_matches_the_observer_in_closed_loop():
    """In a 2 s closed-loop run on the paper's spring, the observer's force equals the
    matched regressor times the true law, sample by sample (once contact is held)."""
    sc = paper_scenario(
        "ttcaf", duration=2.0, estimator={"type": "momentum"},
        identification={"model": "linear", "trust_samples": 10**9},
    )  # fmt: skip
    b = sc.build()
    ctrl = b["controller"]
    ident = ctrl.identifier
    from ttcaf_pin.simulation import Plant

    plant = Plant(b["robot"], b["plane"], b["contact"])
    q, v = b["q0"].copy(), np.zeros(2)
    ctrl.reset(0.0, q, v)
    theta = np.array([0.0, 86.9 * 0.0, 0.0])
    worst, checked = 0.0, 0
    for k in range(2000):
        f = plant.contact_force(q, v)[0]
        tau = ctrl.step(k * 1e-3, q, v, f).copy()
        if k == 0:
            theta = np.array([0.0, 86.9 * ident.ds / ident.fs, 0.0])
        if ident._held > ident._memory and b["contact"].normal_force(ident.d_meas, 0) > 0:
            pred = float(ident._c @ ident._src.G[:, :3] @ theta) * ident.fs
            worst = max(worst, abs(ident.y - pred))
            checked += 1
        for _ in range(b["config"].substeps if isinstance(b["config"].substeps, int) else 1):
            q, v = plant.step(q, v, tau, 1e-3, "rk4")
    assert checked > 200
    assert worst < 2e-4 * 0.5  # N: 0.02 % of the largest desired force


# --------------------------------------------------------- stiff-contact loop
def test_normal_loop_matrix_is_the_exact_discrete_oscillator():
    m, k, b, T = 1.3, 2.0e4, 15.0, 1e-3
    g = NormalForceGains(m, 0.0, 0.0, k, b, 100.0, 0.0, 0.0, 0.0)
    M = _normal_loop_matrix(g, T)
    lam = np.roots([m, b, k])
    expect = np.sort_complex(np.exp(lam * T))
    got = np.linalg.eigvals(M[:2, :2])
    np.testing.assert_allclose(np.sort_complex(got), expect, rtol=1e-10)


def test_force_law_gains_are_stable_and_refuse_an_impossible_contact():
    robot = load_robot("planar-2link")
    sc = paper_scenario("ttcaf", duration=0.01)
    ctrl = sc.build()["controller"]
    q = ctrl.traj.q[0]
    n = np.array([-1.0, 0.0, 0.0])
    g = force_law_gains(robot, q, n, ctrl.gains, 1e5, 60.0, 100.0, 1e-3)
    assert g.k_i > 0.0 and g.spectral_radius < 0.999
    assert g.mass == pytest.approx(1.02, rel=0.05)
    # sampled damping of the inner law on a 1e9 N/m contact: omega_n T ~ 30
    with pytest.raises(ConfigurationError, match="unstable"):
        force_law_gains(robot, q, n, ctrl.gains, 1e9, 0.0, 100.0, 1e-3)


# ---------------------------------------------------------------- scenarios
def test_registry_and_bad_settings():
    assert {"none", "linear", "hunt-crossley", "auto"} <= set(IDENTIFIERS)
    with pytest.raises(ConfigurationError, match="source"):
        make_identifier("linear", source="camera")
    with pytest.raises(ConfigurationError, match="forgetting"):
        make_identifier("auto", forgetting=1.5)


def test_belief_table_and_defaults():
    sc = paper_scenario("ttcaf", belief={"stiffness": 173.8})
    assert sc.identification_settings() == {"model": "auto"}  # a belief table: identify
    assert paper_scenario("ttcaf").identification_settings() == {"model": "none"}
    b = sc.replace(duration=0.01).build()
    assert b["task"].belief.k == 173.8 and b["contact"].k == 86.9
    sc2 = paper_scenario("ttcaf", belief={"point": [1.195, 0.0, 0.0]}, duration=0.01)
    assert sc2.build()["task"].plane.point[0] == pytest.approx(1.195)
    with pytest.raises(ScenarioError, match="belief.model"):
        paper_scenario("ttcaf", belief={"model": "jelly"})
    with pytest.raises(ScenarioError, match="not both"):
        paper_scenario("ttcaf", belief={"stiffness": 10.0}, **{"controller.nominal_stiffness": 5.0})
    with pytest.raises(ScenarioError, match="identification"):
        paper_scenario("ttcaf", identification={"model": "magic"})
    with pytest.raises(ScenarioError, match="identification.forgeting"):
        paper_scenario("ttcaf", identification={"model": "auto", "forgeting": 0.99})


# ------------------------------------------------------------------ targets
def _cli_run(tmp_path, capsys, name: str, **replace) -> dict:
    path = FILES / f"{name}.toml"
    if replace:
        sc = Scenario.from_toml(path).replace(**replace)
        path = tmp_path / f"{name}.toml"
        path.write_text(sc.to_toml(), encoding="utf-8")
    out = tmp_path / name
    code = main(["run", str(path), "--out", str(out), "--no-animation", "--quiet"])
    capsys.readouterr()
    assert code == 0
    return json.loads((out / "metrics.json").read_text())


@pytest.mark.slow
def test_stiffness_x4_through_the_cli(tmp_path, capsys):
    # shortened like the two below (trusted at 1.6 s; peak 0.024 % in [8, 12] s)
    m = _cli_run(tmp_path, capsys, "paper_k_x4", duration=12.0, window=[8.0, 12.0])
    assert m["force_error_peak_pct"] <= 0.2
    idt = m["identification"]
    assert idt["trusted"] and idt["stiffness"] == pytest.approx(86.9, rel=0.01)
    assert idt["time_trusted"] < 6.0


@pytest.mark.slow
def test_wall_further_shortened(tmp_path, capsys):
    m = _cli_run(tmp_path, capsys, "paper_wall_further", duration=12.0, window=[8.0, 12.0])
    assert m["force_error_peak_pct"] <= 0.2
    assert m["identification"]["surface_offset"] == pytest.approx(5e-3, abs=5e-5)


@pytest.mark.slow
def test_stiff_contact_shortened(tmp_path, capsys):
    m = _cli_run(tmp_path, capsys, "paper_stiff_1e5", duration=8.0, window=[4.0, 8.0])
    assert m["force_error_peak_pct"] <= 2.0
    # the law "auto" picks depends on the inner gains (stiff inner loops keep the position
    # law); both must hold the force
    assert m["identification"]["law"] in ("force", "position")


def test_compare_identified_rows():
    from ttcaf_pin.compare import COMPARE_ROWS, identified_row

    assert "ttcaf+id" in COMPARE_ROWS and "ttca+id" in COMPARE_ROWS
    sc = paper_scenario("ttcaf")
    assert identified_row(sc, "ttcaf") is None
    over = identified_row(sc, "ttca+id")
    assert over == {
        "controller.type": "ttca",
        "estimator": {"type": "momentum"},
        "identification": {"model": "auto"},
    }
    b = sc.replace(duration=0.01, **over).build()
    assert b["controller"].identifier.name == "auto"
    assert b["controller"].params()["identification"]["law"] == "loop"


def test_shipped_scenario_files_are_valid():
    files = sorted(FILES.glob("*.toml"))
    assert len(files) >= 13
    for f in files:
        sc = Scenario.from_toml(f)
        assert sc.identification_settings()["model"] in ("auto", "linear")
        assert sc.estimator["type"] == "momentum"
        assert Scenario.from_dict(sc.to_dict()).to_dict() == sc.to_dict()


def test_identification_figure_panels():
    from types import SimpleNamespace

    from ttcaf_pin.plotting import identification_figure

    n = 50
    t = np.linspace(0.0, 1.0, n)
    trusted = t > 0.4
    r = SimpleNamespace(
        t=t, name="x", controller="ttcaf", estimator="momentum", window=(0.5, 1.0),
        id_stiffness=np.full(n, 86.9), id_surface_offset=np.zeros(n), id_exponent=np.ones(n),
        id_damping=np.zeros(n), id_residual=np.full(n, 1e-3), id_trusted=trusted,
        delta=np.full(n, 3e-3), delta_c=np.full(n, 3e-3),
    )  # fmt: skip
    fig = identification_figure(r)
    assert len(fig.axes) == 6
    assert "trusted from 0.41 s" in fig._suptitle.get_text()
