"""An unknown surface (``[belief] shape = "unknown"``): a plane the controller is not told.

The truth is a plane tilted 10 degrees along the path (it rises 3.5 cm over the 20 cm
stroke); the controller starts from a horizontal guess through the path start (minus the
tool axis at the posture), approaches along the tool axis, estimates the normal from the
momentum observer's force and the contact velocity, tracks the surface's position along
the guess and presses along the estimate. Measured at defaults (kelvin-voigt 2e4 N/m,
30 N s/m, f_d = 5 + 2 sin(pi t) N, 10 s, window 5-10 s), Coulomb friction 0.3:

=======  ================  =====================  ====================
arm      peak force error  normal error, final    normal error, RMS
=======  ================  =====================  ====================
ur5      0.71 %            0.046 deg              0.060 deg
panda    0.36 %            0.044 deg              0.059 deg
xarm7    1.28 %            0.051 deg              0.060 deg
=======  ================  =====================  ====================

Target (the issue): <= 2 % peak force error and <= 1 degree of normal error.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ttcaf_pin.exceptions import ScenarioError
from ttcaf_pin.scenario import Scenario

TILT = 10.0
CASES = {  # start on the truth plane, horizontal path direction
    "ur5": ([0.45, 0.1, 0.2], [0.0, -1.0, 0.0]),
    "panda": ([0.4, 0.1, 0.3], [0.0, -1.0, 0.0]),
    "xarm7": ([0.35, 0.0, 0.22], [1.0, 0.0, 0.0]),
}
#: Measured (above), with the tolerance a change must stay within.
MEASURED_PEAK_PCT = {"ur5": 0.71, "panda": 0.36, "xarm7": 1.28}


def untold_plane(robot: str, mu: float = 0.3, **more) -> dict:
    start, u = CASES[robot]
    u, z = np.asarray(u), np.array([0.0, 0.0, 1.0])
    a = math.radians(TILT)
    normal = math.cos(a) * z - math.sin(a) * u  # rises along the path
    env = {"model": "kelvin-voigt", "stiffness": 2.0e4, "damping": 30.0}
    if mu:
        env["friction"] = mu
    d = {
        "name": f"{robot}-unknown",
        "duration": 10.0,
        "robot": {"model": robot},
        "surface": {"point": start, "normal": normal.tolist()},
        "environment": env,
        "task": {
            "start": start,
            "end": (np.asarray(start) + 0.2 * u).tolist(),  # in the guessed plane
            "period": 8.0,
            "force": {"offset": 5.0, "amplitude": 2.0, "frequency": 0.5},
        },
        "estimator": {"type": "momentum"},
        "belief": {"shape": "unknown"},
    }
    for k, v in more.items():
        d.setdefault(k, {}).update(v)
    return d


@pytest.mark.parametrize("robot", sorted(CASES))
def test_untold_tilted_plane_is_found_and_followed(robot):
    res = Scenario.from_dict(untold_plane(robot)).run()
    m = res.metrics
    s = m["surface"]
    assert s["shape"] == "plane" and s["belief"] == "unknown"
    err = s["normal_error_deg"]
    # the issue's targets
    assert m["force_error_peak_pct"] <= 2.0, m["force_error_peak_pct"]
    assert err["final"] <= 1.0 and err["rms"] <= 1.0, err
    # what was measured (module docstring), with a margin
    assert m["force_error_peak_pct"] <= 1.5 * MEASURED_PEAK_PCT[robot] + 0.1
    assert err["rms"] <= 0.15, err
    assert m["tracking_start_s"] < 2.0 and not m["warnings"], m["warnings"]
    # the controller was not told: it started from the horizontal guess
    assert np.allclose(res.metrics["approach"]["distance_m"], 0.02)
    assert m["backend"] == "python" and "identifier 'track'" in m["backend_reason"]
    assert m["identification"]["model"] == "track"


def test_the_initial_guess_is_minus_the_tool_axis():
    b = Scenario.from_dict(untold_plane("ur5")).build()
    n = b.task.plane.normal
    assert math.degrees(math.acos(n @ [0.0, 0.0, 1.0])) < 1.0  # the UR5's tool points down
    assert np.allclose(b.task.plane.point, CASES["ur5"][0])
    assert b.task.distance == pytest.approx(0.02)


@pytest.mark.parametrize(
    "more, key",
    [
        ({"belief": {"shape": "sphere"}}, "belief.shape"),
        ({"simulation": {"engine": "mujoco"}}, "belief.shape"),
        ({"controller": {"type": "ttc"}}, "belief.shape"),
        ({"identification": {"model": "auto"}}, "identification.model"),
        ({"task": {"approach": 0.0}}, "task.approach"),
        ({"surface": {"shape": "sphere", "center": [0.45, 0.1, 0.0], "radius": 0.2}},
         "belief.shape"),
    ],
)  # fmt: skip
def test_unsupported_combinations_name_the_key(more, key):
    with pytest.raises(ScenarioError) as ei:
        Scenario.from_dict(untold_plane("ur5", **more)).build()
    assert ei.value.key == key, (ei.value.key, str(ei.value))
    assert "\n" not in str(ei.value)


def test_example_runs_at_target():
    """examples/unknown_plane.toml (the UR5 case above) as shipped."""
    from pathlib import Path

    sc = Scenario.from_toml(Path(__file__).parents[1] / "examples" / "unknown_plane.toml")
    m = sc.run().metrics
    assert m["force_error_peak_pct"] <= 2.0 and m["surface"]["normal_error_deg"]["final"] <= 1.0
    assert m["force_error_peak_pct"] <= 1.5 * MEASURED_PEAK_PCT["ur5"] + 0.1


def test_shape_plane_alone_changes_nothing():
    from ttcaf_pin.scenario.validate import identification_settings

    d = untold_plane("ur5", mu=0.0)
    d["belief"] = {"shape": "plane"}
    assert identification_settings(Scenario.from_dict(d)) == {"model": "none"}
    d["belief"] = {"shape": "unknown"}
    assert identification_settings(Scenario.from_dict(d)) == {
        "model": "track",
        "estimate_normal": True,
    }
