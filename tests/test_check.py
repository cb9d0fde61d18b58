"""The tuning rules (docs/tuning.md) against independent computations, the stability
check of the sampled loop against a closed-form discrete loop, refusals that name
the gain, and the warnings of a run that does not track."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import tomllib
from two_link import J_cf, M_cf

from ttcaf_pin.check import contact_inertia, loop_spectrum, spectral_radius
from ttcaf_pin.cli import main
from ttcaf_pin.contact import Plane, Spring
from ttcaf_pin.controllers import Gains, make_controller
from ttcaf_pin.estimators import DEFAULT_ADAPTATION, FuzzyEstimator, MomentumObserver
from ttcaf_pin.exceptions import GainRefused
from ttcaf_pin.fuzzy import paper_fuzzy_system
from ttcaf_pin.reference import CosinePath, ForceProfile, TaskReference, plan_joint_reference
from ttcaf_pin.robot import load_robot
from ttcaf_pin.scenario import PAPER_TOML, Scenario, paper_scenario
from ttcaf_pin.simulation import Plant, tracking_warnings

WALL = Plane([1.2, 0.0, 0.0], [-1.0, 0.0, 0.0])


def short_paper(text_subs=(), duration=1.0) -> str:
    text = PAPER_TOML.replace("duration = 20.0", f"duration = {duration!r}")
    for old, new in text_subs:
        assert text.count(old) == 1
        text = text.replace(old, new)
    return text


def _task(plane=WALL, start=(1.2, 0.0, 0.6), end=(1.2, 0.0, 0.4), k=86.9, fd=0.3):
    return TaskReference(
        plane=plane,
        path=CosinePath(start, end, 2.0),
        force=ForceProfile(fd, 0.0, 0.0),
        belief=Spring(k),
    )


# ------------------------------------------------------------------ the rules
def test_contact_inertia_matches_closed_form():
    robot = load_robot("planar-2link")
    q = np.array([0.3, 1.2])
    J = J_cf(q)
    n = np.array([-1.0, 0.0, 0.0])
    expected = 1.0 / float(n @ J @ np.linalg.inv(M_cf(q)) @ J.T @ n)
    assert contact_inertia(robot, q, n) == pytest.approx(expected, rel=1e-12)


def test_default_inner_gains_follow_the_control_period():
    robot = load_robot("planar-2link")
    q = np.array([0.3, 1.2])
    for dt in (1e-3, 2e-3):
        g = Gains.default_for(robot, q, dt=dt)
        np.testing.assert_allclose(g.K, 0.1 / dt * M_cf(q), rtol=1e-12)
        np.testing.assert_allclose(g.Lambda, 0.1 / dt * np.eye(2), rtol=1e-12)
        assert g.rho_gain_max == pytest.approx(0.5 * np.linalg.eigvalsh(g.K).min())


def test_default_lam_keeps_the_inner_law_as_stiff_as_the_contact():
    """``lam = max(kappa, k / (kappa Lambda_c))``, at most ``0.5 / T`` (closed-form M, J)."""
    robot = load_robot("planar-2link")
    q = np.array([0.3, 1.2])
    n = np.array([-1.0, 0.0, 0.0])
    lam_c = 1.0 / float(n @ J_cf(q) @ np.linalg.inv(M_cf(q)) @ J_cf(q).T @ n)
    dt = 1e-3
    kappa = 0.1 / dt
    for k, expected in (
        (50.0, kappa),  # soft contact: A = k / (kappa lam Lambda_c) < 1 already
        (3.0 * kappa * kappa * lam_c, 3.0 * kappa),  # A = 1 with lam = 3 kappa
        (1e9, 0.5 / dt),  # capped
    ):
        g = Gains.default_for(robot, q, dt=dt, stiffness=k, normal=n)
        np.testing.assert_allclose(g.Lambda, expected * np.eye(2), rtol=1e-9)
    # lam given: kept
    g = Gains.default_for(robot, q, dt=dt, lam=7.0, stiffness=1e9, normal=n)
    np.testing.assert_allclose(g.Lambda, 7.0 * np.eye(2))


def test_fuzzy_gain_rule_matches_an_independent_computation():
    """gain = adaptation kappa_c Lambda_c / (z_max T), with every factor recomputed here."""
    robot = load_robot("planar-2link")
    task = _task()
    traj = plan_joint_reference(robot, task, 1.0, 1000.0, np.array([0.2, 1.6]))
    q0 = traj.q[0]
    gains = Gains.default_for(robot, q0, dt=1e-3)  # K = 100 M: kappa_c = 100
    ctrl = make_controller("ttcaf", robot, task, traj, gains=gains)
    ctrl.reset(0.0, q0, np.zeros(2))
    est = ctrl.estimator
    J = J_cf(q0)
    n = WALL.normal
    lam_c = 1.0 / float(n @ J @ np.linalg.inv(M_cf(q0)) @ J.T @ n)
    d_max = 2.0 * 0.3 / 86.9
    v_max = max(0.0, 100.0 * d_max)  # constant force: the floor lam_c delta_max
    sys_ = paper_fuzzy_system(d_max, v_max, 0.6, 0.7)
    z_max = float(np.sum(sys_.basis(np.array([sys_.inputs[0].centers[2], 0.0])) ** 2))
    expected = DEFAULT_ADAPTATION * 100.0 * lam_c / (z_max * 1e-3)
    t = est.tuned()
    assert t["gain"] == pytest.approx(expected, rel=1e-9)
    assert t["contact_inertia_kg"] == pytest.approx(lam_c, rel=1e-9)
    assert t["loop_rate_kappa_c"] == pytest.approx(100.0, rel=1e-9)
    assert t["v_max"] == pytest.approx(v_max, rel=1e-12)
    # a gain the user gives is kept
    est2 = FuzzyEstimator(gain=1234.0)
    est2.reset(robot, WALL, 1e-3, q0, np.zeros(2), ctrl.hints(q0))
    assert est2.tuned()["gain"] == 1234.0


def test_momentum_gain_follows_the_period():
    robot = load_robot("planar-2link")
    q = np.array([0.3, 1.2])
    for dt in (1e-3, 4e-3):
        obs = MomentumObserver()
        obs.reset(robot, WALL, dt, q, np.zeros(2))
        assert obs.gain == pytest.approx(0.5 / dt)
    with pytest.raises(Exception, match="bandwidth"):
        MomentumObserver(bandwidth=2.5)


def test_paper_preset_keeps_the_paper_values():
    b = paper_scenario(duration=0.5).build()
    ctrl = b["controller"]
    np.testing.assert_array_equal(ctrl.gains.K, np.diag([100.0, 80.0]))
    np.testing.assert_array_equal(ctrl.gains.Lambda, np.eye(2))
    assert ctrl.gains.rho_max == 1.0 and math.isinf(ctrl.gains.rho_gain_max)
    ctrl.reset(0.0, b["q0"], np.zeros(2))
    t = ctrl.estimator.tuned()
    assert t["gain"] == pytest.approx(1000.0, rel=1e-15)
    assert t["delta_max"] == pytest.approx(2 * 0.5 / 86.9)
    assert t["v_max"] == pytest.approx(1.5 * 0.2 * 2 * math.pi / 86.9, rel=1e-4)
    # the momentum observer on the preset keeps its own default
    sc = paper_scenario(duration=0.5, **{"estimator.type": "momentum"})
    assert "gain_ratio" not in sc.estimator


# -------------------------------------------------------------- linearisation
def test_loop_spectrum_matches_the_closed_form_discrete_loop():
    """No gravity, no contact, a fixed reference, the inner law alone: per mode of
    M-coordinates the held acceleration is a = -(kappa + lam) v_k - kappa lam x_k,
    integrated exactly over T (RK4 is exact for constant acceleration):
    x' = x + T v + T^2 a / 2, v' = v + T a. The last torque, a state that acts on
    nothing, adds zeros."""
    robot = load_robot("planar-2link", gravity=[0.0, 0.0, 0.0])
    far = Plane([5.0, 0.0, 0.0], [-1.0, 0.0, 0.0])
    task = _task(plane=far, start=(1.2, 0.0, 0.5), end=(1.2, 0.0, 0.5), fd=0.0)
    traj = plan_joint_reference(robot, task, 0.1, 1000.0, np.array([0.2, 1.6]))
    kappa, lam, T = 60.0, 20.0, 1e-3
    gains = Gains.default_for(robot, traj.q[0], kappa=kappa, lam=lam, dt=T)
    ctrl = make_controller("no-force", robot, task, traj, gains=gains)
    plant = Plant(robot, far, Spring(100.0))
    eig, n = loop_spectrum(ctrl, plant, 0.05, 1, T, "rk4")
    assert n == 6
    A = np.array(
        [
            [1 - kappa * lam * T * T / 2, T - (kappa + lam) * T * T / 2],
            [-kappa * lam * T, 1 - (kappa + lam) * T],
        ]
    )
    mode = np.linalg.eigvals(A)
    expected = np.sort_complex(np.concatenate([mode, mode, [0.0, 0.0]]))
    np.testing.assert_allclose(np.sort_complex(eig), expected, atol=1e-7)
    assert spectral_radius(eig)[0] == pytest.approx(max(abs(mode)), abs=1e-7)


def test_check_passes_and_reports_on_the_paper_preset():
    sc = Scenario.from_dict(tomllib.loads(short_paper()))
    rep = sc.check_built(sc.build())
    assert rep.stable and rep.radius < 1.0
    assert rep.lowered == {}
    np.testing.assert_allclose(rep.start_position, [1.2, 0.0, 1.0], atol=1e-9)
    assert rep.gains["estimator.gain"] == pytest.approx(1000.0, rel=1e-15)
    text = rep.format()
    for needle in ("start pose", "reach margin", "joint-limit margin", "plant step", "stable"):
        assert needle in text


# ------------------------------------------------------------ refusals
def test_check_cli_refuses_a_too_high_gain_and_names_it(tmp_path, capsys):
    p = tmp_path / "hot.toml"
    p.write_text(short_paper([("gain_ratio = 11.507479861910241", "gain = 1.0e7")]))
    code = main(["check", str(p)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: gain estimator.gain refused") and "lower estimator.gain" in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_check_refuses_a_too_high_inner_gain():
    text = short_paper([("K = [100.0, 80.0]\nLambda = [1.0, 1.0]\n", "kappa = 3000.0\n")])
    sc = Scenario.from_dict(tomllib.loads(text))
    with pytest.raises(GainRefused) as info:
        sc.check_built(sc.build())
    assert info.value.gain == "controller.kappa"


@pytest.mark.slow
def test_check_lowers_a_default_gain_and_warns():
    """A default gain (here from an absurd adaptation setting) is halved until stable."""
    text = short_paper([("gain_ratio = 11.507479861910241", "adaptation = 50.0")])
    sc = Scenario.from_dict(tomllib.loads(text))
    b = sc.build()
    first = b["controller"]
    rep = sc.check_built(b)
    assert rep.stable and "estimator.gain" in rep.lowered
    old, new = rep.lowered["estimator.gain"]
    assert new < old / 2
    assert b["controller"] is not first
    assert any("lowered" in w for w in rep.warnings)
    with pytest.raises(GainRefused):
        sc.check_built(sc.build(), auto_lower=False)


# ------------------------------------------------------------ warnings
@pytest.mark.slow
def test_a_run_that_does_not_track_warns(tmp_path, capsys):
    p = tmp_path / "slow.toml"
    p.write_text(short_paper([("gain_ratio = 11.507479861910241", "gain = 1.0")], duration=1.0))
    code = main(["run", str(p), "--out", str(tmp_path / "o"), "--no-animation", "--quiet"])
    err = capsys.readouterr().err
    assert code == 0
    lines = [ln for ln in err.splitlines() if ln.startswith("warning: ")]
    assert any("does not track" in ln for ln in lines)
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert any("does not track" in w for w in m["warnings"])
    assert m["tuning"]["estimator"]["gain"] == 1.0
    assert m["check"]["loop_radius"] < 1.0


@pytest.mark.slow
def test_tracking_warnings_name_each_failure():
    r = paper_scenario(duration=0.4).run(check=False)
    r.metrics["force_estimate_rms_error"] = 0.2  # N, 40 % of the largest f_d (0.5 N)
    r.metrics["saturated_samples"] = 3
    r.metrics["force_error_peak_pct"] = 1.0
    w = tracking_warnings(r)
    assert len(w) == 2
    assert "estimate is far" in w[0] and "40 %" in w[0]
    assert "saturated: 3 of" in w[1]


# ------------------------------------------------- what the check blames
def _ur5_ttca(duration=1.0):
    from pathlib import Path

    toml = Path(__file__).resolve().parents[1] / "examples" / "ur5_table.toml"
    return Scenario.from_toml(toml).replace(
        **{"controller.type": "ttca", "estimator": {"type": "momentum"}, "duration": duration}
    )


@pytest.mark.slow
def test_check_blames_the_compliance_adaptation_of_ttca():
    """TTCA on the UR5 table: at t = 0 (the desired force at its steepest) the loop
    has a growing pair at the frequency of the compliance adaptation against the
    force loop's integrator, ``sqrt(gamma k) |fd_dot|`` (k the tangent stiffness of
    the believed law, ``1 / c0``); the check names ``controller.gamma``."""
    from ttcaf_pin.check import _with
    from ttcaf_pin.simulation import plan_plant_step

    sc = _ur5_ttca()
    b = sc.build()
    ctrl = b["controller"]
    plant = Plant(b["robot"], b["plane"], b["contact"])
    step = plan_plant_step(b["robot"], b["plane"], b["contact"], ctrl.task, b["config"], b["q0"],
                           plant=plant)  # fmt: skip
    ctrl.reset(0.0, b["q0"], np.zeros(b["robot"].nv))
    eig, _ = loop_spectrum(_with(ctrl, rho=False), plant, 0.0, step.substeps, step.h, "rk4")
    top = eig[np.argmax(np.abs(eig))]
    assert abs(top) > 1.0
    fl = ctrl.force_loop
    omega = math.sqrt(fl.gamma / fl.c0) * abs(ctrl.task.force.rate(0.0))
    assert abs(np.angle(top)) / ctrl.dt == pytest.approx(omega, rel=0.15)
    with pytest.raises(GainRefused) as info:
        sc.check_built(b, auto_lower=False)
    assert info.value.gain == "controller.gamma"
    # set by the file: refused, not lowered
    assert "controller.gamma" in sc.replace(**{"controller.gamma": 0.1}).user_gains()


@pytest.mark.slow
def test_check_blames_a_contact_too_stiff_for_the_control_rate():
    """1e7 N/m on the paper arm (3 rad per period): the inner law alone is unstable
    whatever K; the check names the stiffness and the rate, with the figures
    ``omega_c = sqrt(k / Lambda_c)``."""
    sc = paper_scenario(duration=0.5).replace(**{"environment.stiffness": 1e7})
    with pytest.raises(GainRefused) as info:
        sc.check_built(sc.build())
    assert info.value.gain == "environment.stiffness"
    msg = str(info.value)
    assert msg.startswith("setting environment.stiffness refused")
    assert "simulation.control_rate" in msg and "controller.K" not in msg
    lam_c = float(msg.split("on the arm's ")[1].split(" kg")[0])
    w = float(msg.split("oscillates at ")[1].split(" rad/s")[0])
    assert w == pytest.approx(math.sqrt(1e7 / lam_c), rel=1e-2)


def test_a_point_where_the_reference_saturates_is_linearised_unclipped():
    """Where the reference's torque ``M qdd_d + h + J^T f`` exceeds an effort limit
    the clipped law has no feedback on that joint: its linearisation has a neutral
    double integrator that the coupling splits into ``1 +- s`` (the 2 mm wavy plate's
    1.0113 on the Panda), an "instability" no gain causes. The paper arm with joint
    1's limit just under the reference's torque at t = 0.75 s (21.30 N m there,
    21.08-21.19 at the other points): before, that point was linearised clipped and
    the check lowered the estimator's gain 9 times (radius >= 1); now it is linearised
    unclipped (the radius of the same arm without limits, to 1e-12), flagged, and
    the saturation is a warning naming the joint. (On the wavy plate the clipped
    nonlinear loop, from the Panda's saturated point with a 1e-6 perturbation along
    the 1.0113 eigenvector, forgets it: x 0.006 in 80 samples, not x 2.5.)"""
    from ttcaf_pin.control.terms import EffortLimit

    def built(limit):
        sc = Scenario.from_dict(tomllib.loads(short_paper()))
        b = sc.build()
        b["robot"].effort_limit = np.array([limit, 500.0])
        b["controller"].effort_limit = EffortLimit(b["robot"].effort_limit)
        return sc, b

    sc, b = built(21.25)
    ctrl = b["controller"]
    rep = sc.check_built(b, auto_lower=False)
    assert rep.stable and rep.lowered == {}
    sat = [p for p in rep.points if p.saturated]
    assert [p.t for p in sat] == [pytest.approx(0.75)] and "joint1" in sat[0].saturated
    assert any("effort limit" in w and "joint" in w for w in rep.warnings)
    assert "linearised unclipped" in rep.format()
    sc2, b2 = built(math.inf)
    free = sc2.check_built(b2, auto_lower=False)
    assert [p.radius for p in rep.points] == pytest.approx([p.radius for p in free.points],
                                                           abs=1e-12)  # fmt: skip
    # the clipped linearisation (what the check did): a pair split off 1
    plant = Plant(b["robot"], b["plane"], b["contact"])
    ctrl.reset(0.0, b["q0"], np.zeros(2))
    clipped = spectral_radius(loop_spectrum(ctrl, plant, 0.75, 1, 1e-3, "rk4")[0])[0]
    assert clipped > 1.0
