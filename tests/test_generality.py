"""Any arm out of the box (issue 12): sensorless force tracking at default settings.

Two families of 10 s runs (window [5, 10] s), each within the issue's bounds
(no divergence, peak force error <= 5 %; the median over the grid <= 2 % is a
property of the whole table, which ``benchmarks/generality_table.py`` computes
and the README shows):

* the issue's cases, as scenario files in ``tests/data`` (the Kinova one is
  written here, it needs the installed URDF's path);
* cases generated from each listed arm's own kinematics (``tests/generality.py``).

The whole grid (9 arms x 3 planes x 3 contact laws x 2 estimators, 162 runs,
about 40 CPU minutes) is too long for the suite (10 s runs cost about 15 s of
CPU each): by default each arm runs one cell (plane, contact law and estimator
rotate with the arm; ``benchmarks/generality_table.py --representative`` runs
both estimators of each), and each issue case runs with one estimator (they
alternate). ``TTCAF_GRID=1`` runs every cell of both families.
"""

from __future__ import annotations

import os
import statistics
from pathlib import Path

import generality as G
import pytest

from ttcaf_pin import native
from ttcaf_pin.scenario import Scenario, read_toml

DATA = Path(__file__).resolve().parent / "data"
FULL = os.environ.get("TTCAF_GRID") == "1"
PEAK_WORST = 5.0  # %
PEAK_MEDIAN = 2.0  # %
# The estimate itself (issue 26: the force tracked while the fuzzy estimate did not):
# RMS of f_hat - f over the window, as a share of the largest desired force. The paper's
# task with the paper's gains: 0.028 N of 0.5 N (5.6 %); at defaults 0.011 N (2.3 %).
EST_WORST = 0.05

ISSUE_CASES = [
    ("xarm7_tilted_kv.toml", "fuzzy"),
    ("xarm7_wall.toml", "momentum"),
    ("ur5_hc_table.toml", "fuzzy"),
    ("ur10_kv_table.toml", "momentum"),
    ("kinova_urdf", "fuzzy"),
    ("arm4_table.toml", "momentum"),
]
if FULL:
    ISSUE_CASES = [(f, e) for f, _ in ISSUE_CASES for e in G.ESTIMATORS]


def kinova_urdf_scenario(tmp_path) -> Path:
    """The Kinova Jaco loaded by the path of its URDF (not by name), pressing on a table."""
    import example_robot_data as erd
    from example_robot_data.robots_loader import ROBOTS

    loader = ROBOTS["kinova"]
    rel = loader.path + "/" + loader.urdf_subpath + "/" + loader.urdf_filename
    urdf = Path(erd.getModelPath(rel)) / rel
    text = (DATA / "kinova_urdf.toml.in").read_text().replace("@URDF@", str(urdf))
    p = tmp_path / "kinova_urdf.toml"
    p.write_text(text)
    return p


def run_file(path: Path, estimator: str) -> dict:
    d = read_toml(path)
    d["estimator"] = {"type": estimator}
    r = Scenario.from_dict(d, file=str(path)).run()
    return r.metrics


@pytest.mark.slow
@pytest.mark.parametrize("name,estimator", ISSUE_CASES)
def test_issue_cases_track_at_defaults(tmp_path, name, estimator):
    path = kinova_urdf_scenario(tmp_path) if name == "kinova_urdf" else DATA / name
    m = run_file(path, estimator)
    assert m["window"] == [5.0, 10.0]
    assert m["force_error_peak_pct"] <= PEAK_WORST, m["warnings"]
    assert not any("does not track" in w for w in m["warnings"])
    f = read_toml(path)["task"]["force"]
    f_max = f["offset"] + f.get("amplitude", 0.0)
    assert m["force_estimate_rms_error"] <= EST_WORST * f_max


def _cells():
    if FULL:
        return list(G.grid())
    # one of the two representative cells per arm, the estimator alternating with the arm
    rep = list(G.representative())
    return [rep[2 * i + (i % 2)] for i in range(len(G.ARMS))]


_RESULTS: dict = {}


