"""Any listed arm loads and runs; IK wraps and tries seeds; tool orientation; approach phase.

Oracles: forward kinematics (the IK and the approach line land where asked),
the definition of the normal rotation (``R a = -n``, nearest the hint: its
angle to the hint equals the angle between ``R_hint a`` and ``-n``), the
robot's own joint limits, and the phase times of a run against the true
penetration in its log.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from ttcaf_pin import cli
from ttcaf_pin.approach import ApproachReference
from ttcaf_pin.exceptions import ConfigurationError, ScenarioError
from ttcaf_pin.reference import (
    inverse_kinematics,
    normal_rotation,
    start_configuration,
    target_rotation,
)
from ttcaf_pin.robot import BUNDLED_ROBOTS, ERD_ROBOTS, TOOL_AXES, load_robot
from ttcaf_pin.scenario import Scenario, paper_scenario

LISTED = list(BUNDLED_ROBOTS) + list(ERD_ROBOTS)


def plane_in_reach(robot):
    """A plane through the contact point at the posture, from the arm's own
    kinematics: its normal is the direction the contact point moves best in
    (first left singular vector of the linear Jacobian, so the push is far
    from a singular direction, e.g. along a stretched arm), the path runs
    along the second one."""
    p = robot.frame_position(robot.posture)
    u, _, _ = np.linalg.svd(robot.frame_jacobian(robot.posture))
    n, t = u[:, 0], u[:, 1]
    return p, n, t


def scenario_for(name, duration=1.0, **task):
    robot = load_robot(name)
    p, n, t = plane_in_reach(robot)
    # Contact and force scaled by the arm's normal inertia Lambda_n at the
    # posture: contact frequency sqrt(k / Lambda_n) = 100 rad/s, and a push of
    # at most 8 m/s^2 times Lambda_n (3 N on every arm but the 40 g SO-100).
    terms = robot.compute(robot.posture, np.zeros(robot.nv))
    Jn = n @ terms.J
    lam = 1.0 / float(Jn @ np.linalg.solve(terms.M, Jn))
    d = {
        "name": name,
        "duration": duration,
        "window": [duration / 2, duration],
        "robot": {"model": name},
        "surface": {"point": p.tolist(), "normal": n.tolist()},
        "environment": {"model": "spring", "stiffness": 1e4 * lam},
        "task": {
            "start": (p - 0.02 * t).tolist(),
            "end": (p + 0.02 * t).tolist(),
            "period": 4.0,
            "force": {"offset": min(3.0, 8.0 * lam)},
            "orientation": "keep",  # the posture's: "normal" has its own tests
            **task,
        },
        # the geometry under test, not the estimator's tuning: TTCAF's law
        # with the sensed force as its feed-forward
        "estimator": {"type": "sensor"},
    }
    return Scenario.from_dict(d)


# ------------------------------------------------------------ robots list
@pytest.mark.parametrize("name", LISTED)
def test_listed_arm_frames_command(name, capsys):
    assert cli.main(["frames", name]) == 0
    out = capsys.readouterr().out
    frame = BUNDLED_ROBOTS[name].frame if name in BUNDLED_ROBOTS else ERD_ROBOTS[name]
    assert f"default contact frame {frame!r}" in out


@pytest.mark.slow
@pytest.mark.parametrize("name", LISTED)
def test_listed_arm_runs_on_a_plane_in_reach(name):
    res = scenario_for(name).run()
    m = res.metrics
    assert math.isfinite(m["force_error_peak_pct"])
    assert m["position_error_peak"] < 5e-3
    ang = res.q_angles
    robot = res.robot
    assert robot.within_limits(robot.angles_from_q(robot.posture))
    assert np.all(ang >= robot.lower - 1e-6) and np.all(ang <= robot.upper + 1e-6)


def test_tool_axes_cover_the_list():
    assert set(TOOL_AXES) == set(ERD_ROBOTS)
    for name in ("z1", "so100"):  # duplicate frame names, the added jaw-tip frame
        robot = load_robot(name)
        assert robot.frame == ERD_ROBOTS[name]
        np.testing.assert_allclose(robot.tool_axis, TOOL_AXES[name])


def test_kinova_posture_moved_inside_its_limits():
    robot = load_robot("kinova")
    assert robot.posture_adjusted == ["j2s6s200_joint_3"]
    a = robot.angles_from_q(robot.posture)
    assert robot.within_limits(a)
    assert a[2] == pytest.approx(1.5 * math.pi, abs=1e-3)  # -pi/2 + 2 pi, the same pose


# ------------------------------------------------------------------ IK
def test_wrap_angles_moves_by_whole_turns_into_the_limits():
    robot = load_robot("ur5")
    a = np.array([22.0, -1.2, 1.5, -1.87, -1.57, -7.0])
    w = robot.wrap_angles(a)
    assert robot.within_limits(w)
    np.testing.assert_allclose((w - a) / (2 * math.pi), np.round((w - a) / (2 * math.pi)))
    np.testing.assert_array_equal(w[1:5], a[1:5])  # inside: kept
    # same pose
    np.testing.assert_allclose(
        robot.frame_position(robot.q_from_angles(w)),
        robot.frame_position(robot.q_from_angles(a)),
        atol=1e-12,
    )


def test_ik_from_a_far_seed_ends_inside_the_limits():
    robot = load_robot("ur5")
    seed = robot.q_from_angles([0.0, -1.2, 1.5, -1.87, -1.57, 6.0 * math.pi])
    p = robot.frame_position(robot.posture) + [0.05, 0.02, 0.0]
    q = inverse_kinematics(robot, p, None, seed)
    assert robot.within_limits(robot.angles_from_q(q))
    np.testing.assert_allclose(robot.frame_position(q), p, atol=1e-9)


def test_wall_behind_the_ur5_is_reached():
    """Wall at x = -0.45 m (outward normal +x, towards the robot): behind the
    posture's tool. One seed from the posture fails; the seed list reaches it."""
    robot = load_robot("ur5")
    p, n = np.array([-0.45, 0.1, 0.3]), np.array([1.0, 0.0, 0.0])
    q, R = start_configuration(robot, p, "normal", n)
    pose = robot.frame_pose(q)
    np.testing.assert_allclose(pose.translation, p, atol=1e-9)
    np.testing.assert_allclose(pose.rotation @ robot.tool_axis, -n, atol=1e-9)
    assert robot.within_limits(robot.angles_from_q(q))
    q2, _ = start_configuration(robot, p, "normal", n)  # deterministic
    np.testing.assert_array_equal(q, q2)


