"""An approach phase with what tracking adds on the compiled loop: online identification
(the identified position and force laws, and the outer-loop form where the identified law
sets the loop's compliance), an outer force loop, a force profile other than the sine.

After the approach the tracking plan runs on its own clock, ``t - t_track``, known only
at the detection: the compiled loop stops at the sample the approach hands over and is
given the tables of that clock (``native_spec.tracking_spec``). Each run is compared with
the Python loop sample by sample, with the identifier, the law and the reference left as
the Python loop leaves them.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ttcaf_pin import native
from ttcaf_pin.control.native_spec import tracking_spec
from ttcaf_pin.scenario import Scenario, paper_scenario
from ttcaf_pin.sim.plant import Plant
from ttcaf_pin.simulation import simulate
from ttcaf_pin.task.streaming import StreamingTrajectory

pytestmark = [
    pytest.mark.skipif(not native.available(), reason="no compiled extension"),
    pytest.mark.filterwarnings("ignore::ttcaf_pin.exceptions.RunWarning"),  # short runs
]

ROOT = Path(__file__).resolve().parents[1]
EX = ROOT / "examples"
LOGS = ("q", "v", "tau", "f", "f_hat", "e", "edot", "v_d", "p", "delta", "p_ref", "f_d")
ID_LOGS = ("id_stiffness", "id_exponent", "id_force", "delta_c")
STATE = ("phase", "t_contact", "t_track", "detected")
PWL = {"times": [0.0, 1.0, 3.0], "values": [10.0, 14.0, 12.0]}


def _run_both(sc: Scenario):
    out = []
    for backend in ("python", "auto"):
        b = sc.replace(**{"simulation.backend": backend}).build()
        r = simulate(b["robot"], b["plane"], b["contact"], b["controller"], b["config"], b["q0"])
        out.append((r, b["controller"]))
    (py, cp), (nat, cn) = out
    assert py.metrics["backend"] == "python"
    assert nat.metrics["backend"] == "native", nat.metrics.get("backend_reason")
    return py, nat, cp, cn


def _close(a, b, what, rel=1e-9):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, what
    assert np.array_equal(np.isnan(a), np.isnan(b)), what
    fin = np.isfinite(a)
    scale = max(float(np.abs(a[fin]).max()) if fin.any() else 0.0, 1e-9)
    for k in range(len(a)):
        err = np.atleast_1d(a[k] - b[k])
        err = float(np.linalg.norm(err[~np.isnan(err)]))
        assert err <= rel * scale, (what, k, err, scale)


def _same(py, nat, cp, cn, approach=True):
    """Sample by sample, the reference's phases and what the run leaves."""
    for key in LOGS:
        _close(getattr(py, key), getattr(nat, key), key)
    assert np.array_equal(py.saturated, nat.saturated)
    np.testing.assert_allclose(cn.tau_prev, cp.tau_prev, rtol=1e-9, atol=1e-12)
    if not approach:
        return
    for key in STATE:
        assert getattr(cp.task, key) == getattr(cn.task, key), key
    assert cp.task.detected and cp.task.phase == "track"
    for key in ("first_contact_s", "contact_detected_s", "tracking_start_s"):
        assert py.metrics[key] == nat.metrics[key], key
    assert py.metrics["warnings"] == nat.metrics["warnings"]
    assert nat.metrics["force_error_rms_pct"] == pytest.approx(
        py.metrics["force_error_rms_pct"], rel=1e-9
    )
    assert cp._law_tracking == cn._law_tracking
    if cp.force_loop is not None:
        fp, fn = cp.force_loop, cn.force_loop
        for key in ("delta_c", "c0", "c_hat"):
            assert getattr(fn, key) == pytest.approx(getattr(fp, key), rel=1e-9, abs=1e-15), key


