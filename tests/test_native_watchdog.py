"""A :class:`~ttcaf_pin.control.watchdog.Watchdog` around a built-in law in ``simulate``:
the compiled loop computes its holds (a sample past the joint reference's end, a non-finite
torque, a sample whose squared norm overflows; ``simulate`` passes no ``dt``, so no missed
deadline), both ``hold`` rules and the ``timeout``, and agrees with the Python loop sample
by sample; the watchdog is left with the same counts, reasons and held record (its
warning is the same)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from ttcaf_pin import native
from ttcaf_pin.control.watchdog import Watchdog
from ttcaf_pin.exceptions import InvalidSample
from ttcaf_pin.scenario import paper_scenario
from ttcaf_pin.simulation import simulate

pytestmark = [
    pytest.mark.skipif(not native.available(), reason="no compiled extension"),
    pytest.mark.filterwarnings("ignore::ttcaf_pin.exceptions.RunWarning"),  # short runs
]

LOGS = ("q", "v", "tau", "f", "f_hat", "e", "edot", "v_d", "p", "delta")


def _both(hold, timeout=None, duration=0.309):
    """The paper preset planned for 0.3 s, run for ``duration``: the samples past 0.3 s are
    refused by the law (its reference ended) and held; the position check reads the
    plan's last point past its end, on both loops."""
    out = []
    for backend in ("python", "native"):
        b = paper_scenario().replace(duration=0.3).build()
        wd = Watchdog(b["controller"], hold=hold, timeout=timeout)
        cfg = replace(b["config"], backend=backend, duration=duration)
        try:
            r = simulate(b["robot"], b["plane"], b["contact"], wd, cfg, b["q0"])
        except InvalidSample as exc:
            r = str(exc)
        out.append((r, wd))
    return out


@pytest.mark.parametrize("hold", ["gravity", "last"])
def test_watchdog_holds_match_python_sample_by_sample(hold):
    (py, wp), (nat, wn) = _both(hold)
    assert py.metrics["backend"] == "python" and nat.metrics["backend"] == "native"
    assert nat.metrics.get("backend_reason") is None
    for key in LOGS:
        a, b = getattr(py, key), getattr(nat, key)
        scale = max(float(np.abs(a).max()), 1e-9)
        for k in range(len(a)):
            assert np.linalg.norm(np.atleast_1d(a[k] - b[k])) <= 1e-9 * scale, (key, k)
    assert np.array_equal(py.saturated, nat.saturated)
    assert wp.holds == wn.holds == 9 and wp.consecutive == wn.consecutive == 9
    assert list(wp.reasons.items()) == list(wn.reasons.items())
    assert py.metrics["warnings"] == nat.metrics["warnings"]
    assert wn.last.held and wn.last.reason == wp.last.reason == "refused by the controller"
    np.testing.assert_allclose(wn.last.tau, wp.last.tau, rtol=1e-9, atol=1e-12)
    assert (wp._tau_last is None) == (wn._tau_last is None) == (hold == "gravity")
    assert wn.inner.tau_prev == pytest.approx(wp.inner.tau_prev, rel=1e-9, abs=1e-12)


def test_a_run_that_outlasts_its_plan_finishes_on_both_loops():
    # 50 ms past the plan: the Python loop's position check indexed past the plan's
    # points (IndexError, a traceback) where the compiled one clamps.
    (py, wp), (nat, wn) = _both("gravity", duration=0.35)
    assert wp.holds == wn.holds == 50
    for key in LOGS:
        a, b = getattr(py, key), getattr(nat, key)
        scale = max(float(np.abs(a).max()), 1e-9)
        assert np.abs(a - b).max() <= 1e-9 * scale, key


def test_watchdog_timeout_raises_the_same_error():
    (py, wp), (nat, wn) = _both("gravity", timeout=0.005)
    assert isinstance(py, str) and py == nat and "6 samples held in a row" in py
    assert wp.holds == wn.holds and list(wp.reasons.items()) == list(wn.reasons.items())


def test_a_watchdog_of_ones_own_runs_in_python():
    class MyWatchdog(Watchdog):
        def step(self, t, q, v, f_measured=None, *, dt=None, tau_measured=None):
            return super().step(t, q, v, f_measured, dt=dt, tau_measured=tau_measured)

    b = paper_scenario().replace(duration=0.01).build()
    cfg = replace(b["config"], backend="auto")
    r = simulate(b["robot"], b["plane"], b["contact"], MyWatchdog(b["controller"]), cfg, b["q0"])
    assert r.metrics["backend"] == "python" and "MyWatchdog" in r.metrics["backend_reason"]


def test_a_non_finite_torque_is_held_as_in_python():
    """A law whose torque is NaN (here: ``W = nan`` in its ``rho r`` term) is held at each
    sample, the estimator integrating the held torque; the same as the Python loop."""
    out = []
    for backend in ("python", "native"):
        b = paper_scenario().replace(duration=0.1).build()
        b["controller"].gains.W = float("nan")
        wd = Watchdog(b["controller"])
        cfg = replace(b["config"], backend=backend)
        out.append((simulate(b["robot"], b["plane"], b["contact"], wd, cfg, b["q0"]), wd))
    (py, wp), (nat, wn) = out
    assert nat.metrics["backend"] == "native"
    assert dict(wp.reasons) == dict(wn.reasons) == {"non-finite torque": len(py.t)}
    for key in LOGS:
        a, b = getattr(py, key), getattr(nat, key)
        assert np.array_equal(np.isnan(a), np.isnan(b)), key
        scale = max(float(np.nanmax(np.abs(a))), 1e-6)  # v: the held arm is at rest, ~1e-15
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * scale, err_msg=key)
    assert py.metrics["warnings"] == nat.metrics["warnings"]
