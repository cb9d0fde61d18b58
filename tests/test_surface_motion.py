"""A moving surface, ``[surface.motion]`` (issue 23): the geometry, the plant's clock,
the scenario keys and the refusal of a motion the arm cannot follow."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from ttcaf_pin.contact import KelvinVoigt, Plane
from ttcaf_pin.exceptions import ScenarioError
from ttcaf_pin.scenario import Scenario
from ttcaf_pin.surfaces import Sphere
from ttcaf_pin.surfaces.motion import MovingSurface

A = np.array([0.004, -0.003, 0.01])
F = 0.5

BASE = {
    "duration": 1.0,
    "robot": {"model": "ur5", "frame": "tool0"},
    "surface": {"point": [0.45, 0.1, 0.2], "normal": [0.0, 0.0, 1.0]},
    "environment": {"model": "spring", "stiffness": 2000.0},
    "task": {
        "start": [0.45, 0.1, 0.2],
        "end": [0.45, -0.1, 0.2],
        "period": 2.0,
        "force": {"offset": 5.0},
    },  # fmt: skip
    "controller": {"type": "ttcaf"},
    "estimator": {"type": "momentum"},
}


def _scenario(motion, **more) -> Scenario:
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in BASE.items()}
    d["surface"]["motion"] = motion
    d.update(more)
    return Scenario.from_dict(d)


@pytest.mark.parametrize("base", [Plane([0.1, 0.2, 0.3], [0.0, 0.6, 0.8]),
                                  Sphere([0.1, 0.2, 0.3], 0.2)])  # fmt: skip
def test_geometry_is_the_base_shifted_by_the_offset(base):
    s = MovingSurface(base, A, F)
    rng = np.random.default_rng(1)
    P = rng.normal(0.0, 0.3, (20, 3)) + [0.1, 0.2, 0.3]
    for t in (0.0, 0.3, 1.1):
        s.set_time(t)
        o = A * math.sin(2 * math.pi * F * t)
        for p in P[:5]:
            ref = base.local(*(p - o))
            assert s.local(*p) == pytest.approx(ref, abs=1e-15)
        np.testing.assert_allclose(s.signed_distances(P), base.signed_distances(P - o), atol=1e-15)
        np.testing.assert_allclose(s.closest_points(P), base.closest_points(P - o) + o, atol=1e-15)
        # the velocity is the derivative of the offset (central differences)
        h = 1e-6
        fd = (s.offset(t + h) - s.offset(t - h)) / (2 * h)
        np.testing.assert_allclose(s.velocity, fd, atol=1e-8)
    ts = np.linspace(0.0, 2.0, 20)
    along = s.along(ts)
    N, D = along.normals(P), along.signed_distances(P)
    for i in (0, 7, 19):
        s.set_time(ts[i])
        np.testing.assert_allclose(N[i], s.normals(P[i : i + 1])[0], atol=1e-15)
        assert D[i] == pytest.approx(s.signed_distances(P[i : i + 1])[0], abs=1e-15)


def test_a_still_moving_plant_is_the_plant_per_step():
    """Amplitude 0: MovingPlant steps exactly as Plant (RK4 and semi-implicit Euler)."""
    from ttcaf_pin.robot import load_robot
    from ttcaf_pin.simulation import Plant
    from ttcaf_pin.surfaces.moving_plant import MovingPlant

    robot = load_robot("planar-2link")
    plane = Plane([0.0, 0.0, 1.2], [0.0, 0.0, 1.0])
    law = KelvinVoigt(stiffness=2000.0, damping=20.0)
    q0, v0, tau = np.array([0.9, -0.6]), np.array([0.3, -0.2]), np.array([5.0, 1.0])
    for integ in ("rk4", "semi-implicit-euler"):
        a = Plant(robot, plane, law)
        b = MovingPlant(robot, MovingSurface(plane, [0.0, 0.0, 0.0], 1.0), law)
        qa, va, qb, vb = q0, v0, q0, v0
        for _ in range(50):
            qa, va = a.advance(qa, va, tau, 1e-4, 5, integ)
            qb, vb = b.advance(qb, vb, tau, 1e-4, 5, integ)
        np.testing.assert_allclose(qb, qa, atol=1e-12)
        np.testing.assert_allclose(vb, va, atol=1e-12)
        assert b.time == pytest.approx(50 * 5 * 1e-4, abs=1e-12)


def test_contact_reads_the_velocity_relative_to_the_surface():
    """Kelvin-Voigt on a plane moving along its normal: f_n = k delta + c (-(v - o') . n)."""
    from ttcaf_pin.robot import load_robot
    from ttcaf_pin.surfaces.moving_plant import MovingPlant

    robot = load_robot("planar-2link")
    q, v = np.array([0.9, -0.6]), np.array([0.3, -0.2])
    p = robot.frame_position(q) if hasattr(robot, "frame_position") else None
    plane0 = Plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    k, c = 2000.0, 20.0
    s = MovingSurface(plane0, [0.0, 0.0, 0.01], 0.5)
    plant = MovingPlant(robot, s, KelvinVoigt(stiffness=k, damping=c))
    plant.contact_force(q, v)
    p = plant.point.copy()
    # put the plane 3 mm above the point at t = 0.3 s
    s.base = Plane([0.0, 0.0, p[2] + 0.003 - 0.01 * math.sin(math.pi * 0.3)], [0.0, 0.0, 1.0])
    s.set_time(0.3)
    f, delta, ddot, J = plant.contact_force(q, v)
    vn = float((J @ v)[2] - 0.01 * math.pi * math.cos(math.pi * 0.3))
    assert delta == pytest.approx(0.003, abs=1e-12)
    assert ddot == pytest.approx(-vn, abs=1e-12)
    assert -f[2] == pytest.approx(k * 0.003 + c * (-vn), rel=1e-12)


def test_the_loop_and_the_plant_share_the_clock():
    """The logged penetration is the truth at the logged time: n . (p0 + o(t)) - n . p."""
    sc = _scenario({"amplitude": [0.0, 0.0, 0.002], "frequency": 2.0}, duration=0.3)
    res = sc.run()
    t, p, delta = res.t, res.p, res.delta
    o = 0.002 * np.sin(2 * np.pi * 2.0 * t)
    np.testing.assert_allclose(delta, 0.2 + o - p[:, 2], atol=1e-12)
    m = res.metrics
    assert m["surface"]["motion"] == {"amplitude": [0.0, 0.0, 0.002], "frequency": 2.0}
    assert m["backend"] == "native"  # the moving plane has a compiled plant


def test_the_controller_is_not_told():
    b = _scenario({"amplitude": [0.0, 0.0, 0.01], "frequency": 0.5}).build()
    assert isinstance(b["plane"], MovingSurface)
    assert isinstance(b["task"].plane, Plane) and not isinstance(b["task"].plane, MovingSurface)
    np.testing.assert_allclose(b["task"].plane.point, [0.45, 0.1, 0.2])


@pytest.mark.parametrize(
    "motion, key, match",
    [
        ({"amplitude": [0.0, 0.0, 0.05], "frequency": 20.0}, "surface.motion.frequency",
         "faster than the arm can follow"),
        ({"amplitude": [0.0, 0.0, 0.001], "frequency": 60.0}, "surface.motion.frequency",
         "accelerates"),
        ({"amplitude": [0.0, 0.0, 0.01]}, "surface.motion.frequency", "missing"),
        ({"amplitude": [0.0, 0.01], "frequency": 1.0}, "surface.motion.amplitude", None),
        ({"amplitude": [0.0, 0.0, 0.01], "frequency": -1.0}, "surface.motion.frequency", None),
        ({"amplitude": [0.0, 0.0, 0.01], "frequency": 1.0, "phase": 0.0},
         "surface.motion.phase", None),
    ],
)  # fmt: skip
def test_bad_motion_names_the_key(motion, key, match):
    with pytest.raises(ScenarioError) as ei:
        _scenario(motion).build()
    assert ei.value.key == key, (ei.value.key, str(ei.value))
    if match:
        assert match in str(ei.value)


def test_mujoco_is_refused():
    with pytest.raises(ScenarioError) as ei:
        _scenario({"amplitude": [0.0, 0.0, 0.01], "frequency": 0.5},
                  simulation={"engine": "mujoco"}).build()  # fmt: skip
    assert ei.value.key == "surface.motion"


def test_cli_one_error_line_exit_2(tmp_path):
    f = tmp_path / "fast.toml"
    f.write_text(_scenario({"amplitude": [0.0, 0.0, 0.05], "frequency": 20.0}).to_toml())
    cmd = [sys.executable, "-m", "ttcaf_pin.cli", "run", str(f), "--out", str(tmp_path / "out")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), r.stderr
    assert "surface.motion.frequency" in lines[0] and "fast.toml" in lines[0]
    assert not (tmp_path / "out" / "metrics.json").exists()


# ------------------------------------------------------------ tracking the moving surface
def _arm_case(arm: str, amplitude: float, duration: float, **more) -> dict:
    """The arm's own table case of the generality grid (Hunt-Crossley, momentum), the
    surface moving ``amplitude`` m along its normal at 0.5 Hz."""
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
    from generality import case

    d = case(arm, "table", "hunt-crossley", "momentum")
    n = np.array(d["surface"]["normal"])
    d["surface"]["motion"] = {"amplitude": (amplitude * n).tolist(), "frequency": 0.5}
    d["duration"] = duration
    d.update(more)
    return d


def test_untold_moving_surface_is_tracked_ur5():
    """+-10 mm at 0.5 Hz, untold: default identification "track"; the force holds
    (measured 0.89 % peak, offset within 0.010 mm; without tracking 420 %)."""
    res = Scenario.from_dict(_arm_case("ur5", 0.01, 4.0)).run()
    m = res.metrics
    assert m["identification"]["model"] == "track"
    assert m["force_error_peak_pct"] <= 2.0, m["force_error_peak_pct"]
    # the tracked offset (penetration where the true surface begins) is -o(t) . n;
    # the estimates are logged every 10 samples (held between)
    k = np.arange(res.t.size)
    w = (res.t >= 2.0) & (k % 10 == 0)
    o_n = 0.01 * np.sin(np.pi * res.t)
    err = np.abs(res.id_surface_offset[w] + o_n[w])
    # a 3-pole filter at w = 30 rad/s tracks a sine of W = pi rad/s to (W / w)^3
    assert err.max() <= 1.5 * (np.pi / 30.0) ** 3 * 0.01, err.max()


def test_without_tracking_the_untold_motion_breaks_the_force():
    d = _arm_case("ur5", 0.01, 2.0, identification={"model": "none"})
    m = Scenario.from_dict(d).run().metrics
    assert m["force_error_peak_pct"] > 50.0  # measured 85 % over [1, 2] s


@pytest.mark.slow
@pytest.mark.parametrize("arm", ["ur5", "panda", "xarm7"])
def test_moving_surface_generality(arm):
    """The issue's target, at defaults: peak <= 2 % over the second half (measured
    0.89 % on each of the three)."""
    m = Scenario.from_dict(_arm_case(arm, 0.01, 6.0)).run().metrics
    assert m["force_error_peak_pct"] <= 2.0, m["force_error_peak_pct"]


# ------------------------------------------------------------ identification with an approach
def test_identification_runs_with_an_approach():
    """Refused before (ConfigurationError at construction). The identifier observes from
    the start and shapes the reference from tracking on: a moving surface met by an
    approach is tracked (measured 0.88 % peak over [3, 6] s) and trusted soon after
    the first contact (measured 0.15 s after it)."""
    d = _arm_case("ur5", 0.01, 6.0)
    d["task"] = dict(d["task"], approach=0.02)
    m = Scenario.from_dict(d).run().metrics
    assert m["identification"]["model"] == "track" and m["identification"]["trusted"]
    t_c = m["first_contact_s"]
    assert 0.0 < m["identification"]["time_trusted"] - t_c <= 0.3
    assert m["tracking_start_s"] > t_c
    assert m["force_error_peak_pct"] <= 2.0, m["force_error_peak_pct"]


@pytest.mark.slow
def test_fitted_identification_with_an_approach():
    """A believed surface 2 mm off, met by an approach: model "auto" fits the offset from
    the contact (measured 2.11 mm) and the force holds after its switch (measured
    0.09 % peak over [4, 8] s)."""
    d = _arm_case("ur5", 0.0, 8.0)
    del d["surface"]["motion"]
    n = np.array(d["surface"]["normal"])
    d["belief"] = {"point": (np.array(d["surface"]["point"]) + 0.002 * n).tolist()}
    d["task"] = dict(d["task"], approach=0.01)
    m = Scenario.from_dict(d).run().metrics
    ident = m["identification"]
    assert ident["model"] == "auto" and ident["trusted"]
    assert ident["surface_offset"] == pytest.approx(0.002, abs=2e-4)
    assert m["force_error_peak_pct"] <= 1.0, m["force_error_peak_pct"]


def test_track_on_a_curved_surface_is_refused():
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in BASE.items()}
    d["surface"] = {"shape": "sphere", "center": [0.45, 0.1, 0.05], "radius": 0.15,
                    "motion": {"amplitude": [0.0, 0.0, 0.01], "frequency": 0.5}}  # fmt: skip
    d["task"] = {"path": "circle", "center": [0.45, 0.1, 0.2], "radius": 0.03, "period": 2.0,
                 "force": {"offset": 5.0}}  # fmt: skip
    sc = Scenario.from_dict(d)
    assert sc.identification_settings() == {"model": "none"}  # not the tracker by default
    d["identification"] = {"model": "track"}
    with pytest.raises(ScenarioError) as ei:
        Scenario.from_dict(d).build()
    assert ei.value.key == "identification.model"
