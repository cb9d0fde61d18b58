"""Issue 4 oracles: from the surface path and the desired force to the joint reference.

* the reference contact point is ``path(t) - n delta_d(t)`` with ``delta_d``
  the inverse of the believed contact law at ``f_d(t)`` (spring: ``f_d / k``;
  Hunt-Crossley: ``(f_d / k)^(1/n)``), and its derivatives are exact;
* ``FK(q_d)`` hits that point to 1e-8 m at every sample (planar-2link paper
  preset, UR5 6-D task, redundant Panda with its null-space term), with the
  orientation kept at ``q0`` to 1e-8 rad on the 6-D arms;
* ``qdot_d``, ``qddot_d`` are the derivatives of the sampled ``q_d``
  (``np.gradient``, second order: truncation ``dt^2 q''' / 6`` ~ 1e-7 at 1 kHz);
* the paper arm's reference is the closed-form elbow-up (``q2 > 0``) 2-link
  inverse kinematics, with its closed-form velocity and acceleration;
* an unreachable path and a path leaving the joint limits raise
  :class:`UnreachablePath` saying when (and which joint).

Run with ``-s`` to see the measured deviations.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ttcaf_pin.contact import HuntCrossley, Plane, Spring
from ttcaf_pin.exceptions import ConfigurationError, UnreachablePath
from ttcaf_pin.reference import (
    CosinePath,
    ForceProfile,
    TaskReference,
    inverse_kinematics,
    plan_joint_reference,
)
from ttcaf_pin.robot import bundled_urdf_dir, load_robot
from ttcaf_pin.scenario import paper_scenario

KF = 86.9  # N/m, the paper's wall
WALL = Plane([1.2, 0.0, 0.0], [-1.0, 0.0, 0.0])
RATE = 1000.0  # Hz

# np.gradient (second order, edge_order=2) against the planned derivatives at
# 1 kHz: the truncation error is dt^2 |q'''| / 6 (interior) and dt^2 |q'''| / 3
# (edges); with |q'''| < ~1 rad/s^3 here that is < 4e-7. Measured: <= 2.5e-7
# (qdot) and <= 8.1e-7 (qddot, one order more of the force sine).
TOL_V = 1e-6  # rad/s
TOL_A = 3e-6  # rad/s^2


def _report(name: str, **values) -> None:
    print(f"\n[{name}] " + ", ".join(f"{k} = {v:.3g}" for k, v in values.items()))


# ------------------------------------------------------------------ closed forms


def ik_2link(x: float, z: float) -> np.ndarray:
    """Elbow-up (q2 > 0) inverse kinematics of the paper's arm, l1 = l2 = 1 m."""
    c2 = (x * x + z * z - 2.0) / 2.0
    q2 = math.acos(c2)
    return np.array([math.atan2(z, x) - math.atan2(math.sin(q2), 1.0 + c2), q2])


def jac_2link(q) -> np.ndarray:
    """Paper J (rows x, y = world x, z), SPEC section 2."""
    q1, q2 = q
    s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
    return np.array([[-s1 - s12, -s12], [c1 + c12, c12]])


def jdot_2link(q, v) -> np.ndarray:
    q1, q2 = q
    w1, w12 = v[0], v[0] + v[1]
    s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
    return np.array([[-c1 * w1 - c12 * w12, -c12 * w12], [-s1 * w1 - s12 * w12, -s12 * w12]])


def fd_gradient(traj):
    """``np.gradient`` of the sampled ``q_d`` and ``qdot_d`` (second order, edges too)."""
    dq = np.gradient(traj.q, traj.dt, axis=0, edge_order=2)
    dv = np.gradient(traj.v, traj.dt, axis=0, edge_order=2)
    return dq, dv


def fk_errors(robot, task, traj, R0=None):
    """Largest position error (m) to the reference point, and rotation error (rad) to R0."""
    m, d, fid = robot.model, robot.data, robot.frame_id
    ep = er = 0.0
    for k in range(len(traj)):
        pin.framesForwardKinematics(m, d, traj.q[k])
        oMf = d.oMf[fid]
        ep = max(ep, float(np.linalg.norm(oMf.translation - task.point(k * traj.dt)[0])))
        if R0 is not None:
            er = max(er, float(np.linalg.norm(pin.log3(R0.T @ oMf.rotation))))
    return ep, er


# ---------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def paper():
    """The paper preset, built (20 s at 1 kHz: 20001 reference samples)."""
    return paper_scenario().build()


