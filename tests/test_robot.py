"""Issue 2 (foundation): loading arms, the per-state terms, contact forces, bad input.

The bundled paper arm is checked against the closed form of SPEC section 2;
the example-robot-data arms against finite differences and against Pinocchio's
own ``fext`` path. Run with ``-s`` to see the measured deviations.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ttcaf_pin.exceptions import (
    ConfigurationError,
    FrameNotFound,
    RobotNotFound,
    TTCAFError,
    URDFError,
)
from ttcaf_pin.robot import Robot, RobotTerms, available_robots, inspect_urdf, load_robot

BUNDLED_URDF = Path(__file__).resolve().parent.parent / "urdf" / "planar_2link.urdf"
MESH_EXT = (".dae", ".stl", ".obj", ".ply")

# ------------------------------------------------------------------ fixtures


@pytest.fixture(scope="module")
def planar() -> Robot:
    return load_robot("planar-2link")


@pytest.fixture(scope="module")
def ur5() -> Robot:
    return load_robot("ur5")


@pytest.fixture(scope="module")
def panda() -> Robot:
    return load_robot("panda")


@pytest.fixture(scope="module")
def kinova() -> Robot:
    return load_robot("kinova")


@pytest.fixture(scope="module")
def arms(ur5, panda, kinova) -> dict[str, Robot]:
    return {"ur5": ur5, "panda": panda, "kinova": kinova}


def random_angles(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    """One angle per dof, inside the joint limits (and inside [-pi, pi])."""
    lo = np.maximum(robot.lower, -np.pi)
    hi = np.minimum(robot.upper, np.pi)
    return rng.uniform(lo, hi)


def random_state(robot: Robot, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    return robot.q_from_angles(random_angles(robot, rng)), rng.normal(0.0, 1.5, robot.nv)


# ------------------------------------------------- closed form (SPEC section 2)

L1 = L2 = 1.0
M1 = M2 = 1.0
G = 9.8


def closed_form(q, v, g=G):
    """The paper's arm in paper coordinates (x horizontal, y up)."""
    q1, q2 = q
    d1, d2 = v
    s1, c1, s2, c2 = np.sin(q1), np.cos(q1), np.sin(q2), np.cos(q2)
    s12, c12 = np.sin(q1 + q2), np.cos(q1 + q2)
    M = np.array(
        [
            [
                (M1 + M2) * L1**2 + M2 * L2**2 + 2 * M2 * L1 * L2 * c2,
                M2 * L2**2 + M2 * L1 * L2 * c2,
            ],
            [M2 * L2**2 + M2 * L1 * L2 * c2, M2 * L2**2],
        ]
    )
    h = np.array(
        [
            -M2 * L1 * L2 * s2 * (2 * d1 * d2 + d2**2)
            + (M1 + M2) * g * L1 * c1
            + M2 * g * L2 * c12,
            M2 * L1 * L2 * s2 * d1**2 + M2 * g * L2 * c12,
        ]
    )
    J = np.array([[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]])
    p = np.array([L1 * c1 + L2 * c12, L1 * s1 + L2 * s12])
    # d/dt (J v) at constant v: differentiate p twice with zero joint acceleration.
    w12 = d1 + d2
    Jdot_v = np.array([-L1 * c1 * d1**2 - L2 * c12 * w12**2, -L1 * s1 * d1**2 - L2 * s12 * w12**2])
    # dM/dt = dM/dq2 * q2dot.
    Mdot = np.array(
        [
            [-2 * M2 * L1 * L2 * s2 * d2, -M2 * L1 * L2 * s2 * d2],
            [-M2 * L1 * L2 * s2 * d2, 0.0],
        ]
    )
    return M, h, J, p, Jdot_v, Mdot


def to_world_vec(x):
    """Paper (x, y) -> world (x, 0, z)."""
    return np.array([x[0], 0.0, x[1]])


def to_world_rows(A):
    """Paper rows (x, y) of a 2 x n matrix -> world rows (x, y=0, z)."""
    return np.vstack([A[0], np.zeros(A.shape[1]), A[1]])


