"""The streaming joint reference (issue 14): solved per sample, equal to the planned one.

Oracle: :func:`plan_joint_reference` (itself checked against closed forms and
finite differences in test_reference.py). The streaming reference runs the
same warm-started solver one sample at a time, so its samples must equal the
planned ones to rounding: the tolerance is 1e-12 (rad, rad/s, rad/s^2), far
below the 1e-11 m of the Newton steps, so a different seed or a different
velocity / acceleration definition (e.g. a one-sided instead of the central
difference on the redundant arm: 0.34 rad/s^2 here; ``J^+ (xddot - Jdot v)``
without the null-space motion: 7.8e-3 rad/s^2) fails it.
"""

from __future__ import annotations

import numpy as np
import pytest

from ttcaf_pin import make_controller, paper_scenario
from ttcaf_pin.contact import Plane, Spring
from ttcaf_pin.exceptions import ReferenceEnded, ScenarioError, UnreachablePath
from ttcaf_pin.reference import (
    CosinePath,
    ForceProfile,
    JointTrajectory,
    StreamingTrajectory,
    TaskReference,
    inverse_kinematics,
    joint_reference,
    plan_joint_reference,
)
from ttcaf_pin.robot import load_robot

TOL = 1e-12


def _case(name, duration):
    robot = load_robot(name)
    q0 = robot.posture.copy()
    p0 = robot.frame_position(q0)
    n = np.array([0.0, 0.0, 1.0])
    plane = Plane(p0, n)
    path = CosinePath(p0, p0 + np.array([0.0, 0.08, 0.0]), 0.3)
    task = TaskReference(plane, path, ForceProfile(5.0, 2.0, 5.0), Spring(2000.0))
    R0 = robot.frame_pose(q0).rotation
    q0 = inverse_kinematics(robot, task.point(0.0)[0], R0, q0)
    planned = plan_joint_reference(robot, task, duration, 1000.0, q0, check_limits=False)
    stream = StreamingTrajectory(robot, task, duration, 1000.0, q0, check_limits=False)
    return robot, planned, stream


@pytest.mark.parametrize("arm", ["ur5", "panda"])  # 6-D task; redundant 7-dof (null space)
def test_streaming_samples_equal_the_planned_ones(arm):
    robot, planned, stream = _case(arm, 0.12)
    assert len(stream) == len(planned) == 121
    for k in range(len(stream)):
        q, v, a = stream.sample(k)
        np.testing.assert_allclose(q, planned.q[k], rtol=0, atol=TOL)
        np.testing.assert_allclose(v, planned.v[k], rtol=0, atol=TOL)
        np.testing.assert_allclose(a, planned.a[k], rtol=0, atol=TOL)
        np.testing.assert_allclose(stream.p[k], planned.p[k], rtol=0, atol=TOL)
    if arm == "panda":  # the acceleration is the central difference of qdot_d, not J^+ ...
        assert stream._diff
    # looking back past the window restarts the solver: the same numbers again
    np.testing.assert_allclose(stream.q[5], planned.q[5], rtol=0, atol=TOL)
    np.testing.assert_allclose(stream.a[len(stream) - 1], planned.a[-1], rtol=0, atol=TOL)
    with pytest.raises(ReferenceEnded, match="outside the streaming reference"):
        stream.sample(len(stream))
    with pytest.raises(TypeError, match="one sample at a time"):
        stream.q[2:5]


def test_streaming_memory_does_not_grow_with_duration():
    robot, _, short = _case("ur5", 0.01)
    long = StreamingTrajectory(robot, short._sol.task, 1e6, 1000.0, short._sol.q0)
    assert len(long) == 10**9 + 1
    sizes = [x.nbytes for x in (long._Q, long._V, long._A, long._P, long._out)]
    assert sum(sizes) == sum(x.nbytes for x in (short._Q, short._V, short._A, short._P, short._out))
    assert sum(sizes) < 2000  # bytes: four samples of a 6-dof arm


def test_a_controller_on_a_streaming_reference_gives_the_planned_torques():
    b = paper_scenario(duration=0.3).build()
    robot, task, traj = b["robot"], b["task"], b["trajectory"]
    assert isinstance(traj, JointTrajectory)  # auto: a short run is planned
    stream = joint_reference(robot, task, 0.3, 1000.0, traj.q[0], mode="streaming")
    assert isinstance(stream, StreamingTrajectory)
    a = make_controller("ttcaf", robot, task, traj, gains=b["controller"].gains)
    s = make_controller("ttcaf", robot, task, stream, gains=b["controller"].gains)
    q, v = b["q0"], np.zeros(2)
    for c in (a, s):
        c.reset(0.0, q, v)
    for k in range(len(traj)):
        t = k * 1e-3
        qk = traj.q[k] + 1e-4 * np.sin(k)
        np.testing.assert_allclose(s.step(t, qk, v), a.step(t, qk, v), rtol=1e-13, atol=1e-12)
    with pytest.raises(ReferenceEnded):
        s.step(0.301, q, v)


def test_scenario_reference_key():
    for mode in ("planned", "streaming"):
        b = paper_scenario(**{"duration": 0.05, "task.reference": mode}).build()
        assert isinstance(b["trajectory"], StreamingTrajectory) == (mode == "streaming")
    sc = paper_scenario(**{"duration": 100.0})
    assert sc.reference_mode(100_001) == "streaming" and sc.reference_mode(5001) == "planned"
    with pytest.raises(ScenarioError, match=r"task\.reference.*valid: auto, planned, streaming"):
        paper_scenario(**{"task.reference": "lazy"})


def test_streaming_checks_the_joint_limits_per_sample():
    robot = load_robot("planar-2link")
    wall = Plane([1.2, 0.0, 0.0], [-1.0, 0.0, 0.0])
    task = TaskReference(
        wall, CosinePath([1.2, 0, 1], [1.2, 0, 0], 20.0), ForceProfile(0.3), Spring(86.9)
    )
    q0 = inverse_kinematics(robot, task.point(0.0)[0], None, np.array([0.3, 1.2]))
    upper = robot.upper[1]
    robot.upper[1] = q0[1] + 1e-3  # joint2 leaves its (tightened) limit soon after the start
    try:
        st = StreamingTrajectory(robot, task, 10.0, 100.0, q0)
        with pytest.raises(UnreachablePath, match=r"joint limits at t = .*'joint2'"):
            for k in range(len(st)):
                st.sample(k)
        assert 0 < k < 200
    finally:
        robot.upper[1] = upper