@pytest.fixture(scope="module")
def ur5_case():
    robot = load_robot("ur5")
    plane = Plane([0.45, 0.1, 0.2], [0.0, 0.0, 1.0])
    task = TaskReference(
        plane,
        CosinePath([0.45, 0.1, 0.2], [0.45, -0.1, 0.2], 4.0),
        ForceProfile(5.0, 2.0, 1.0),
        Spring(2000.0),
    )
    R0 = robot.frame_pose(robot.posture).rotation
    q0 = inverse_kinematics(robot, task.path.position(0.0), R0, robot.posture)
    traj = plan_joint_reference(robot, task, 2.0, RATE, q0)
    return robot, task, traj, q0


def _panda_task():
    plane = Plane([0.4, 0.15, 0.3], [0.0, 0.0, 1.0])
    return TaskReference(
        plane,
        CosinePath([0.4, 0.15, 0.3], [0.4, -0.15, 0.3], 4.0),
        ForceProfile(5.0, 2.0, 1.0),
        HuntCrossley(2.0e5, 0.3, 1.5),
    )


@pytest.fixture(scope="module")
def panda_case():
    robot = load_robot("panda")
    task = _panda_task()
    R0 = robot.frame_pose(robot.posture).rotation
    q0 = inverse_kinematics(robot, task.path.position(0.0), R0, robot.posture)
    traj = plan_joint_reference(robot, task, 2.0, RATE, q0)
    return robot, task, traj, q0


# ------------------------------------------------------ profiles and penetration


def test_cosine_path_values_and_derivatives():
    """The paper path z = 0.5 cos(pi t / 10) + 0.5; derivatives vs central differences."""
    path = CosinePath([1.2, 0.0, 1.0], [1.2, 0.0, 0.0], 20.0)
    for t in np.linspace(0.0, 20.0, 41):
        np.testing.assert_allclose(
            path.position(t), [1.2, 0.0, 0.5 * math.cos(math.pi * t / 10.0) + 0.5], atol=1e-15
        )
    np.testing.assert_allclose(path.position(10.0), path.end, atol=1e-15)
    np.testing.assert_allclose(path.position(20.0), path.start, atol=1e-15)
    # A general 3-D path: central differences, h = 1e-5 (truncation h^2 x''' / 6 ~ 1e-11).
    path = CosinePath([0.3, -0.2, 0.5], [0.1, 0.4, 0.2], 3.0)
    h = 1e-5
    for t in np.linspace(0.0, 3.0, 31):
        v_fd = (path.position(t + h) - path.position(t - h)) / (2 * h)
        a_fd = (path.velocity(t + h) - path.velocity(t - h)) / (2 * h)
        np.testing.assert_allclose(path.velocity(t), v_fd, atol=1e-9)
        np.testing.assert_allclose(path.acceleration(t), a_fd, atol=1e-9)


def test_force_profile_values_and_derivatives():
    """f_d = 0.3 + 0.2 sin(2 pi t) (paper, 1 Hz); rate and accel vs central differences."""
    fp = ForceProfile(0.3, 0.2, 1.0)
    assert fp.max == pytest.approx(0.5)
    h = 1e-5
    for t in np.linspace(0.0, 2.0, 41):
        assert fp.value(t) == pytest.approx(0.3 + 0.2 * math.sin(2 * math.pi * t), abs=1e-15)
        rate_fd = (fp.value(t + h) - fp.value(t - h)) / (2 * h)
        acc_fd = (fp.rate(t + h) - fp.rate(t - h)) / (2 * h)
        assert fp.rate(t) == pytest.approx(rate_fd, abs=1e-8)
        assert fp.accel(t) == pytest.approx(acc_fd, abs=1e-7)
    with pytest.raises(ConfigurationError, match="pull"):
        ForceProfile(0.1, 0.2, 1.0)  # would ask for a negative force