def test_planar_matches_closed_form(planar, record_property):
    rng = np.random.default_rng(2)
    dev = dict.fromkeys(["M", "h", "J", "p", "Jdot_v", "Mdot", "R", "pdot"], 0.0)
    n_states = 300
    for k in range(n_states):
        q = rng.uniform(-np.pi, np.pi, 2)
        # Include zero-velocity states and fast ones (Coriolis terms ~ v^2).
        v = np.zeros(2) if k < 5 else rng.uniform(-5.0, 5.0, 2)
        M, h, J, p, Jdot_v, Mdot = closed_form(q, v)
        t = planar.compute(q, v, jdot_v=True)
        a = q.sum()
        R = np.array([[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]])
        for key, ours, ref in [
            ("M", t.M, M),
            ("h", t.h, h),
            ("J", t.J, to_world_rows(J)),
            ("p", t.p, to_world_vec(p)),
            ("Jdot_v", t.Jdot_v, to_world_vec(Jdot_v)),
            ("Mdot", t.Mdot, Mdot),
            ("R", t.R, R),
            ("pdot", t.pdot, to_world_vec(J @ v)),
        ]:
            dev[key] = max(dev[key], float(np.max(np.abs(ours - ref))))
    summary = ", ".join(f"{k} {v:.2e}" for k, v in dev.items())
    print(f"\nplanar-2link vs SPEC 2 closed form, {n_states} states, max |dev|: {summary}")
    for key, value in dev.items():
        record_property(f"closed_form_max_dev_{key}", value)
    assert max(dev.values()) <= 1e-10, dev


def test_planar_defaults(planar):
    assert planar.nq == planar.nv == 2
    assert planar.frame == "tip"
    assert planar.joint_names == ["joint1", "joint2"]
    np.testing.assert_array_equal(planar.gravity, [0.0, 0.0, -9.8])
    np.testing.assert_allclose(planar.lower, [-3.14159, -3.14159])
    np.testing.assert_allclose(planar.effort_limit, [500.0, 500.0])
    assert planar.locked_joints == []
    # Positive q1 lifts the arm (world +z).
    assert planar.frame_position(np.array([0.3, 0.0]))[2] > 0.0
    assert "planar-2link" in available_robots() and "ur5" in available_robots()


def test_gravity_override():
    rng = np.random.default_rng(3)
    r = load_robot("planar-2link", gravity=(0.0, 0.0, -9.81))
    np.testing.assert_array_equal(r.gravity, [0.0, 0.0, -9.81])
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 2)
        _, h, *_ = closed_form(q, np.zeros(2), g=9.81)
        np.testing.assert_allclose(r.gravity_torque(q), h, rtol=0, atol=1e-12)
    zero_g = load_robot("planar-2link", gravity=[0, 0, 0])
    np.testing.assert_allclose(zero_g.gravity_torque(np.array([0.4, 0.2])), 0.0, atol=1e-15)
    with pytest.raises(ConfigurationError):
        load_robot("planar-2link", gravity=(0.0, -9.8))


def test_erd_default_gravity(ur5):
    np.testing.assert_array_equal(ur5.gravity, [0.0, 0.0, -9.81])


# --------------------------------------------------- Mdot and Jdot_v vs FD

EPS = 1e-6


def _fd_Mdot(robot: Robot, q, v):
    Mp = pin.crba(robot.model, robot.data, robot.integrate(q, EPS * v)).copy()
    Mm = pin.crba(robot.model, robot.data, robot.integrate(q, -EPS * v)).copy()
    # crba fills the upper triangle only.
    Mp = np.triu(Mp) + np.triu(Mp, 1).T
    Mm = np.triu(Mm) + np.triu(Mm, 1).T
    return (Mp - Mm) / (2 * EPS)


def _fd_Jdot_v(robot: Robot, q, v):
    Jp = robot.frame_jacobian(robot.integrate(q, EPS * v)).copy()
    Jm = robot.frame_jacobian(robot.integrate(q, -EPS * v)).copy()
    return (Jp - Jm) @ v / (2 * EPS)