def _same_identification(py, nat, cp, cn):
    for key in ID_LOGS:
        _close(getattr(py, key), getattr(nat, key), key)
    assert np.array_equal(py.id_trusted, nat.id_trusted)
    assert py.id_trusted.any()  # the trusted law is compared too
    ip, inn = cp.identifier, cn.identifier
    assert ip.trusted == inn.trusted and ip.t_trusted == inn.t_trusted
    assert ip.switches == inn.switches
    lp, ln = cp.identified_law, cn.identified_law
    assert lp.replaces_rho == ln.replaces_rho
    if lp.mode != "loop":
        if cp._phase is not None:
            assert cp._law_tracking and cn._law_tracking
        for key in ("delta_c", "delta_c_dot", "delta_i", "w", "i_f", "delta_ref"):
            a, b = getattr(lp, key), getattr(ln, key)
            assert b == pytest.approx(a, rel=1e-9, abs=1e-12), key
        np.testing.assert_allclose(ln.corr.dq, lp.corr.dq, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize(
    ("toml", "duration", "over", "mode"),
    [
        # the xarm7 on its tilted plane, TTCAF: the identified position law after the ramp
        ("tilted_plane.toml", 3.6, {"identification": {"model": "auto"}}, "position"),
        # the UR5's stiff table: the stiff-contact force law
        ("identification/ur5_stiff_1e4.toml", 2.8,
         {"task.approach": 0.01, "identification.law": "force"}, "force"),
        # the UR5 on a Hunt-Crossley table, the linear fit
        ("ur5_table.toml", 2.6,
         {"task.approach": 0.02, "estimator": {"type": "momentum", "gain": 200.0},
          "identification": {"model": "linear"}}, "position"),
        # TTCA: the identified law sets the outer loop's compliance
        ("tilted_plane.toml", 3.6,
         {"controller.type": "ttca", "identification": {"model": "auto"}}, "loop"),
        # a piecewise-linear profile: the ramp ends 5e-14 s after sample 1727, which
        # tracks already while its force and penetration read the ramp's (the tables' edge)
        ("tilted_plane.toml", 3.6,
         {"task.force": PWL, "identification": {"model": "auto"}}, "position"),
    ],
    ids=["xarm7_position", "ur5_force_law", "ur5_linear", "xarm7_ttca", "xarm7_pwl_edge"],
)  # fmt: skip
def test_an_approach_with_identification_matches_python(toml, duration, over, mode):
    sc = Scenario.from_toml(EX / toml).replace(duration=duration, window=[0.0, duration], **over)
    py, nat, cp, cn = _run_both(sc)
    assert cp.identified_law.mode == mode
    assert cp.task.t_track < cp.identifier.t_trusted < duration  # trust after the hand-over
    _same(py, nat, cp, cn)
    _same_identification(py, nat, cp, cn)


def test_the_paper_approach_with_identification_matches_python():
    """The benchmark's mode (paper preset, 1 cm approach, TTCA, momentum, ``auto``)."""
    sc = paper_scenario(
        **{"task.approach": 0.01, "controller.type": "ttca", "estimator": {"type": "momentum"},
           "identification": {"model": "auto"}}
    ).replace(duration=3.0, window=[0.0, 3.0])  # fmt: skip
    py, nat, cp, cn = _run_both(sc)
    _same(py, nat, cp, cn)
    _same_identification(py, nat, cp, cn)


@pytest.mark.parametrize(
    "over",
    [{"controller.type": "ttca"}, {"controller.type": "spr"}, {"task.force": PWL},
     {"controller.type": "ttc", "task.force": PWL}],
    ids=["ttca", "spr", "piecewise_linear", "ttc_piecewise_linear"],
)  # fmt: skip
def test_an_approach_with_a_force_loop_or_a_tabulated_profile_matches_python(over):
    sc = Scenario.from_toml(EX / "tilted_plane.toml").replace(
        duration=3.0, window=[0.0, 3.0], **over
    )
    py, nat, cp, cn = _run_both(sc)
    _same(py, nat, cp, cn)
    if "task.force" in over:  # the tracking part follows the profile on its own clock
        t_rel = py.t - cp.task.t_track
        on = t_rel >= 0.0
        np.testing.assert_allclose(
            py.f_d_n[on], np.interp(t_rel[on], PWL["times"], PWL["values"]), rtol=1e-12
        )


@pytest.mark.parametrize(
    ("toml", "duration", "over"),
    [
        ("tilted_plane.toml", 2.5, {}),  # the approach alone
        ("tilted_plane.toml", 3.6, {"identification": {"model": "auto"}}),
        ("identification/paper_k_x2.toml", 2.0, {}),  # identification, no approach
    ],
    ids=["approach", "approach_identification", "identification"],
)
def test_a_streaming_reference_with_an_approach_or_identification_matches_python(
    toml, duration, over
):
    """The streaming joint reference's table (its samples are a function of their index
    alone) serves the approach's tracking and the identified law's correction too."""
    sc = Scenario.from_toml(EX / toml).replace(
        duration=duration, window=[0.0, duration], **{"task.reference": "streaming"}, **over
    )
    py, nat, cp, cn = _run_both(sc)
    assert type(cp.traj) is StreamingTrajectory and type(cn.traj) is StreamingTrajectory
    phased = cp._phase is not None
    assert phased == ("approach" in toml or "tilted" in toml)
    _same(py, nat, cp, cn, approach=phased)
    if cp.identified_law is not None:
        _same_identification(py, nat, cp, cn)


def test_the_compiled_step_takes_the_tables_at_the_hand_over_too():
    """``NativeLoop.step`` (one sample at a time) gives the compiled law the tables when
    the approach hands over: the Python run's states through it, open loop, per step."""
    sc = Scenario.from_toml(EX / "tilted_plane.toml").replace(
        duration=2.5, window=[0.0, 2.5], **{"task.force": PWL}
    )
    b = sc.build()
    cfg = replace(b["config"], backend="python", log_every=1)
    py = simulate(b["robot"], b["plane"], b["contact"], b["controller"], cfg, b["q0"])
    ctrl = sc.build()["controller"]
    ctrl.reset(0.0, py.q[0], py.v[0])
    loop = native.NativeLoop(ctrl, Plant(ctrl.robot, b["plane"], b["contact"]), len(py.t))
    s_tau, s_f = np.abs(py.tau).max(), np.abs(py.f_hat).max()
    for k in range(len(py.t)):
        tau = loop.step(k, py.q[k], py.v[k], py.f[k])
        assert np.abs(tau - py.tau[k]).max() <= 1e-12 * s_tau, k
        assert np.abs(loop.outputs()["f_hat"] - py.f_hat[k]).max() <= 1e-12 * s_f, k
    ctrl.native_write_back(loop.outputs())
    assert ctrl.task.t_track == b["controller"].task.t_track < 2.0
    assert ctrl.task.phase == "track"


def test_the_tracking_tables_read_what_the_python_path_reads():
    """A hand-over a fraction of a picosecond after a sample (tracking starts there, as
    the approach decides, while its force and penetration still read the ramp's branch):
    the tables hold what ``Controller.step`` reads at each sample."""
    b = Scenario.from_toml(EX / "tilted_plane.toml").replace(
        duration=2.0, window=[0.0, 2.0], **{"task.force": PWL, "identification": {"model": "auto"}}
    ).build()  # fmt: skip
    ctrl = b["controller"]
    ctrl.reset(0.0, b["q0"], np.zeros(ctrl.robot.nv))
    task, dt = ctrl.task, ctrl.dt
    t_c = 1000 * dt
    t = ctrl.task.joint_reference(t_c, 1e3)[0]  # a detection at t_c: the ramp
    assert task.phase == "ramp" and t is not None
    task.t_track = 1100 * dt + 4e-13  # (the ramp's end moved just past sample 1100)
    spec = tracking_spec(task, dt, 1200, loop=True, law=ctrl.identified_law)
    assert spec["k0"] == 1100
    for i, k in enumerate(range(1100, 1200)):
        t = k * dt
        d, dd, _ = task.penetration(t)
        assert spec["d_nom"][i] == (pytest.approx(d, rel=1e-12) if t >= task.t_track else d)
        assert spec["dd_nom"][i] == (pytest.approx(dd, rel=1e-12) if t >= task.t_track else dd)
        fd = task.force.value(t)
        assert spec["id_task"][i, 0] == pytest.approx(fd, rel=1e-12, abs=1e-12)
        assert spec["id_task"][i, 3] == pytest.approx(task.penetration(t)[0], rel=1e-12)
        if t >= task.t_track:
            assert spec["fd_values"][i] == fd
            assert spec["fd_rates"][i] == task.force.rate(t)
    assert 1100 * dt < task.t_track and math.isfinite(spec["id_task"][0, 0])


def test_what_the_compiled_approach_still_does_not_cover_names_itself():
    b = paper_scenario(**{"task.approach": 0.01, "identification": {"model": "auto"}}).replace(
        duration=0.01
    ).build()  # fmt: skip
    ctrl = b["controller"]
    ctrl.reset(0.0, b["q0"], np.zeros(ctrl.robot.nv))
    assert native.controller_supports(ctrl) is None
    assert native.controller_supports(ctrl, per_step=True) is not None
    ctrl.task.search = 0.01  # an unknown surface's search: compiled (its re-anchoring)
    assert native.controller_supports(ctrl) is None
    ctrl.task.ramp_time = 0.0  # (the hand-over would fall on the detection's sample)
    assert "shorter than 1 ns" in native.controller_supports(ctrl)