def test_spring_reference_penetration_is_fd_over_k():
    """delta_d = f_d / k, its derivatives f_d' / k and f_d'' / k; the point is path - n delta_d."""
    task = TaskReference(
        WALL, CosinePath([1.2, 0, 1], [1.2, 0, 0], 20.0), ForceProfile(0.3, 0.2, 1.0), Spring(KF)
    )
    fp = task.force
    for t in np.linspace(0.0, 20.0, 97):
        d, dd, ddd = task.penetration(t)
        assert d == pytest.approx(fp.value(t) / KF, rel=1e-14)
        assert dd == pytest.approx(fp.rate(t) / KF, rel=1e-12, abs=1e-16)
        assert ddd == pytest.approx(fp.accel(t) / KF, rel=1e-9, abs=1e-14)
        p, pd, pdd = task.point(t)
        np.testing.assert_allclose(p, task.path.position(t) + np.array([d, 0, 0]), atol=1e-15)
        np.testing.assert_allclose(pd, task.path.velocity(t) + np.array([dd, 0, 0]), atol=1e-15)
        np.testing.assert_allclose(
            pdd, task.path.acceleration(t) + np.array([ddd, 0, 0]), atol=1e-14
        )
        np.testing.assert_allclose(task.desired_force(t), [fp.value(t), 0, 0], atol=1e-15)
    assert task.penetration(0.0)[0] * 1e3 == pytest.approx(0.3 / KF * 1e3)  # 3.45 mm


def test_hunt_crossley_reference_penetration_is_the_static_inverse():
    """delta_d = (f_d / k)^(1/n) and its closed-form time derivatives (chain rule)."""
    k, n = 2.0e5, 1.5
    task = _panda_task()
    fp = task.force
    worst = 0.0
    for t in np.linspace(0.0, 2.0, 81):
        f, f1, f2 = fp.value(t), fp.rate(t), fp.accel(t)
        d_ref = (f / k) ** (1.0 / n)
        d1_ref = (1.0 / n) * (f / k) ** (1.0 / n - 1.0) * f1 / k
        d2_ref = (1.0 / n) * (1.0 / n - 1.0) * (f / k) ** (1.0 / n - 2.0) * (f1 / k) ** 2 + (
            1.0 / n
        ) * (f / k) ** (1.0 / n - 1.0) * f2 / k
        d, d1, d2 = task.penetration(t)
        assert d == pytest.approx(d_ref, rel=1e-13)
        assert task.belief.normal_force(d, 0.0) == pytest.approx(f, rel=1e-13)
        assert d1 == pytest.approx(d1_ref, rel=1e-10)
        # delta'' uses a central difference of the believed stiffness (relative step 1e-4)
        assert d2 == pytest.approx(d2_ref, rel=1e-6, abs=1e-12)
        worst = max(worst, abs(d2 - d2_ref) / max(abs(d2_ref), 1e-12))
    _report("hunt-crossley delta_d''", rel_err=worst)


# ------------------------------------------------------------- the paper's arm


def test_paper_reference_hits_the_reference_point(paper):
    robot, task, traj = paper["robot"], paper["task"], paper["trajectory"]
    assert len(traj) == 20001 and traj.dt == pytest.approx(1e-3)
    ep, _ = fk_errors(robot, task, traj)
    np.testing.assert_allclose(traj.p[0], [1.2 + 0.3 / KF, 0.0, 1.0], atol=1e-15)
    _report("planar-2link FK", pos_err_m=ep)
    assert ep < 1e-8


def test_paper_reference_is_the_closed_form_elbow_up_ik(paper):
    """q_d = closed-form IK (q2 > 0); qdot_d = J^-1 xdot; qddot_d = J^-1 (xddot - Jdot qdot)."""
    task, traj = paper["task"], paper["trajectory"]
    eq = ev = ea = 0.0
    for k in range(0, len(traj), 7):
        t = k * traj.dt
        p, pd, pdd = task.point(t)
        q = ik_2link(p[0], p[2])
        J = jac_2link(q)
        v = np.linalg.solve(J, pd[[0, 2]])
        a = np.linalg.solve(J, pdd[[0, 2]] - jdot_2link(q, v) @ v)
        assert traj.q[k, 1] > 0.0
        eq = max(eq, float(np.abs(traj.q[k] - q).max()))
        ev = max(ev, float(np.abs(traj.v[k] - v).max()))
        ea = max(ea, float(np.abs(traj.a[k] - a).max()))
    _report("planar-2link vs closed-form IK", q=eq, v=ev, a=ea)
    assert eq < 1e-9 and ev < 1e-9 and ea < 1e-9
    # The initial configuration of the preset is the closed form at the path start.
    np.testing.assert_allclose(paper["q0"], ik_2link(1.2, 1.0), atol=1e-10)


def test_paper_reference_derivatives_match_finite_differences(paper):
    traj = paper["trajectory"]
    dq, dv = fd_gradient(traj)
    ev, ea = float(np.abs(dq - traj.v).max()), float(np.abs(dv - traj.a).max())
    _report("planar-2link np.gradient", qdot=ev, qddot=ea)
    assert ev < TOL_V and ea < TOL_A