@pytest.mark.parametrize("name", ["planar", "panda", "kinova"])
def test_Mdot_is_dM_dt(name, request):
    robot = request.getfixturevalue(name)
    rng = np.random.default_rng(4)
    worst = 0.0
    for _ in range(20):
        q, v = random_state(robot, rng)
        Mdot = robot.compute(q, v).Mdot.copy()
        fd = _fd_Mdot(robot, q, v)
        np.testing.assert_allclose(Mdot, Mdot.T, atol=1e-12)
        worst = max(worst, float(np.max(np.abs(Mdot - fd))))
        assert np.max(np.abs(fd)) > 1e-3  # not a vacuous comparison
    print(f"\n{name}: max |Mdot - FD dM/dt| = {worst:.2e}")
    assert worst <= 1e-7


@pytest.mark.parametrize("name", ["ur5", "panda", "kinova"])
def test_Jdot_v_is_d_dt_of_J_v(name, arms):
    robot = arms[name]
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(20):
        q, v = random_state(robot, rng)
        Jdot_v = robot.compute(q, v, jdot_v=True).Jdot_v.copy()
        fd = _fd_Jdot_v(robot, q, v)
        worst = max(worst, float(np.max(np.abs(Jdot_v - fd))))
        assert np.linalg.norm(fd) > 1e-2
    print(f"\n{name}: max |Jdot_v - FD d(J v)/dt| = {worst:.2e}")
    assert worst <= 1e-7


