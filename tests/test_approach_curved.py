"""An approach phase onto a curved surface (it used to fail when the run's metrics read the
desired force's normal: ``ApproachReference`` had no ``normals``)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ttcaf_pin.scenario import load_scenario

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_sphere_polish_with_an_approach_tracks_along_the_local_normal():
    sc = load_scenario(EXAMPLES / "sphere_polish.toml")
    sc = sc.replace(**{"task.approach": 0.02, "duration": 3.0})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = sc.run(check=False)
    m = r.metrics
    assert m["approach"]["distance_m"] == 0.02
    # after the hand-over the desired force acts along the tracking task's local normal
    t_track = m["tracking_start_s"]
    assert 0.3 < t_track < 1.5
    late = r.t >= t_track + 0.5
    f_d = r.f_d[late]
    n_d = -f_d / np.linalg.norm(f_d, axis=1)[:, None]
    tilt = np.degrees(np.arccos(np.clip(n_d @ np.array([0.0, 0.0, 1.0]), -1.0, 1.0)))
    assert tilt.max() > 10.0  # the circle is 15 degrees down the ball's side
    assert m["force_error_peak_pct"] < 0.5, m["force_error_peak_pct"]
    assert "curved" in (m.get("backend_reason") or "")