# ------------------------------------------------------------------- UR5 (6-D)


def test_ur5_reference_position_and_orientation(ur5_case):
    robot, task, traj, q0 = ur5_case
    R0 = robot.frame_pose(q0).rotation
    ep, er = fk_errors(robot, task, traj, R0)
    dq, dv = fd_gradient(traj)
    ev, ea = float(np.abs(dq - traj.v).max()), float(np.abs(dv - traj.a).max())
    _report("ur5", pos_err_m=ep, rot_err_rad=er, qdot_fd=ev, qddot_fd=ea)
    assert ep < 1e-8
    assert er < 1e-8
    assert ev < TOL_V and ea < TOL_A


# --------------------------------------------------------- Panda (redundant)


def test_panda_reference_position_orientation_and_null_space(panda_case):
    """7 joints, 6-D task: qdot_d = J^+ xdot + (I - J^+ J) k0 (q0 - q) with k0 = 1."""
    robot, task, traj, q0 = panda_case
    R0 = robot.frame_pose(q0).rotation
    ep, er = fk_errors(robot, task, traj, R0)
    et = en = 0.0
    for k in range(0, len(traj), 10):
        t = k * traj.dt
        J = pin.computeFrameJacobian(
            robot.model, robot.data, traj.q[k], robot.frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        xdot = np.concatenate([task.point(t)[1], np.zeros(3)])
        et = max(et, float(np.abs(J @ traj.v[k] - xdot).max()))  # task velocity exact
        Jp = np.linalg.pinv(J)
        N = np.eye(robot.nv) - Jp @ J
        en = max(en, float(np.abs(N @ traj.v[k] - N @ (q0 - traj.q[k])).max()))
    _report("panda", pos_err_m=ep, rot_err_rad=er, task_vel=et, null_space=en)
    assert ep < 1e-8 and er < 1e-8
    assert et < 1e-9 and en < 1e-9
    # The null-space pull is doing something: without it the velocity would be J^+ xdot.
    assert np.abs(traj.q[-1] - q0).max() > 1e-2


def test_panda_reference_derivatives_second_order(panda_case):
    """q_d is consistent with qdot_d to O(dt^2): the error falls ~4x when dt halves.

    (The null-space motion of a redundant arm is fixed only by how each
    sample's IK is seeded; a seed without the null-space acceleration made
    the sampled q_d drift from qdot_d at O(dt), 4e-6 rad/s at 1 kHz.)
    """
    robot, task, traj, q0 = panda_case
    dq, _ = fd_gradient(traj)
    e1 = float(np.abs(dq - traj.v).max())
    coarse = plan_joint_reference(robot, task, 1.0, RATE / 2, q0)
    dq2, _ = fd_gradient(coarse)
    e2 = float(np.abs(dq2 - coarse.v).max())
    # qddot_d: the task acceleration is reproduced, J qddot + Jdot qdot = xddot.
    ea = 0.0
    m, d, fid = robot.model, robot.data, robot.frame_id
    for k in range(1, len(traj) - 1, 10):
        t = k * traj.dt
        pin.forwardKinematics(m, d, traj.q[k], traj.v[k], traj.a[k])
        acc = pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
        ea = max(ea, float(np.abs(acc.linear - task.point(t)[2]).max()))
        ea = max(ea, float(np.abs(acc.angular).max()))
    _report("panda np.gradient", qdot_1kHz=e1, qdot_500Hz=e2, ratio=e2 / e1, task_acc=ea)
    assert e1 < TOL_V
    assert e2 / e1 > 3.0  # second order (4 in theory)
    assert ea < 1e-5  # qddot_d is itself a central difference of qdot_d: O(dt^2)


# -------------------------------------------------------------------- failures


def test_unreachable_path_raises_with_time():
    """A floor path from 1 m to 5 m away: the arm (reach 2 m) loses it when |p| > 2."""
    robot = load_robot("planar-2link")
    floor = Plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    task = TaskReference(
        floor, CosinePath([1.0, 0, 0], [5.0, 0, 0], 20.0), ForceProfile(0.3), Spring(KF)
    )
    q0 = ik_2link(1.0, -0.3 / KF)
    # Time when the reference point (x(t), 0, -delta_d) reaches the 2 m boundary.
    lo, hi = 0.0, 10.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if np.linalg.norm(task.point(mid)[0]) < 2.0:
            lo = mid
        else:
            hi = mid
    t_star = lo
    dt = 0.01
    with pytest.raises(UnreachablePath) as info:
        plan_joint_reference(robot, task, 10.0, 1.0 / dt, q0)
    msg = str(info.value)
    m = re.search(r"t = ([0-9.]+) s", msg)
    assert m, msg
    t_fail = float(m.group(1))
    _report("unreachable", t_star=t_star, t_reported=t_fail)
    # The first sample past the boundary (or a few samples before it, where the
    # stretched arm is singular and Newton cannot reach 1e-8 m).
    assert t_star - 5 * dt <= t_fail <= t_star + dt + 1e-9, msg
    assert "unreachable" in msg


def test_path_leaving_joint_limits_names_the_joint(tmp_path: Path):
    """The paper path with joint2 limited to 1.6 rad: fails when q2(t) > 1.6, naming joint2."""
    text = (bundled_urdf_dir() / "planar_2link.urdf").read_text()
    parts = text.split('<limit lower="-3.14159" upper="3.14159"')
    assert len(parts) == 3
    text = parts[0] + '<limit lower="-3.14159" upper="3.14159"' + parts[1]
    text += '<limit lower="-3.14159" upper="1.6"' + parts[2]
    urdf = tmp_path / "limited.urdf"
    urdf.write_text(text)
    robot = load_robot(urdf, "tip")
    assert robot.upper[1] == pytest.approx(1.6)
    task = TaskReference(
        WALL, CosinePath([1.2, 0, 1], [1.2, 0, 0], 20.0), ForceProfile(0.3, 0.2, 1.0), Spring(KF)
    )
    dt = 0.01
    qs = np.array([ik_2link(*task.point(k * dt)[0][[0, 2]]) for k in range(1001)])
    k_first = int(np.argmax(qs[:, 1] > 1.6 + 1e-9))
    assert k_first > 0
    with pytest.raises(UnreachablePath) as info:
        plan_joint_reference(robot, task, 10.0, 1.0 / dt, qs[0])
    msg = str(info.value)
    _report("joint limit", t_expected=k_first * dt)
    assert "'joint2'" in msg, msg
    assert f"t = {k_first * dt:.3f} s" in msg, msg
    # The same path is fine with the bundled limits.
    plan_joint_reference(load_robot("planar-2link"), task, 10.0, 1.0 / dt, qs[0])


@pytest.mark.parametrize("belief", ["spring", "hunt-crossley", "custom"])
def test_points_and_forces_in_one_pass_equal_sample_by_sample(belief):
    """The logged reference (``points``/``desired_forces``, one array pass) equals
    ``point(t)[0]``/``desired_force(t)`` at every sample, for laws that invert in one
    pass and for one that inverts by bisection (a user law)."""
    from ttcaf_pin.contact import ContactModel, HuntCrossley, Plane, Spring
    from ttcaf_pin.reference import CosinePath, ForceProfile, TaskReference

    class Cubic(ContactModel):  # no closed-form inverse: bisection per force
        name = "cubic-test"

        def normal_force(self, delta, delta_dot):
            return 2e6 * delta**3 if delta > 0 else 0.0

        def stiffness(self, delta):
            return 6e6 * delta * delta

        def damping(self, delta):
            return 0.0

        def _law_params(self):
            return {}

    law = {
        "spring": Spring(stiffness=2e3),
        "hunt-crossley": HuntCrossley(stiffness=5e4, damping=0.2, exponent=1.5),
    }.get(belief) or Cubic()
    plane = Plane(point=[0.4, 0.0, 0.0], normal=[-0.6, 0.0, 0.8])
    task = TaskReference(
        plane=plane,
        path=CosinePath(start=[0.4, 0.1, 0.0], end=[0.4, -0.1, 0.0], period=4.0),
        force=ForceProfile(offset=3.0, amplitude=2.0, frequency=0.7),
        belief=law,
    )
    ts = np.linspace(0.0, 5.0, 501)
    want_p = np.array([task.point(t)[0] for t in ts])
    want_f = np.array([task.desired_force(t) for t in ts])
    np.testing.assert_allclose(task.points(ts), want_p, rtol=0, atol=1e-14)
    np.testing.assert_allclose(task.desired_forces(ts), want_f, rtol=0, atol=1e-13)
    assert np.ptp(want_p @ plane.normal) > 1e-5  # the penetration does vary along the run
