"""MuJoCo runs on the compiled controller step (issue "speed everywhere").

A run with ``[simulation] engine = "mujoco"`` is not covered by the compiled loop (the
plant is MuJoCo); under ``backend = "auto"`` its controller steps compiled
(``Controller.compiled_step``) while MuJoCo and the loop stay in Python. Oracles: the
pure-Python run (``backend = "python"``, the controller's Python step), sample by
sample, over a run short enough that ``rho r`` has not amplified round-off yet; and
``metrics.json``'s ``backend_reason`` saying where each part runs.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from ttcaf_pin import native  # noqa: E402
from ttcaf_pin.scenario import paper_scenario  # noqa: E402

pytestmark = pytest.mark.skipif(not native.available(), reason="no compiled extension")

_KEYS = ("q", "v", "tau", "f", "f_hat", "e", "edot", "p", "delta")


def _pair(duration: float, **over):
    out = {}
    for backend in ("python", "auto"):
        sc = paper_scenario(
            duration=duration,
            **{"simulation.engine": "mujoco", "simulation.backend": backend, **over},
        )
        out[backend] = sc.run(check=False)
    return out["python"], out["auto"]


def _same_logs(py, fast, tol: float) -> None:
    for key in _KEYS:
        a, b = getattr(py, key), getattr(fast, key)
        assert a.shape == b.shape
        scale = max(float(np.abs(a).max()), 1e-9)
        for k in range(len(a)):
            err = float(np.linalg.norm(np.atleast_1d(a[k] - b[k])))
            assert err <= tol * scale, (key, k, err)
    assert np.array_equal(py.saturated, fast.saturated)


@pytest.mark.parametrize(
    ("over", "duration"),
    [
        ({}, 0.15),  # calibrated contact, fuzzy estimator
        # the momentum observer amplifies round-off faster (so does the own plant's
        # compiled loop): 100 samples
        ({"simulation.mujoco_contact": "law", "estimator": {"type": "momentum"}}, 0.1),
        ({"controller.type": "ttca", "estimator": {"type": "momentum"}}, 0.1),
    ],
)
def test_mujoco_run_steps_the_controller_compiled(over, duration):
    py, fast = _pair(duration, **over)
    assert py.metrics["engine"] == fast.metrics["engine"] == "mujoco"
    assert py.metrics["backend"] == fast.metrics["backend"] == "python"  # the loop
    why = fast.metrics["backend_reason"]
    assert "engine 'mujoco'" in why and "controller steps compiled" in why, why
    assert py.metrics["backend_reason"] == "backend = 'python'"
    assert np.abs(py.f).max() > 0.1  # in contact
    # the compiled step equals the Python step per step to 1e-12; the closed loop grows
    # round-off (1e-9 over 100-150 samples, as the own plant's compiled loop, test_native)
    _same_logs(py, fast, 1e-9)


def test_mujoco_run_with_an_uncovered_controller_says_so():
    """A controller the compiled step does not cover (online identification) steps
    in Python, and ``backend_reason`` says why."""
    sc = paper_scenario(
        duration=0.05,
        **{
            "simulation.engine": "mujoco",
            "controller.type": "ttca",
            "estimator": {"type": "momentum"},
            "identification": {"model": "linear"},
        },
    )
    why = sc.run(check=False).metrics["backend_reason"]
    assert "engine 'mujoco'" in why and "controller steps in Python too" in why, why
