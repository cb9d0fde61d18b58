"""Online contact identification on the compiled loop (src/identification.hpp).

The built-in identifiers (``linear``, ``hunt-crossley``, ``auto``) with the identified law
(position law with its normal IK correction and contact search, stiff-contact force law,
and the outer-loop form of TTC / TTCA / SPR, where it sets the force loop's compliance) run
compiled in ``simulate``; the compiled loop agrees with the Python loop sample by sample,
and leaves the identifier (estimates, trust, switches, its least squares) and the
recorder's log as the Python loop does. (The paper preset's TTCAF with the momentum
observer is compared on TTCA: its impact transient amplifies round-off to 1e-4 by 0.2 s
with or without identification.)
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ttcaf_pin import native
from ttcaf_pin.estimation.identification import LinearIdentifier
from ttcaf_pin.scenario import Scenario, paper_scenario

pytestmark = [
    pytest.mark.skipif(not native.available(), reason="no compiled extension"),
    pytest.mark.filterwarnings("ignore::ttcaf_pin.exceptions.RunWarning"),  # short runs
]

ROOT = Path(__file__).resolve().parents[1]
IDENT = {"controller.type": "ttca", "estimator": {"type": "momentum"},
         "identification": {"model": "auto"}}  # fmt: skip
LOGS = ("q", "v", "tau", "f", "f_hat", "e", "edot", "v_d", "p", "delta")
ID_LOGS = ("id_stiffness", "id_exponent", "id_force", "delta_c")


def _run_both(sc: Scenario):
    res = {}
    for backend in ("python", "native"):
        res[backend] = sc.replace(**{"simulation.backend": backend}).run(check=False)
    return res["python"], res["native"]


def _close(a, b, what, rel=1e-9, scale=None):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, what
    assert np.array_equal(np.isnan(a), np.isnan(b)), what
    if scale is None:
        scale = max(float(np.nanmax(np.abs(a))) if np.isfinite(a).any() else 0.0, 1e-9)
    for k in range(len(a)):
        err = np.atleast_1d(a[k] - b[k])
        err = float(np.linalg.norm(err[~np.isnan(err)]))
        assert err <= rel * scale, (what, k, err, scale)


def _same(py, nat, f_s: float):
    assert py.metrics["backend"] == "python" and nat.metrics["backend"] == "native"
    assert nat.metrics.get("backend_reason") is None
    for key in LOGS + ID_LOGS:
        _close(getattr(py, key), getattr(nat, key), key)
    assert np.array_equal(py.saturated, nat.saturated)
    assert np.array_equal(py.id_trusted, nat.id_trusted)
    assert py.id_trusted.any()  # the runs reach trust: the trusted law is compared too
    # Estimates that are differences of near-equal numbers on an exact law (the true offset
    # and damping are 0, the residual of a near-exact fit is sqrt(syy - b . theta)) are
    # compared on the scale of what they describe: the surface offset on the run's
    # penetration, the damping as a force at the run's penetration rate, the residual on
    # the largest desired force (a cancellation: round-off of it, 1e-8).
    d_s = float(np.max(np.abs(py.delta)))
    v_s = float(np.max(np.abs(np.gradient(py.delta, py.t))))
    _close(py.id_surface_offset, nat.id_surface_offset, "id_surface_offset", scale=d_s)
    _close(py.id_damping * v_s, nat.id_damping * v_s, "id_damping", scale=f_s)
    _close(py.id_residual, nat.id_residual, "id_residual", rel=1e-8, scale=f_s)
    mp, mn = py.metrics["identification"], nat.metrics["identification"]
    assert mp.keys() == mn.keys()
    tol = {"residual": 1e-8 * f_s, "surface_offset": 1e-9 * d_s, "damping": 1e-9 * f_s / v_s}
    for key, val in mp.items():
        if key in tol:
            assert abs(val - mn[key]) <= tol[key], key
        elif isinstance(val, float) and math.isfinite(val):
            assert abs(val - mn[key]) <= 1e-9 * max(abs(val), 1e-12), key
        else:
            assert val == mn[key], key


def _compare_objects(sc: Scenario):
    """The identifier after the run: estimates, trust, least squares."""
    objs = []
    for backend in ("python", "native"):
        b = sc.replace(**{"simulation.backend": backend}).build()
        from ttcaf_pin.simulation import simulate

        r = simulate(b["robot"], b["plane"], b["contact"], b["controller"], b["config"], b["q0"])
        objs.append((r, b["controller"]))
    (rp, cp), (rn, cn) = objs
    assert rn.metrics["backend"] == "native"
    ip, inn = cp.identifier, cn.identifier
    ep, en = ip.estimates(), inn.estimates()
    tol = {"residual": 1e-8 * ip.fs, "surface_offset": 1e-9 * ip.ds,
           "damping": 1e-9 * ip.fs / ip.vs}  # fmt: skip
    for key, val in ep.items():
        if key in tol:
            assert abs(val - en[key]) <= tol[key], key
        elif isinstance(val, float) and math.isfinite(val):
            assert abs(val - en[key]) <= 1e-9 * max(abs(val), 1e-12), key
        else:
            assert val == en[key] or (val != val and en[key] != en[key]), key
    assert ip.trusted == inn.trusted and ip.t_trusted == inn.t_trusted
    assert ip.switches == inn.switches and ip.basis_in_use() == inn.basis_in_use()
    for fp, fn in zip(ip.fits, inn.fits):
        assert fp.rls.n == fn.rls.n and fp.trusted == fn.trusted
        _close(fp.rls.theta[None], fn.rls.theta[None], "theta", rel=1e-7)
    assert cp.force_loop.c0 == pytest.approx(cn.force_loop.c0, rel=1e-9)
    assert cp.identified_law.replaces_rho == cn.identified_law.replaces_rho
    return ip


def test_paper_identification_matches_python_sample_by_sample():
    """The benchmark's mode (paper preset, TTCA, momentum, ``auto``), through trust."""
    sc = paper_scenario(**IDENT).replace(duration=2.5)
    py, nat = _run_both(sc)
    _same(py, nat, 0.5)
    ident = _compare_objects(sc)
    assert ident.trusted