def test_seed_and_initial_state_are_separate():
    base = scenario_for("ur5", duration=0.2).to_dict()
    robot = load_robot("ur5")
    q_init = robot.angles_from_q(robot.posture) + 0.01
    base["robot"]["q0"] = q_init.tolist()
    base["robot"]["seed"] = robot.angles_from_q(robot.posture).tolist()
    b = Scenario.from_dict(base).build()
    np.testing.assert_allclose(b["q0"], robot.q_from_angles(q_init))  # the initial state
    # the plan starts on the path, from the seed
    np.testing.assert_allclose(
        robot.frame_position(b["trajectory"].q[0]), b["task"].point(0.0)[0], atol=1e-9
    )


# ---------------------------------------------------------- orientation
def test_normal_rotation_is_the_nearest_with_the_axis_into_the_surface():
    rng = np.random.default_rng(3)
    for _ in range(20):
        R_hint = pin.exp3(rng.normal(size=3))
        a = rng.normal(size=3)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        R = normal_rotation(R_hint, a, n)
        np.testing.assert_allclose(R @ (a / np.linalg.norm(a)), -n, atol=1e-12)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        ang = np.linalg.norm(pin.log3(R @ R_hint.T))
        u = R_hint @ a / np.linalg.norm(a)
        assert ang == pytest.approx(math.acos(np.clip(-u @ n, -1, 1)), abs=1e-9)
    # opposite vectors: a half turn
    R = normal_rotation(np.eye(3), [0, 0, 1], [0, 0, 1])
    np.testing.assert_allclose(R @ [0, 0, 1], [0, 0, -1], atol=1e-12)


