"""The surface tracker (``[identification] model = "track"``) on the compiled loop.

``src/tracking.hpp`` computes :class:`~ttcaf_pin.estimation.tracking.SurfaceTracker` (its own
observer inverted to the period's contact torque, the contact gate on the controller's
estimate, the Newton step for the offset, the filter, the trust count) and its
:class:`~ttcaf_pin.estimation.surface_normal.SurfaceNormalEstimator`; with an approach phase
the identified law takes over at tracking (its tables on the tracking clock from
``IdentifiedLaw.native_tracking`` when the loop stops at the hand-over), re-anchored where
the approach found the surface. The
compiled step agrees with the Python step per sample to 1e-12 (torque, estimate, the
tracker's state), the compiled loop with the Python loop sample by sample.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ttcaf_pin import native
from ttcaf_pin.scenario import Scenario, paper_scenario
from ttcaf_pin.sim.moving_plant import MovingPlant
from ttcaf_pin.simulation import Plant, simulate

pytestmark = [
    pytest.mark.skipif(not native.available(), reason="no compiled extension"),
    pytest.mark.filterwarnings("ignore::ttcaf_pin.exceptions.RunWarning"),  # short runs
]

ROOT = Path(__file__).resolve().parents[1]
UNKNOWN = ROOT / "examples" / "unknown_plane.toml"
LOGS = ("q", "v", "tau", "f", "f_hat", "e", "edot", "v_d", "p", "delta", "p_ref", "f_d")
ID_LOGS = ("id_surface_offset", "id_force", "delta_c", "id_stiffness")
NORMAL_LOGS = ("id_normal_x", "id_normal_y", "id_normal_z")
STATE = ("s", "s_dot", "s_dd", "y", "z", "d_meas", "v_meas")


def _close(a, b, what, rel=1e-9, scale=None):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, what
    assert np.array_equal(np.isnan(a), np.isnan(b)), what
    if scale is None:
        scale = max(float(np.nanmax(np.abs(a))) if np.isfinite(a).any() else 0.0, 1e-12)
    err = np.nan_to_num(np.abs(a - b)).reshape(len(a), -1).max(axis=1)
    k = int(np.argmax(err))
    assert err[k] <= rel * scale, (what, k, float(err[k]), scale)


def _run_both(sc: Scenario):
    out = []
    for backend in ("python", "native"):
        b = sc.replace(**{"simulation.backend": backend}).build()
        r = simulate(b["robot"], b["plane"], b["contact"], b["controller"], b["config"], b["q0"])
        out.append((r, b["controller"]))
    return out


def _same(py, nat, cp, cn, logs=LOGS + ID_LOGS):
    assert py.metrics["backend"] == "python" and nat.metrics["backend"] == "native"
    assert nat.metrics.get("backend_reason") is None
    for key in logs:
        _close(getattr(py, key), getattr(nat, key), key)
    assert np.array_equal(py.id_trusted, nat.id_trusted) and py.id_trusted.any()
    tp, tn = cp.identifier, cn.identifier
    assert tp.trusted == tn.trusted and tp.t_trusted == tn.t_trusted
    assert tp.lost_samples == tn.lost_samples and tp.contact == tn.contact
    # on the scale of what they describe: the run's penetration (m), its rate over the
    # tracker's time constant (m/s, m/s^2), the largest desired force (N)
    d_s = float(np.max(np.abs(py.delta)))
    w = tp.bandwidth
    f_s = float(np.max(np.abs(py.f_d_n)))
    floor = {"s": d_s, "z": d_s, "d_meas": d_s, "s_dot": d_s * w, "v_meas": d_s * w,
             "s_dd": d_s * w * w, "y": f_s}  # fmt: skip
    for key in STATE:
        a, b = getattr(tp, key), getattr(tn, key)
        assert abs(a - b) <= 1e-9 * max(abs(a), floor[key]), key
    if tp.estimate_normal:
        ep, en = tp.normal_estimator, tn.normal_estimator
        assert ep.samples == en.samples and ep.sliding == en.sliding
        assert np.abs(ep.normal - en.normal).max() <= 1e-12
        assert np.abs(ep.A - en.A).max() <= 1e-9 * np.abs(ep.A).max()
        assert tn.force_normal is tn.normal_estimator.normal
    assert cp.identified_law.delta_ref == pytest.approx(cn.identified_law.delta_ref, rel=1e-9)
    assert cp._law_tracking == cn._law_tracking


def test_unknown_plane_runs_compiled_and_matches_python_sample_by_sample():
    """examples/unknown_plane.toml (the approach along the guess, the re-anchored ramp, the
    tracked offset and the estimated normal), through the tracker's trust: compiled now
    (its backend was "python", the tracker had no compiled form)."""
    sc = Scenario.from_toml(UNKNOWN).replace(duration=4.0, window=[3.0, 4.0])
    (py, cp), (nat, cn) = _run_both(sc)
    _same(py, nat, cp, cn, LOGS + ID_LOGS + NORMAL_LOGS)
    assert cp.task.detected and cp.task.shift != 0.0  # the surface found off the guess
    assert cn.task.shift == cp.task.shift and cn.task.t_track == cp.task.t_track
    assert cp.task.t_track < cp.identifier.t_trusted < 4.0
    mp, mn = py.metrics, nat.metrics
    assert mp["surface_found_m"] == mn["surface_found_m"]
    err_p, err_n = mp["surface"]["normal_error_deg"], mn["surface"]["normal_error_deg"]
    assert err_n["final"] == pytest.approx(err_p["final"], rel=1e-6)


def test_unknown_plane_compiled_step_matches_python_step_per_sample():
    """The Python run's states through a Python and a compiled controller side by side:
    the torque, the estimate and the tracker's state (offset, rate, acceleration, the
    estimated normal) agree per step to 1e-12."""
    sc = Scenario.from_toml(UNKNOWN).replace(duration=3.2, window=[3.0, 3.2])
    b = sc.build()
    cfg = replace(b["config"], backend="python", log_every=1)
    ref = simulate(b["robot"], b["plane"], b["contact"], b["controller"], cfg, b["q0"])
    cp = sc.build()["controller"]
    cn = sc.build()["controller"]
    cp.step_backend = "python"
    cp.reset(0.0, ref.q[0], ref.v[0])
    cn.reset(0.0, ref.q[0], ref.v[0])
    loop = native.NativeLoop(cn, Plant(cn.robot, b["plane"], b["contact"]), len(ref.t))
    tp = cp.identifier
    rows = {"py": [], "nat": []}
    flags = {"py": [], "nat": []}
    for k in range(len(ref.t)):
        tau_p = cp.step(k * cp.dt, ref.q[k], ref.v[k], ref.f[k]).copy()
        tau_n = loop.step(k, ref.q[k], ref.v[k], ref.f[k])
        out, st = loop.outputs(), loop.outputs()["identifier"]
        ne = tp.normal_estimator
        rows["py"].append([*tau_p, *cp.f_hat, tp.s, tp.s_dot, tp.s_dd, *ne.normal])
        rows["nat"].append([*tau_n, *out["f_hat"], st["s"], st["s_dot"], st["s_dd"],
                            *st["ne_normal"]])  # fmt: skip
        flags["py"].append((tp.trusted, tp.contact, ne.samples, ne.sliding))
        flags["nat"].append((st["trusted"], st["contact"], st["ne_samples"], st["ne_sliding"]))
    a, b = np.array(rows["py"]), np.array(rows["nat"])
    nv = cp.robot.nv
    # up to the tracker's trust (the approach, the detection, the ramp, the tracked offset
    # and normal): 1e-12 of each quantity's scale over the run. With the trusted law the
    # controller's own recursions (the observer integrating the torque, the filter, the
    # normal's least squares) carry the last bits of the eigenvector (LAPACK's in Python,
    # Eigen's compiled) from sample to sample: a few 1e-12
    k_t = int(round(tp.t_trusted / cp.dt))
    for what, cols in (
        ("tau", slice(0, nv)),
        ("f_hat", slice(nv, nv + 3)),
        ("s", nv + 3),
        ("s_dot", nv + 4),
        ("s_dd", nv + 5),
        ("normal", slice(nv + 6, nv + 9)),
    ):
        scale = max(float(np.abs(a[:, cols]).max()), 1e-12)
        _close(a[:k_t, cols], b[:k_t, cols], what, rel=1e-12, scale=scale)
        _close(a[k_t:, cols], b[k_t:, cols], what, rel=2e-11, scale=scale)
    assert flags["py"] == flags["nat"]
    assert tp.trusted and cp.task.tracking  # the comparison covers the trusted law
    cn.native_write_back(loop.outputs())
    assert cn.identifier.t_trusted == tp.t_trusted and cn._law_tracking


@pytest.mark.parametrize(
    "scenario",
    [
        # the paper preset (planar arm) on its known plane: the offset tracked, no normal
        lambda: paper_scenario(**{"identification": {"model": "track"}}).replace(duration=2.0),
        # the UR5 on a stiff plane, the believed law off by half
        lambda: Scenario.from_toml(
            ROOT / "examples" / "identification" / "ur5_stiff_1e4.toml"
        ).replace(duration=2.0, identification={"model": "track"}),
    ],
    ids=["paper", "ur5"],
)
def test_the_tracker_on_a_known_plane_matches_python(scenario):
    sc = scenario().replace(window=[0.0, 2.0])
    (py, cp), (nat, cn) = _run_both(sc)
    _same(py, nat, cp, cn, LOGS[:-2] + ID_LOGS)
    assert not cp.identifier.estimate_normal


def test_a_tracker_of_ones_own_runs_in_python_and_says_so():
    from ttcaf_pin.estimation.tracking import SurfaceTracker

    class MyTracker(SurfaceTracker):
        name = "my-tracker-native-test"

        def slope(self, d):
            return super().slope(d)

    b = paper_scenario(**{"identification": {"model": "track"}}).replace(duration=0.01).build()
    ctrl = b["controller"]
    ctrl.reset(0.0, b["q0"], np.zeros(ctrl.robot.nv))
    assert native.controller_supports(ctrl) is None
    ctrl.identifier = ctrl.identified_law.ident = MyTracker()
    ctrl.reset(0.0, b["q0"], np.zeros(ctrl.robot.nv))
    why = native.controller_supports(ctrl)
    assert "MyTracker" in why and "overrides slope" in why


# ------------------------------------------------------------ a moving surface
def _moving_case(amplitude: float, duration: float, **more) -> Scenario:
    """The UR5's table case of the generality grid (Hunt-Crossley, momentum), the plane
    moving ``amplitude`` m along its normal at 0.5 Hz, untold: the tracker follows it."""
    sys.path.insert(0, str(Path(__file__).parent))
    from generality import case

    d = case("ur5", "table", "hunt-crossley", "momentum")
    n = np.array(d["surface"]["normal"])
    d["surface"]["motion"] = {"amplitude": (amplitude * n).tolist(), "frequency": 0.5}
    d["duration"], d["window"] = duration, [0.0, duration]
    d.update(more)
    return Scenario.from_dict(d)


def test_the_moving_plane_plant_is_compiled_per_step():
    """MovingPlant's contact force and steps (the plane at every RK4 stage's time, the
    velocity relative to it, the clock) against the compiled plant, on a run's states."""
    sc = _moving_case(0.01, 0.6, simulation={"integrator": "rk4", "backend": "python"})
    b = sc.build()
    cfg = replace(b["config"], log_every=1)
    ref = simulate(b["robot"], b["plane"], b["contact"], b["controller"], cfg, b["q0"])
    plant = MovingPlant(b["robot"], b["plane"], b["contact"])
    ctrl = sc.build()["controller"]
    ctrl.reset(0.0, ref.q[0], ref.v[0])
    loop = native.NativeLoop(ctrl, MovingPlant(b["robot"], b["plane"], b["contact"]), len(ref.t))
    f_s = max(float(np.abs(ref.f).max()), 1e-9)
    for k in range(len(ref.t) - 1):  # (the compiled clock advances as the plant's)
        plant.set_clock(loop.plant_time())
        q, v, tau = ref.q[k], ref.v[k], ref.tau[k]
        f, delta, _, _ = plant.contact_force(q, v)
        q1, v1 = plant.advance(q, v, tau, 2.5e-4, 4, "rk4")
        fn, dn, _ = loop.contact_force(q, v)
        qn, vn = loop.advance(q, v, tau, 2.5e-4, 4, "rk4")
        assert np.abs(fn - f).max() <= 1e-12 * f_s and abs(dn - delta) <= 1e-15, k
        assert np.abs(qn - q1).max() <= 1e-13 and np.abs(vn - v1).max() <= 1e-10, k
        assert loop.plant_time() == plant.time, k
    assert np.abs(ref.f).max() > 1.0  # the comparison covers the contact


@pytest.mark.parametrize("approach", [0.0, 0.02], ids=["on_surface", "approach"])
def test_the_untold_moving_plane_runs_compiled_and_matches_python(approach):
    """+-10 mm at 0.5 Hz along the normal, untold: the tracker (no normal estimate) follows
    the offset; compiled now (the moving plane's plant had no compiled form)."""
    over = {"task": {**_moving_case(0.01, 0.1).task, "approach": approach}} if approach else {}
    sc = _moving_case(0.01, 3.0, **over)
    (py, cp), (nat, cn) = _run_both(sc)
    _same(py, nat, cp, cn, LOGS + ID_LOGS if approach else LOGS[:-2] + ID_LOGS)
    assert cp.identifier.name == "track" and not cp.identifier.estimate_normal
    assert py.metrics["surface"]["motion"] == nat.metrics["surface"]["motion"]
