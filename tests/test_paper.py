"""Issue 4: the paper's targets on its full 20 s preset (SPEC section 3).

Paper (Fig. 8, Figs. 5-6): TTCAF peak force error under +-1.5 %; with a force
sensor, errors below 1e-4 (here: peak force error <= 0.1 %, sampled at 1 kHz
with zero-order hold); without force information the arm does not track
(here: >= 10 %). The preset written as a scenario file gives the same run.
Each run takes about 5-8 s; run with ``-s`` to see the numbers.
"""

from __future__ import annotations

import numpy as np
import pytest

from ttcaf_pin.scenario import PAPER_TOML, paper_scenario

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

pytestmark = pytest.mark.slow

#: SPEC section 3, verbatim: the preset as a scenario file.
SPEC_PAPER_TOML = """
name = "paper"
duration = 20.0
[robot]
model = "planar-2link"
frame = "tip"
[surface]
point = [1.2, 0.0, 0.0]
normal = [-1.0, 0.0, 0.0]
[environment]
model = "spring"
stiffness = 86.9
[task]
start = [1.2, 0.0, 1.0]
end = [1.2, 0.0, 0.0]
period = 20.0
[task.force]
offset = 0.3
amplitude = 0.2
frequency = 1.0
[controller]
type = "ttcaf"
[estimator]
type = "fuzzy"
"""

_RUNS: dict = {}


@pytest.fixture(scope="module")
def paper_run():
    """``paper_run(name)``: the full preset with that controller, run once per module."""

    def get(controller: str):
        if controller not in _RUNS:
            res = paper_scenario(controller).run()
            m = res.metrics
            print(
                f"\n[paper/{controller}] peak {m['force_error_peak_pct']:.4g} %, "
                f"RMS {m['force_error_rms_pct']:.4g} %, position peak "
                f"{m['position_error_peak']:.3g} m, estimate RMS error "
                f"{m['force_estimate_rms_error']:.3g} N ({m['wall_time_s']:.1f} s wall)"
            )
            _RUNS[controller] = res
        return _RUNS[controller]

    yield get
    _RUNS.clear()


def _check_preset(res):
    m = res.metrics
    assert m["duration"] == 20.0 and m["window"] == [10.0, 20.0]
    assert m["control_rate"] == 1000.0 and len(res.t) == 20001
    assert m["saturated_samples"] == 0


def test_ttcaf_meets_the_paper_bound(paper_run):
    res = paper_run("ttcaf")
    _check_preset(res)
    m = res.metrics
    assert m["controller"] == "ttcaf" and m["estimator"] == "fuzzy"
    assert m["force_error_peak_pct"] <= 1.5
    assert m["force_error_rms_pct"] < m["force_error_peak_pct"]
    # the fuzzy estimate carries most of the contact force (RMS over the window; the
    # rest shows up as a small position error, i.e. a force error through the wall)
    sel = res.t >= 10.0
    f_rms = float(np.sqrt(np.mean(res.f_n[sel] ** 2)))
    assert m["force_estimate_rms_error"] < 0.2 * f_rms


def test_sensor_feedforward_is_nearly_exact(paper_run):
    res = paper_run("sensor")
    _check_preset(res)
    m = res.metrics
    assert m["estimator"] == "sensor"
    assert m["force_error_peak_pct"] <= 0.1
    assert m["force_estimate_rms_error"] == 0.0  # the ideal sensor reads the true force
    assert m["position_error_peak"] < 1e-4


def test_no_force_information_does_not_track(paper_run):
    res = paper_run("no-force")
    _check_preset(res)
    m = res.metrics
    assert m["estimator"] == "none"
    assert m["force_error_peak_pct"] >= 10.0
    # ... and the ranking of the paper's Figs. 5, 6, 8
    assert (
        paper_run("sensor").metrics["force_error_peak_pct"]
        < paper_run("ttcaf").metrics["force_error_peak_pct"]
        < m["force_error_peak_pct"]
    )


def test_paper_toml_is_the_spec_preset():
    """SPEC's preset plus the paper's gains, which the file now states: without them
    every gain is derived from the arm and the control period (docs/tuning.md)."""
    spec = tomllib.loads(SPEC_PAPER_TOML)
    spec["controller"].update(K=[100.0, 80.0], Lambda=[1.0, 1.0], rho_max=1.0)
    spec["estimator"]["gain_ratio"] = 1000.0 / 86.9  # 1000 N/m on the 86.9 N/m beam
    assert tomllib.loads(PAPER_TOML) == spec


def test_compare_row_keeps_the_scenarios_estimator_settings():
    """``compare``'s ``ttcaf-fb`` row uses the paper's fuzzy gain (its default estimator is
    the scenario's), the same run as ``paper --controller ttcaf-fb``; a sensor row gets
    its own estimator's defaults."""
    from ttcaf_pin.compare import run_rows

    sc = paper_scenario().replace(duration=0.3, window=[0.1, 0.3])
    rows = run_rows(sc, rows=("ttcaf-fb", "ttc"))
    fb = sc.replace(**{"controller.type": "ttcaf-fb"}).run()
    assert rows["ttcaf-fb"].metrics["estimator_params"] == fb.metrics["estimator_params"]
    assert rows["ttcaf-fb"].metrics["force_error_peak_pct"] == fb.metrics["force_error_peak_pct"]
    assert rows["ttc"].metrics["estimator"] == "sensor"
