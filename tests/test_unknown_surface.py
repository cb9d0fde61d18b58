"""An unknown surface (``[belief] shape = "unknown"``): a plane the controller is not told.

The truth is a plane tilted 10 degrees along the path (it rises 3.5 cm over the 20 cm
stroke); the controller starts from a horizontal guess through the path start (the
world's up), approaches along it, estimates the normal from the
momentum observer's force and the contact velocity, tracks the surface's position along
the guess and presses along the estimate. Measured at defaults (kelvin-voigt 2e4 N/m,
30 N s/m, f_d = 5 + 2 sin(pi t) N, 10 s, window 5-10 s), Coulomb friction 0.3:

=======  ================  =====================  ====================
arm      peak force error  normal error, final    normal error, RMS
=======  ================  =====================  ====================
ur5      0.13 %            0.026 deg              0.021 deg
panda    0.26 %            0.023 deg              0.020 deg
xarm7    1.28 %            0.023 deg              0.021 deg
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
MEASURED_PEAK_PCT = {"ur5": 0.13, "panda": 0.26, "xarm7": 1.28}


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
    assert err["rms"] <= 0.05, err
    assert not m["warnings"], m["warnings"]
    # the whole approach at the contact speed (it cannot slow down for a surface it does
    # not know), then the ramp: tracking starts within distance / speed + 1 s
    a = m["approach"]
    assert m["tracking_start_s"] < a["distance_m"] / a["contact_speed_m_s"] + 1.0
    assert abs(m["surface_found_m"]) < 1e-3  # the truth passes through the path start
    # the controller was not told: it started from the horizontal guess
    assert np.allclose(res.metrics["approach"]["distance_m"], 0.02)
    assert m["backend"] == "native", m.get("backend_reason")  # the tracker is compiled
    assert m["identification"]["model"] == "track"


def test_the_initial_guess_is_the_world_up_or_minus_the_tool_axis_at_q0():
    b = Scenario.from_dict(untold_plane("ur5")).build()
    n = b.task.plane.normal
    assert np.allclose(n, [0.0, 0.0, 1.0])  # against gravity: a surface under the tool
    assert np.allclose(b.task.plane.point, CASES["ur5"][0])
    assert b.task.distance == pytest.approx(0.02)
    assert b.task.search == pytest.approx(0.02)  # task.contact_search: the approach distance
    # a start pose the file gives: minus the tool axis there
    q0 = [0.0, -1.2, 1.5, -1.9, -1.5708, 0.3]
    d = untold_plane("ur5")
    d["robot"]["q0"] = q0
    sc = Scenario.from_dict(d)
    from ttcaf_pin.robot import load_robot

    robot = load_robot("ur5")
    want = -(robot.frame_pose(robot.q_from_angles(q0)).rotation @ robot.tool_axis)
    assert np.allclose(sc.belief_plane(None, robot, np.zeros(3)).normal, want)


def test_contact_search_is_for_an_unknown_surface_only():
    d = untold_plane("ur5", task={"contact_search": 0.01})
    d["belief"] = {"shape": "plane"}
    with pytest.raises(ScenarioError) as ei:
        Scenario.from_dict(d).build()
    assert ei.value.key == "task.contact_search"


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