UR5_BELIEF = {"belief.stiffness": 2e4, "belief.model": "kelvin-voigt", "belief.damping": 40.0}


@pytest.mark.parametrize(
    ("toml", "duration", "over"),
    [
        # the examples as they are: TTCAF, the identified position law
        ("paper_k_x2.toml", 2.5, {}),  # believed stiffness half the true one
        ("ur5_stiff_1e4.toml", 2.2, {}),
        # the outer-loop form (TTCA) with a belief that differs, on the UR5
        ("ur5_stiff_1e4.toml", 2.2, {"controller.type": "ttca", **UR5_BELIEF}),
        # the stiff-contact force law (feed-forward of f_d, PI on the force error)
        ("paper_stiff_1e4.toml", 2.2, {"identification.law": "force"}),
        # the wall further than believed: the contact search moves the prior, then trust
        ("paper_wall_further.toml", 7.0, {}),
        # a Hunt-Crossley truth: the auto fit switches basis
        ("paper_hunt_crossley.toml", 2.2, {}),
        # the fit on the measured force (a sensor)
        ("paper_k_x2.toml", 1.5, {"identification.source": "sensor", "estimator.type": "sensor"}),
    ],
    ids=[
        "paper_k_x2",
        "ur5_position",
        "ur5_ttca",
        "force_law",
        "search",
        "hunt_crossley",
        "sensor_source",
    ],  # fmt: skip
)
def test_identification_with_a_differing_belief_matches_python(toml, duration, over):
    sc = Scenario.from_toml(ROOT / "examples" / "identification" / toml)
    sc = sc.replace(duration=duration, window=[0.0, duration], **over)
    py, nat = _run_both(sc)
    f_s = float(np.max(np.abs(py.f_d_n)))
    _same(py, nat, f_s)


def test_what_the_compiled_identification_does_not_cover_names_itself():
    """A fit of one's own and the robot loop's step run in Python, with a reason naming
    them."""

    class MyFit(LinearIdentifier):
        name = "my-fit-native-test"

        def force(self, d, v=0.0):
            return super().force(d, v)

    b = paper_scenario(**IDENT).replace(duration=0.01).build()
    ctrl = b["controller"]
    ctrl.reset(0.0, b["q0"], np.zeros(ctrl.robot.nv))
    assert native.controller_supports(ctrl) is None
    assert "robot loop" in native.controller_supports(ctrl, per_step=True)
    ctrl.identifier = ctrl.identified_law.ident = MyFit()
    ctrl.reset(0.0, b["q0"], np.zeros(ctrl.robot.nv))
    why = native.controller_supports(ctrl)
    assert "MyFit" in why and "overrides force" in why
    r = (  # (the tracker is compiled: tests/test_native_tracking.py)
        paper_scenario(**{**IDENT, "identification": {"model": "track"}})
        .replace(duration=0.01)
        .run(check=False)
    )
    assert r.metrics["backend"] == "native"
