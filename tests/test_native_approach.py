"""An approach phase on the compiled loop (src/approach.hpp): ``simulate``'s Sim runs the
state machine of :class:`~ttcaf_pin.task.approach.ApproachReference` (the approach line's
joint samples, the detection on the previous normal estimate, the quintic ramp and its
believed force, tracking on its own clock) and agrees with the Python loop sample by
sample; the reference is left as the Python loop leaves it (phase, detection, tracking
start: the metrics' ``approach`` block and the warnings are the same).

The paper preset with an approach is the exception of closed-loop comparison: at its ramp
(0.94 s) the fuzzy estimate's feed-forward and the ``rho r`` term amplify round-off by about
2.5 per sample, so two *Python* runs whose start differs by 1e-15 rad differ by more than
1e-9 there too. It is compared sample by sample up to that transient, by the same detection
and tracking times, and over the whole run by replaying the Python run's states through the
compiled step (open loop: nothing amplifies, any error of the port shows).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ttcaf_pin import native
from ttcaf_pin.scenario import Scenario, paper_scenario
from ttcaf_pin.sim.plant import Plant
from ttcaf_pin.simulation import simulate

pytestmark = [
    pytest.mark.skipif(not native.available(), reason="no compiled extension"),
    pytest.mark.filterwarnings("ignore::ttcaf_pin.exceptions.RunWarning"),  # short runs
]

ROOT = Path(__file__).resolve().parents[1]
LOGS = ("q", "v", "tau", "f", "f_hat", "e", "edot", "v_d", "p", "delta", "p_ref", "f_d")
PHASE_METRICS = ("first_contact_s", "contact_detected_s", "tracking_start_s", "approach")
STATE = ("phase", "t_contact", "t_track", "detected")


def _run_both(sc: Scenario):
    out = []
    for backend in ("python", "native"):
        b = sc.replace(**{"simulation.backend": backend}).build()
        r = simulate(b["robot"], b["plane"], b["contact"], b["controller"], b["config"], b["q0"])
        out.append((r, b["controller"]))
    (py, cp), (nat, cn) = out
    assert py.metrics["backend"] == "python" and nat.metrics["backend"] == "native"
    assert nat.metrics.get("backend_reason") is None
    return py, nat, cp, cn


def _close(a, b, what, rel=1e-9, upto=None):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, what
    scale = max(float(np.abs(a).max()), 1e-9)
    for k in range(len(a) if upto is None else upto):
        err = float(np.linalg.norm(np.atleast_1d(a[k] - b[k])))
        assert err <= rel * scale, (what, k, err, scale)


def _same_phases(py, nat, cp, cn):
    """The reference's state after the run and what the results derive from it."""
    for key in STATE:
        assert getattr(cp.task, key) == getattr(cn.task, key), key
    assert cp.task.detected and cp.task.phase == "track"
    np.testing.assert_allclose(cn.task.p_ref, cp.task.p_ref, rtol=0, atol=1e-12)
    t_ramp = cp.task.t_track - 1e-3
    np.testing.assert_allclose(cn.task.depth(t_ramp), cp.task.depth(t_ramp), rtol=1e-12, atol=1e-15)
    for key in PHASE_METRICS:
        assert py.metrics[key] == nat.metrics[key], key
    assert py.metrics["warnings"] == nat.metrics["warnings"]
    assert cp._f_n_hat == pytest.approx(cn._f_n_hat, rel=1e-9, abs=1e-12)


def _same(py, nat, cp, cn):
    for key in LOGS:
        _close(getattr(py, key), getattr(nat, key), key)
    assert np.array_equal(py.saturated, nat.saturated)
    _same_phases(py, nat, cp, cn)
    for key in ("impact_peak_force_N", "impact_peak_force_estimate_N", "force_error_rms_pct"):
        assert nat.metrics[key] == pytest.approx(py.metrics[key], rel=1e-9), key


def test_tilted_plane_approach_matches_python_sample_by_sample():
    """examples/tilted_plane.toml as it is: xarm7, 5 cm approach, orientation normal, the
    momentum observer; the whole run (approach, detection, ramp, tracking)."""
    sc = Scenario.from_toml(ROOT / "examples" / "tilted_plane.toml")
    _same(*_run_both(sc))


