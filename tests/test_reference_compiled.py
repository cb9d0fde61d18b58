"""The compiled joint-reference planner against the Python one (issue 25).

* :meth:`TaskReference.point_samples` / :meth:`~TaskReference.penetration_samples`
  (one array pass) equal :meth:`~TaskReference.point` / ``penetration`` at every
  sample, for the laws vectorised (spring, Kelvin-Voigt) and those looped
  (Hunt-Crossley, a subclass of the task);
* ``plan_joint_reference(backend="auto")`` (``_ttcaf_pin_native.ReferencePlanner``)
  gives the ``q_d``, ``qdot_d``, ``qddot_d`` and ``p`` of ``backend="python"`` to
  1e-12 rad, 1e-11 rad/s, 1e-9 rad/s^2 (the same operations in the same order;
  measured 1e-15, 6e-15, 3e-12: a redundant arm's ``qddot_d`` is a difference of
  ``qdot_d`` over 1 ms) on the paper's arm (3-D task), the UR5 (6-D) and the
  redundant Panda (6-D with the null-space posture term);
* a path that leaves the workspace fails at the same sample with the same message;
* :meth:`TaskReference.hints` (array pass) equals the per-sample values.

Run with ``-s`` to see the measured deviations.
"""

from __future__ import annotations

import numpy as np
import pytest

from ttcaf_pin import native
from ttcaf_pin.contact import HuntCrossley, KelvinVoigt, Plane, Spring
from ttcaf_pin.exceptions import UnreachablePath
from ttcaf_pin.reference import (
    CosinePath,
    ForceProfile,
    TaskReference,
    inverse_kinematics,
    plan_joint_reference,
)
from ttcaf_pin.robot import load_robot

needs_native = pytest.mark.skipif(not native.available(), reason="no compiled extension")

KF = 86.9
WALL = Plane([1.2, 0.0, 0.0], [-1.0, 0.0, 0.0])
TOL_Q, TOL_V, TOL_A = 1e-12, 1e-11, 1e-9


def _paper_task(belief=None):
    return TaskReference(
        WALL,
        CosinePath([1.2, 0, 1], [1.2, 0, 0], 20.0),
        ForceProfile(0.3, 0.2, 1.0),
        Spring(KF) if belief is None else belief,
    )


class _Shifted(TaskReference):
    """A user task (subclass): its own point(), so point_samples must loop over it."""

    def point(self, t):
        p, pd, pdd = super().point(t)
        return p + 1e-3 * np.array([0.0, 0.0, t]), pd + np.array([0.0, 0.0, 1e-3]), pdd


@pytest.mark.parametrize(
    "belief", [Spring(KF), KelvinVoigt(KF, 3.0), HuntCrossley(2.0e4, 0.3, 1.5), "subclass"]
)
def test_point_samples_equal_point_per_sample(belief):
    ts = np.arange(0, 3001) * 1e-3
    if belief == "subclass":
        task = _Shifted(WALL, CosinePath([1.2, 0, 1], [1.2, 0, 0], 20.0),
                        ForceProfile(0.3, 0.2, 1.0), Spring(KF))  # fmt: skip
    else:
        task = _paper_task(belief)
    P, Pd, Pdd = task.point_samples(ts)
    ref = [task.point(float(t)) for t in ts]
    for i, X in enumerate((P, Pd, Pdd)):
        R = np.array([r[i] for r in ref])
        err = float(np.abs(X - R).max())
        scale = max(1.0, float(np.abs(R).max()))
        print(f"\n[point_samples {type(belief).__name__} d{i}] max |diff| = {err:.3g}")
        assert err <= 1e-14 * scale
    d, dd, ddd = task.penetration_samples(ts)
    pen = np.array([task.penetration(float(t)) for t in ts])
    # per column, to its scale: numpy's sin and power may differ from libm's in the last
    # bit, and delta'' holds F'', a central difference of the believed stiffness with
    # step 1e-4 delta, which turns that bit into ~1e-12 of delta'' (measured 3.5e-13)
    err = np.abs(np.c_[d, dd, ddd] - pen).max(axis=0)
    assert np.all(err <= np.array([1e-14, 1e-14, 1e-11]) * np.abs(pen).max(axis=0)), err


@pytest.mark.parametrize("belief", [Spring(KF), HuntCrossley(2.0e4, 0.3, 1.5)])
def test_zero_force_gives_zero_penetration(belief):
    """f_d dipping to 0 (offset = |amplitude|): point()'s f <= 0 branch, array and scalar."""
    task = TaskReference(WALL, CosinePath([1.2, 0, 1], [1.2, 0, 0], 20.0),
                         ForceProfile(0.2, 0.2, 1.0), belief)  # fmt: skip
    ts = np.array([0.75, 0.7500001, 0.3, 0.7499])
    d, dd, ddd = task.penetration_samples(ts)
    pen = np.array([task.penetration(float(t)) for t in ts])
    np.testing.assert_allclose(np.c_[d, dd, ddd], pen, rtol=1e-12, atol=1e-20)


def test_hints_equal_the_per_sample_values():
    for task in (_paper_task(), _paper_task(HuntCrossley(2.0e4, 0.3, 1.5))):
        h = task.hints(20.0)
        ts = np.linspace(0.0, 20.0, 2001)
        pen = np.array([task.penetration(t)[:2] for t in ts])
        assert h.f_max == pytest.approx(max(task.force.value(t) for t in ts), rel=1e-15)
        assert h.delta_max == pytest.approx(pen[:, 0].max(), rel=1e-14)
        assert h.delta_dot_max == pytest.approx(np.abs(pen[:, 1]).max(), rel=1e-14)