@pytest.mark.parametrize("name", ["ur5", "panda", "kinova"])
def test_compute_consistent_with_other_calls(name, arms):
    """compute's J, p, R, pdot, M, h agree with the single-purpose helpers."""
    robot = arms[name]
    rng = np.random.default_rng(6)
    for _ in range(5):
        q, v = random_state(robot, rng)
        t = robot.compute(q, v)
        assert isinstance(t, RobotTerms) and t is robot.terms
        J6 = pin.computeFrameJacobian(
            robot.model, robot.data, q, robot.frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        np.testing.assert_allclose(t.J6, J6, atol=1e-12)
        np.testing.assert_allclose(t.J, J6[:3], atol=1e-12)
        pose = robot.frame_pose(q)
        np.testing.assert_allclose(t.p, pose.translation, atol=1e-12)
        np.testing.assert_allclose(t.R, pose.rotation, atol=1e-12)
        p, pdot, J = robot.contact_kinematics(q, v)
        np.testing.assert_allclose(p, t.p, atol=1e-12)
        np.testing.assert_allclose(pdot, t.pdot, atol=1e-12)
        np.testing.assert_allclose(J, t.J, atol=1e-12)
        # pdot is the time derivative of p.
        fd = (
            robot.frame_position(robot.integrate(q, EPS * v))
            - robot.frame_position(robot.integrate(q, -EPS * v))
        ) / (2 * EPS)
        np.testing.assert_allclose(t.pdot, fd, atol=1e-8)
        M = pin.crba(robot.model, robot.data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(t.M, M, atol=1e-12)
        np.testing.assert_allclose(
            t.h, pin.rnea(robot.model, robot.data, q, v, np.zeros(robot.nv)), atol=1e-10
        )
        np.testing.assert_allclose(
            robot.gravity_torque(q),
            pin.computeGeneralizedGravity(robot.model, robot.data, q),
            atol=1e-12,
        )


# ------------------------------------------------ contact force through fext


def contact_fext(robot: Robot, q, f) -> list[pin.Force]:
    """Reaction -f (world axes) at the contact point as joint-local spatial forces."""
    pin.framesForwardKinematics(robot.model, robot.data, q)
    frame = robot.model.frames[robot.frame_id]
    R = robot.data.oMf[robot.frame_id].rotation
    f_in_frame = pin.Force(R.T @ (-f), np.zeros(3))  # at the frame origin, frame axes
    fext = [pin.Force.Zero() for _ in range(robot.model.njoints)]
    fext[frame.parentJoint] = frame.placement.act(f_in_frame)
    return fext


@pytest.mark.parametrize("name", ["ur5", "panda", "kinova"])
def test_contact_force_via_fext_matches_JT_f(name, arms):
    robot = arms[name]
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(7)
    for _ in range(10):
        q, v = random_state(robot, rng)
        tau = rng.normal(0.0, 5.0, robot.nv)
        a = rng.normal(0.0, 1.0, robot.nv)
        f = rng.normal(0.0, 30.0, 3)
        J = robot.frame_jacobian(q).copy()
        fext = contact_fext(robot, q, f)
        a_fext = pin.aba(model, data, q, v, tau, fext).copy()
        a_jt = pin.aba(model, data, q, v, tau - J.T @ f).copy()
        np.testing.assert_allclose(a_fext, a_jt, rtol=0, atol=1e-9)
        np.testing.assert_allclose(robot.forward_dynamics(q, v, tau, f), a_jt, rtol=0, atol=1e-9)
        np.testing.assert_allclose(
            robot.forward_dynamics(q, v, tau, f, J=J), a_jt, rtol=0, atol=1e-9
        )
        # The force must matter (the comparison is not between two no-force runs).
        assert np.max(np.abs(a_jt - pin.aba(model, data, q, v, tau))) > 1e-3
        tau_fext = pin.rnea(model, data, q, v, a, fext).copy()
        tau_free = pin.rnea(model, data, q, v, a).copy()
        np.testing.assert_allclose(tau_fext, tau_free + J.T @ f, rtol=0, atol=1e-9)


def test_forward_dynamics_without_force(planar):
    q, v, tau = np.array([0.3, 1.1]), np.array([0.5, -0.7]), np.array([4.0, -1.0])
    M, h, *_ = closed_form(q, v)
    np.testing.assert_allclose(
        planar.forward_dynamics(q, v, tau), np.linalg.solve(M, tau - h), atol=1e-10
    )


# ---------------------------------------------------------------- loading


def test_panda_fingers_locked(panda):
    assert panda.nq == panda.nv == 7
    assert sorted(panda.locked_joints) == ["panda_finger_joint1", "panda_finger_joint2"]
    assert all("finger" not in n for n in panda.joint_names)
    assert panda.frame == "panda_hand_tcp"
    assert panda.posture.shape == (7,)


def test_panda_locked_joints_empty_keeps_all():
    full = load_robot("panda", locked_joints=[])
    assert full.nq == full.nv == 9
    assert full.locked_joints == []
    assert "panda_finger_joint1" in full.joint_names


def test_ur5_by_name(ur5):
    assert ur5.nq == ur5.nv == 6
    assert ur5.frame == "tool0"
    assert ur5.locked_joints == []


def test_kinova_continuous_joints(kinova):
    assert (kinova.nq, kinova.nv) == (9, 6)
    rng = np.random.default_rng(8)
    n_cont = int(np.sum(np.isinf(kinova.lower)))
    assert n_cont == 3 and np.all(np.isinf(kinova.upper[np.isinf(kinova.lower)]))
    for _ in range(20):
        angles = random_angles(kinova, rng)
        q = kinova.q_from_angles(angles)
        assert q.shape == (9,)
        np.testing.assert_allclose(kinova.angles_from_q(q), angles, atol=1e-12)
        # A Pinocchio random configuration survives the round trip the other way.
        q_pin = pin.randomConfiguration(kinova.model)
        np.testing.assert_allclose(
            kinova.q_from_angles(kinova.angles_from_q(q_pin)), q_pin, atol=1e-12
        )
        # Adding to angles is pin.integrate; subtracting is pin.difference.
        dv = rng.uniform(-0.5, 0.5, 6)
        q1 = kinova.integrate(q, dv)
        np.testing.assert_allclose(q1, pin.integrate(kinova.model, q, dv), atol=1e-12)
        np.testing.assert_allclose(q1, kinova.q_from_angles(angles + dv), atol=1e-12)
        np.testing.assert_allclose(kinova.difference(q, q1), dv, atol=1e-12)
        # Same kinematics from the angles as from Pinocchio's q.
        np.testing.assert_allclose(
            kinova.frame_position(kinova.q_from_angles(kinova.angles_from_q(q_pin))),
            kinova.frame_position(q_pin),
            atol=1e-12,
        )


def test_q_from_angles_wrong_size(ur5, kinova, planar):
    with pytest.raises(ConfigurationError, match="expected 6 joint values"):
        ur5.q_from_angles(np.zeros(5))
    with pytest.raises(ConfigurationError, match="expected 6 joint values"):
        kinova.q_from_angles(np.zeros(9))  # nq values instead of nv
    with pytest.raises(ConfigurationError, match="got 3"):
        planar.q_from_angles([0.0, 0.1, 0.2])


@pytest.mark.parametrize("name", ["ur5", "panda", "kinova"])
def test_load_by_path_equals_by_name(name, arms):
    by_name = arms[name]
    assert by_name.urdf_path is not None and Path(by_name.urdf_path).is_file()
    assert by_name.package_dirs and all(os.path.isdir(d) for d in by_name.package_dirs)
    by_path = load_robot(by_name.urdf_path, by_name.frame, package_dirs=by_name.package_dirs)
    assert (by_path.nq, by_path.nv) == (by_name.nq, by_name.nv)
    assert by_path.joint_names == by_name.joint_names
    assert by_path.locked_joints == by_name.locked_joints
    rng = np.random.default_rng(9)
    for _ in range(3):
        q, v = random_state(by_name, rng)
        t_name = by_name.compute(q, v)
        M_name, J_name, h_name = t_name.M.copy(), t_name.J.copy(), t_name.h.copy()
        t_path = by_path.compute(q, v)
        np.testing.assert_allclose(t_path.M, M_name, rtol=0, atol=1e-12)
        np.testing.assert_allclose(t_path.J, J_name, rtol=0, atol=1e-12)
        np.testing.assert_allclose(t_path.h, h_name, rtol=0, atol=1e-10)
    for robot in (by_name, by_path):
        vis = robot.visual_model
        assert vis is not None and vis.ngeoms > 0
        meshes = [g.meshPath for g in vis.geometryObjects if g.meshPath.lower().endswith(MESH_EXT)]
        assert meshes, "no mesh geometry in the visual model"
        missing = [m for m in meshes if not os.path.isfile(m)]
        assert not missing, missing


def test_bundled_by_path_equals_by_name(planar):
    by_path = load_robot(BUNDLED_URDF, "tip", gravity=(0, 0, -9.8))
    assert by_path.visual_model is not None and by_path.visual_model.ngeoms == 5
    q, v = np.array([0.2, -0.9]), np.array([1.0, 2.0])
    t = planar.compute(q, v)
    M, h = t.M.copy(), t.h.copy()
    t2 = by_path.compute(q, v)
    np.testing.assert_allclose(t2.M, M, atol=1e-14)
    np.testing.assert_allclose(t2.h, h, atol=1e-14)
    # A URDF path without a frame: the last frame of the model (here the tip).
    assert load_robot(str(BUNDLED_URDF)).frame == "tip"


# -------------------------------------------------------------- bad input


def test_unknown_robot_lists_valid_names():
    with pytest.raises(RobotNotFound) as err:
        load_robot("no-such-robot")
    msg = str(err.value)
    assert "no-such-robot" in msg
    for name in ("planar-2link", "ur5", "panda", "kinova"):
        assert name in msg
    assert isinstance(err.value, TTCAFError) and isinstance(err.value, KeyError)
    assert "ur5" in err.value.valid


def test_missing_urdf_file(tmp_path):
    path = tmp_path / "nowhere" / "arm.urdf"
    with pytest.raises(URDFError, match="not found") as err:
        load_robot(path)
    assert str(path) in str(err.value)
    with pytest.raises(URDFError) as err:
        inspect_urdf(path)
    assert str(path) in str(err.value)


def _write_broken_xml(tmp_path: Path) -> Path:
    text = BUNDLED_URDF.read_text()
    path = tmp_path / "broken_xml.urdf"
    path.write_text(text[: len(text) // 2])  # cut mid-element: not well-formed XML
    return path


def _write_missing_link(tmp_path: Path) -> Path:
    text = BUNDLED_URDF.read_text()
    bad = text.replace('<parent link="link1"/>', '<parent link="ghost_link"/>')
    assert bad != text
    path = tmp_path / "missing_link.urdf"
    path.write_text(bad)
    return path


@pytest.mark.parametrize("writer", [_write_broken_xml, _write_missing_link])
def test_malformed_urdf(writer, tmp_path):
    path = writer(tmp_path)
    with pytest.raises(URDFError) as err:
        load_robot(path)
    assert str(path) in str(err.value)
    assert "Traceback" not in str(err.value)


def test_malformed_xml_inspect(tmp_path):
    path = _write_broken_xml(tmp_path)
    with pytest.raises(URDFError) as err:
        inspect_urdf(path)
    assert str(path) in str(err.value)


def test_unknown_frame_lists_valid_frames(ur5):
    with pytest.raises(FrameNotFound) as err:
        load_robot("ur5", "no_such_frame")
    msg = str(err.value)
    assert "no_such_frame" in msg and "tool0" in msg and "wrist_3_link" in msg
    assert "tool0" in err.value.valid
    with pytest.raises(FrameNotFound, match="tip"):
        load_robot("planar-2link", "tool0")


def test_unknown_locked_joint():
    with pytest.raises(TTCAFError, match="panda_finger_joint1"):
        load_robot("panda", locked_joints=["no_such_joint"])


# ------------------------------------------------------------ inspect_urdf


def test_inspect_bundled_urdf():
    info = inspect_urdf(BUNDLED_URDF)
    assert info["name"] == "planar_2link"
    assert info["links"] == ["base_link", "link1", "link2", "tip"]
    joints = {j["name"]: j for j in info["joints"]}
    assert list(joints) == ["joint1", "joint2", "tip_joint"]
    for name, parent, child in [("joint1", "base_link", "link1"), ("joint2", "link1", "link2")]:
        j = joints[name]
        assert j["type"] == "revolute"
        assert (j["parent"], j["child"]) == (parent, child)
        assert j["lower"] == pytest.approx(-3.14159, abs=1e-12)
        assert j["upper"] == pytest.approx(3.14159, abs=1e-12)
        assert j["effort"] == pytest.approx(500.0)
        assert j["velocity"] == pytest.approx(10.0)
    tip = joints["tip_joint"]
    assert tip["type"] == "fixed" and tip["lower"] is None and tip["child"] == "tip"


def test_stderr_capture_gives_back_what_others_wrote(capfd):
    """The URDF parse captures fd 2 (process-wide): a successful block writes back what
    landed there meanwhile, so another thread's output is delayed, not lost."""
    from ttcaf_pin.robot import _stderr_fd_captured

    with _stderr_fd_captured() as cap:
        os.write(2, b"from another thread\n")
    assert cap["text"] == "from another thread\n"
    assert "from another thread" in capfd.readouterr().err
    with pytest.raises(RuntimeError), _stderr_fd_captured() as cap:
        os.write(2, b"Error: parse failed\n")
        raise RuntimeError("parse")
    assert cap["text"] == "Error: parse failed\n"
    assert "parse failed" not in capfd.readouterr().err  # reported as one error line instead


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copied_robot_computes_what_the_original_does(how):
    """A copy's terms are views into its own data (they were left on the original's
    copy of the buffers: h of a copied 2-link was off by 0.09)."""
    import copy
    import pickle

    robot = load_robot("planar-2link")
    other = copy.deepcopy(robot) if how == "deepcopy" else pickle.loads(pickle.dumps(robot))
    rng = np.random.default_rng(3)
    for _ in range(3):
        q, v = rng.uniform(-1, 1, robot.nq), rng.uniform(-1, 1, robot.nv)
        a, b = robot.compute(q, v), other.compute(q, v)
        for name in ("M", "h", "Mdot", "J", "p", "pdot"):
            np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=1e-12)