@pytest.mark.slow
@pytest.mark.parametrize("arm,plane,contact,estimator", _cells())
def test_generated_case_tracks_at_defaults(arm, plane, contact, estimator):
    from ttcaf_pin.robot import load_robot

    try:
        robot = load_robot(arm)
    except Exception as exc:  # listed by `ttcaf-pin robots` but not loadable (yet)
        pytest.skip(f"{arm} does not load: {str(exc).splitlines()[0][:160]}")
    d = G.case(arm, plane, contact, estimator, robot=robot)
    m = G.run_case(d)
    assert m["diverged"] is None, f"diverged at {m['diverged']} s"
    if native.available():  # realistic signals and the probe on the compiled loop (issue 25)
        assert m["backend"] == "native", m.get("backend_reason")
    _RESULTS[(arm, plane, contact, estimator)] = m["force_error_peak_pct"]
    assert m["force_error_peak_pct"] <= PEAK_WORST
    f_max = d["task"]["force"]["offset"] + d["task"]["force"]["amplitude"]
    if estimator == "momentum":
        # Under the realistic measurement model the momentum observer's gain comes from
        # the noise it measures on its first 2.5 s (ttcaf_pin.realdata.probe): at the
        # sampled default 0.5/T it read the velocity's noise through M, 0.50-2.7 N RMS on
        # the heavier arms (UR10 table 2.7 N); at the derived gain 0.02-0.23 N (whole grid).
        choice = m["tuning"]["estimator"]["gain_choice"]
        assert choice["gain"] is not None, choice.get("reason")
        assert m["tuning"]["estimator"]["gain"] == choice["gain"]
    assert m["force_estimate_rms_error"] <= EST_WORST * f_max


OBLIQUE_ARMS = [a for a in G.ARMS if a not in G.FEW_JOINTS]


@pytest.mark.slow
@pytest.mark.parametrize("arm", [] if FULL else OBLIQUE_ARMS)
def test_oblique_plane_at_defaults(arm):
    """Issue 26: a plane tilted another way than the grid's three (here 35 degrees towards
    an azimuth 40 degrees off the base direction: the tool turns about two axes), Kelvin-
    Voigt, fuzzy estimator, default orientation "normal": tracks, estimates, and does not
    ride the effort limits (the full grid runs it with every contact law and estimator)."""
    from ttcaf_pin.robot import load_robot

    d = G.case(arm, "oblique", "kelvin-voigt", "fuzzy", robot=load_robot(arm))
    m = G.run_case(d)
    assert m["diverged"] is None, f"diverged at {m['diverged']} s"
    assert m["force_error_peak_pct"] <= PEAK_WORST, m["warnings"]
    f_max = d["task"]["force"]["offset"] + d["task"]["force"]["amplitude"]
    assert m["force_estimate_rms_error"] <= EST_WORST * f_max
    samples = m["duration"] * m["control_rate"]
    assert m["saturated_samples"] <= 0.005 * samples, m["warnings"]


@pytest.mark.slow
def test_generated_cases_median():
    """Per estimator, the median of the generated cells run above (skips if none ran)."""
    for est in G.ESTIMATORS:
        vals = [v for k, v in _RESULTS.items() if k[3] == est]
        if len(vals) < 3:
            pytest.skip("the generated cases did not run in this session")
        assert statistics.median(vals) <= PEAK_MEDIAN, (est, sorted(vals))


@pytest.mark.slow
def test_a_tool_rotation_out_of_reach_is_named():
    """The Kinova cannot point its tool straight down at its reference point, 0.74 m
    out (no IK seed reaches that pose, not even ignoring the joint limits): a run
    there is refused naming ``task.orientation``, no silent fallback to another
    rotation (the generator moves that table towards the base, ``G.SHIFTS``)."""
    from ttcaf_pin.exceptions import ScenarioError
    from ttcaf_pin.robot import load_robot

    p0 = [float(x) for x in G.arm_geometry(load_robot("kinova"))["p0"]]
    d = {
        "duration": 0.01,
        "robot": {"model": "kinova"},
        "surface": {"point": p0, "normal": [0.0, 0.0, 1.0]},
        "environment": {"model": "spring", "stiffness": 2000.0},
        "task": {
            "start": p0,
            "end": [p0[0], p0[1] + 0.1, p0[2]],
            "period": 10.0,
            "force": {"offset": 5.0},
        },
    }
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(d).build()
    assert info.value.key == "task.orientation"
    assert "in reach, but not with that tool rotation" in str(info.value)