def test_explicit_orientations_and_errors():
    robot = load_robot("ur5")
    rpy = [math.pi, 0.0, 0.3]
    np.testing.assert_allclose(
        target_rotation(robot, rpy, None, robot.posture), pin.rpy.rpyToMatrix(*rpy)
    )
    M = pin.rpy.rpyToMatrix(*rpy)
    np.testing.assert_allclose(target_rotation(robot, M.tolist(), None, robot.posture), M)
    with pytest.raises(ConfigurationError, match="not a rotation"):
        target_rotation(robot, (2 * M).tolist(), None, robot.posture)
    with pytest.raises(ConfigurationError, match="valid: normal, keep"):
        target_rotation(robot, "down", None, robot.posture)
    assert target_rotation(load_robot("planar-2link"), "normal", [1, 0, 0], None) is None
    d = scenario_for("ur5", duration=0.2).to_dict()
    d["task"]["orientation"] = "sideways"
    with pytest.raises(ScenarioError, match="task.orientation"):
        Scenario.from_dict(d)


@pytest.mark.parametrize("name", ["xarm7", "kinova"])
def test_normal_orientation_holds_along_the_path(name):
    """A wall in front of the arm: the tool axis points into it at every sample."""
    robot = load_robot(name)
    p, _, _ = plane_in_reach(robot)
    n = np.array([-1.0, 0.0, 0.0]) if p[0] > 0 else np.array([1.0, 0.0, 0.0])
    t = np.array([0.0, 1.0, 0.0])
    d = scenario_for(name, duration=0.3).to_dict()
    d["surface"] = {"point": p.tolist(), "normal": n.tolist()}
    d["task"].update(
        start=(p - 0.02 * t).tolist(), end=(p + 0.02 * t).tolist(), orientation="normal"
    )
    b = Scenario.from_dict(d).build()
    traj = b["trajectory"]
    for k in (0, len(traj) // 2, len(traj) - 1):
        R = robot.frame_pose(traj.q[k]).rotation
        np.testing.assert_allclose(R @ robot.tool_axis, -n, atol=1e-8)


# ------------------------------------------------------------- approach
@pytest.fixture(scope="module")
def paper_approach():
    sc = paper_scenario(**{"task.approach": 0.05, "duration": 4.0, "estimator.type": "momentum"})
    return sc.build(), sc.run()


def test_approach_line_lands_on_the_line(paper_approach):
    b, _ = paper_approach
    ref = b["task"]
    assert isinstance(ref, ApproachReference)
    robot = b["robot"]
    p0, n = ref.path.position(0.0), ref.plane.normal
    for s in np.linspace(-0.05, ref.s0 + 1e-3, 37):
        np.testing.assert_allclose(robot.frame_position(ref._q_at(s)), p0 - n * s, atol=1e-9)
    np.testing.assert_allclose(ref._q_at(ref.s0), b["trajectory"].q[0], atol=1e-13)
    np.testing.assert_allclose(robot.frame_position(b["q0"]), p0 + 0.05 * n, atol=1e-9)


def test_approach_phases_impact_and_window(paper_approach):
    _, res = paper_approach
    m = res.metrics
    t_touch, t_det, t_track = m["first_contact_s"], m["contact_detected_s"], m["tracking_start_s"]
    assert 0.5 < t_touch < t_det < t_track < 2.5
    # out of contact, and no desired force, before the touch
    assert np.all(res.delta[res.t < t_touch] <= 0)
    assert np.all(res.f_d_n[res.t < t_det] == 0)
    # the estimator follows the impact instead of blowing up
    assert m["impact_peak_force_N"] < 2.0 * m["tracking_start_force_N"]
    assert m["impact_peak_force_estimate_N"] < 2.0 * m["impact_peak_force_N"]
    assert m["window"][0] >= t_track
    assert m["force_error_peak_pct"] < 10.0


def test_window_before_tracking_is_clipped_with_a_warning():
    sc = paper_scenario(
        **{
            "task.approach": 0.02,
            "duration": 2.0,
            "window": [0.1, 2.0],
            "estimator.type": "momentum",
        }
    )
    m = sc.run().metrics
    assert m["window"][0] == pytest.approx(m["tracking_start_s"])
    assert any("before tracking starts" in w for w in m["warnings"])