def _compare(robot, task, duration, q0, name, **kw):
    a = plan_joint_reference(robot, task, duration, 1000.0, q0, backend="python", **kw)
    b = plan_joint_reference(robot, task, duration, 1000.0, q0, backend="auto", **kw)
    dq = float(np.abs(a.q - b.q).max())
    dv = float(np.abs(a.v - b.v).max())
    da = float(np.abs(a.a - b.a).max())
    dp = float(np.abs(a.p - b.p).max())
    print(f"\n[compiled planner {name}] |dq| {dq:.3g} |dv| {dv:.3g} |da| {da:.3g} |dp| {dp:.3g}")
    assert a.q.shape == b.q.shape and a.a.shape == b.a.shape
    assert dq <= TOL_Q and dv <= TOL_V and da <= TOL_A and dp <= 1e-14


@needs_native
def test_compiled_planner_equals_python_paper_arm():
    robot = load_robot("planar-2link")
    task = _paper_task()
    q0 = inverse_kinematics(robot, task.point(0.0)[0], None, np.array([0.2, 1.0]))
    _compare(robot, task, 4.0, q0, "planar-2link")


@needs_native
def test_compiled_planner_equals_python_ur5_6d():
    robot = load_robot("ur5")
    task = TaskReference(
        Plane([0.45, 0.1, 0.2], [0.0, 0.0, 1.0]),
        CosinePath([0.45, 0.1, 0.2], [0.45, -0.1, 0.2], 4.0),
        ForceProfile(5.0, 2.0, 1.0),
        KelvinVoigt(2000.0, 5.0),
    )
    R0 = robot.frame_pose(robot.posture).rotation
    q0 = inverse_kinematics(robot, task.path.position(0.0), R0, robot.posture)
    _compare(robot, task, 1.5, q0, "ur5")


@needs_native
def test_compiled_planner_equals_python_panda_redundant():
    robot = load_robot("panda")
    task = TaskReference(
        Plane([0.4, 0.15, 0.3], [0.0, 0.0, 1.0]),
        CosinePath([0.4, 0.15, 0.3], [0.4, -0.15, 0.3], 4.0),
        ForceProfile(5.0, 2.0, 1.0),
        HuntCrossley(2.0e5, 0.3, 1.5),
    )
    R0 = robot.frame_pose(robot.posture).rotation
    q0 = inverse_kinematics(robot, task.path.position(0.0), R0, robot.posture)
    _compare(robot, task, 1.5, q0, "panda", posture_gain=2.0)


@needs_native
def test_compiled_planner_fails_where_python_fails():
    """A floor path leaving the 2 m reach: same sample, same message, both backends."""
    robot = load_robot("planar-2link")
    floor = Plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    task = TaskReference(
        floor, CosinePath([1.0, 0, 0], [5.0, 0, 0], 20.0), ForceProfile(0.3), Spring(KF)
    )
    q0 = inverse_kinematics(robot, task.point(0.0)[0], None, np.array([-0.5, 1.0]))
    msgs = []
    for backend in ("python", "auto"):
        with pytest.raises(UnreachablePath) as info:
            plan_joint_reference(robot, task, 10.0, 100.0, q0, backend=backend)
        msgs.append(str(info.value))
    print("\n" + "\n".join(msgs))
    assert "path unreachable at t = " in msgs[1]
    assert msgs[0] == msgs[1]


@needs_native
def test_compiled_planner_reports_progress():
    robot = load_robot("planar-2link")
    task = _paper_task()
    q0 = inverse_kinematics(robot, task.point(0.0)[0], None, np.array([0.2, 1.0]))
    for backend in ("python", "auto"):
        calls = []
        plan_joint_reference(robot, task, 2.5, 1000.0, q0, backend=backend,
                             progress=lambda k, n, c=calls: c.append((k, n)))  # fmt: skip
        assert calls == [(1000, 2501), (2000, 2501), (2501, 2501)], backend


@needs_native
def test_compiled_streaming_equals_python_streaming_panda():
    """The streaming reference on the compiled planner (one sample per call, task samples
    256 at a time) gives the Python steps' samples, restart included."""
    from ttcaf_pin.reference import StreamingTrajectory

    robot = load_robot("panda")
    task = TaskReference(
        Plane([0.4, 0.15, 0.3], [0.0, 0.0, 1.0]),
        CosinePath([0.4, 0.15, 0.3], [0.4, -0.15, 0.3], 4.0),
        ForceProfile(5.0, 2.0, 1.0),
        Spring(2000.0),
    )
    R0 = robot.frame_pose(robot.posture).rotation
    q0 = inverse_kinematics(robot, task.path.position(0.0), R0, robot.posture)
    a = StreamingTrajectory(robot, task, 0.4, 1000.0, q0, backend="python")
    b = StreamingTrajectory(robot, task, 0.4, 1000.0, q0, backend="auto")
    assert b._sol.compiled is not None and a._sol.compiled is None
    for k in (*range(300), 5, 399):  # 5: behind the window, solved again from sample 0
        for x, y, tol in zip(a.sample(k), b.sample(k), (TOL_Q, TOL_V, TOL_A), strict=True):
            np.testing.assert_allclose(y, x, rtol=0, atol=tol)