def test_ur5_table_approach_with_the_momentum_observer_matches_python():
    """The UR5 on its Hunt-Crossley table (the belief's nonlinear ramp force), with an
    approach and the momentum observer."""
    sc = Scenario.from_toml(ROOT / "examples" / "ur5_table.toml").replace(
        duration=2.5, window=[0.0, 2.5], estimator={"type": "momentum", "gain": 200.0},
        **{"task.approach": 0.02},
    )  # fmt: skip
    py, nat, cp, cn = _run_both(sc)
    _same(py, nat, cp, cn)
    assert 0.5 < cp.task.t_contact < cp.task.t_track < 2.5


def test_paper_approach_matches_python_up_to_its_ramp_and_replays_exactly():
    sc = paper_scenario(**{"task.approach": 0.01}).replace(duration=2.0, window=[0.0, 2.0])
    py, nat, cp, cn = _run_both(sc)
    assert 0.8 < cp.task.t_contact < 0.93  # the comparison below covers the detection
    upto = int(np.searchsorted(py.t, 0.93))
    for key in LOGS:
        _close(getattr(py, key), getattr(nat, key), key, upto=upto)
    _same_phases(py, nat, cp, cn)
    assert np.array_equal(py.p_ref, nat.p_ref) and np.array_equal(py.f_d, nat.f_d)
    # the whole run, open loop: the Python run's states through the compiled step
    b = sc.build()
    cfg = replace(b["config"], backend="python", log_every=1)
    py = simulate(b["robot"], b["plane"], b["contact"], b["controller"], cfg, b["q0"])
    ctrl = sc.build()["controller"]
    ctrl.reset(0.0, py.q[0], py.v[0])
    loop = native.NativeLoop(ctrl, Plant(ctrl.robot, b["plane"], b["contact"]), len(py.t))
    for k in range(len(py.t)):
        tau = loop.step(k, py.q[k], py.v[k], py.f[k])
        out = loop.outputs()
        assert np.abs(tau - py.tau[k]).max() <= 1e-12 * np.abs(py.tau).max(), k
        assert np.abs(out["f_hat"] - py.f_hat[k]).max() <= 1e-12 * np.abs(py.f_hat).max(), k
    ctrl.native_write_back(loop.outputs())
    for key in STATE:
        assert getattr(ctrl.task, key) == getattr(b["controller"].task, key), key


def test_what_the_compiled_approach_does_not_cover_names_itself():
    """An outer force loop, the robot loop's step: Python, with a reason naming the
    approach phase (online identification after an approach is compiled:
    tests/test_native_tracking.py)."""
    for over, what in (({"controller.type": "ttca"}, "outer force loop"),):
        r = paper_scenario(**{"task.approach": 0.01, **over}).replace(duration=0.01)
        r = r.run(check=False)
        assert r.metrics["backend"] == "python"
        assert (
            "approach phase" in r.metrics["backend_reason"] and what in r.metrics["backend_reason"]
        ), r.metrics["backend_reason"]
    b = paper_scenario(**{"task.approach": 0.01}).replace(duration=0.01).build()
    ctrl = b["controller"]
    ctrl.reset(0.0, b["q0"], np.zeros(ctrl.robot.nv))
    assert native.controller_supports(ctrl) is None
    assert "simulate only" in native.controller_supports(ctrl, per_step=True)
    assert "approach phase" in ctrl.step_backend_reason


def test_a_held_start_and_a_confirmed_detection_match_python(monkeypatch):
    """An approach that holds still at its start (detection off meanwhile) and needs the
    estimate above the threshold for several samples (what a run on realistic signals
    gets from its probe) runs the same state machine compiled: forced here on exact
    signals, where the compiled loop runs."""
    import ttcaf_pin.scenario.build as build

    monkeypatch.setattr(build, "probes", lambda *a: True)
    monkeypatch.setattr(build, "hold_seconds", lambda duration: 0.3)
    sc = Scenario.from_toml(ROOT / "examples" / "tilted_plane.toml")
    sc = sc.replace(duration=4.0, window=[2.0, 4.0])
    out = []
    for backend in ("python", "native"):
        b = sc.replace(**{"simulation.backend": backend}).build()
        b["controller"].task.confirm_samples = 7
        r = simulate(b["robot"], b["plane"], b["contact"], b["controller"], b["config"], b["q0"])
        out.append((r, b["controller"]))
    (py, cp), (nat, cn) = out
    assert py.metrics["backend"] == "python" and nat.metrics["backend"] == "native"
    assert cp.task.hold_samples == 300 and cp.task.confirm_samples == 7
    # the hold: the reference stays at its start for 0.3 s
    np.testing.assert_array_equal(py.p_ref[:300], np.repeat(py.p_ref[:1], 300, axis=0))
    assert not np.array_equal(py.p_ref[300], py.p_ref[400])
    _same(py, nat, cp, cn)
