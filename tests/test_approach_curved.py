"""An approach phase onto a curved surface (it used to fail when the run's metrics read the
desired force's normal: ``ApproachReference`` had no ``normals``; the compiled loop read the
tracking task's normals on the run's clock instead of the tracking clock)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from ttcaf_pin import native
from ttcaf_pin.scenario import load_scenario

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(backend: str):
    sc = load_scenario(EXAMPLES / "sphere_polish.toml")
    sc = sc.replace(**{"task.approach": 0.02, "duration": 2.5, "simulation.backend": backend})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sc.run(check=False)


def test_sphere_polish_with_an_approach_tracks_along_the_local_normal():
    r = _run("auto")
    m = r.metrics
    assert m["approach"]["distance_m"] == 0.02
    # after the hand-over the desired force acts along the tracking task's local normal
    t_track = m["tracking_start_s"]
    assert 0.3 < t_track < 1.5
    late = r.t >= t_track + 0.5
    n_d = -r.f_d[late] / np.linalg.norm(r.f_d[late], axis=1)[:, None]
    tilt = np.degrees(np.arccos(np.clip(n_d @ np.array([0.0, 0.0, 1.0]), -1.0, 1.0)))
    assert tilt.max() > 10.0  # the circle is 15 degrees down the ball's side
    assert m["force_error_peak_pct"] < 0.5, m["force_error_peak_pct"]


@pytest.mark.skipif(not native.available(), reason="the compiled extension is not built")
def test_the_compiled_loop_equals_the_python_loop_after_the_hand_over():
    a, b = _run("python"), _run("auto")
    assert (a.metrics["backend"], b.metrics["backend"]) == ("python", "native")
    assert a.metrics["tracking_start_s"] == b.metrics["tracking_start_s"]
    for key in ("tau", "f_hat", "q"):
        x, y = getattr(a, key), getattr(b, key)
        err = float(np.abs(x - y).max()) / float(np.abs(x).max())
        assert err < 1e-9, (key, err)
