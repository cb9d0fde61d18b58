"""Plant error (link mass scale, payload, joint friction) against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from tests.two_link import G, J_cf
from ttcaf_pin import load_robot
from ttcaf_pin.contact import Plane, make_contact_model
from ttcaf_pin.exceptions import ConfigurationError
from ttcaf_pin.plant_model import JointFriction, Payload, PlantError, perturbed_model
from ttcaf_pin.simulation import Plant


@pytest.fixture(scope="module")
def arm():
    return load_robot("planar-2link")


def _M_h(q, v, m1, m2):
    """SPEC section 2's closed form with the link masses m1, m2 (l1 = l2 = 1)."""
    q1, q2 = q
    d1, d2 = v
    c2, s2 = math.cos(q2), math.sin(q2)
    c1, c12 = math.cos(q1), math.cos(q1 + q2)
    M = np.array(
        [[m1 + m2 + m2 + 2 * m2 * c2, m2 + m2 * c2], [m2 + m2 * c2, m2]],
    )
    h = np.array(
        [
            -m2 * s2 * (2 * d1 * d2 + d2 * d2) + (m1 + m2) * G * c1 + m2 * G * c12,
            m2 * s2 * d1 * d1 + m2 * G * c12,
        ]
    )
    return M, h


def test_link_mass_scale_matches_closed_form(arm):
    model = perturbed_model(
        arm.model, arm.frame_id, link_mass_scale={"link1": 1.03, "link2": 0.98},
        urdf_path=arm.urdf_path,
    )  # fmt: skip
    data = model.createData()
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, v = rng.uniform(-2, 2, 2), rng.uniform(-2, 2, 2)
        M_ref, h_ref = _M_h(q, v, 1.03, 0.98)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(M, M_ref, atol=1e-12)
        np.testing.assert_allclose(pin.nonLinearEffects(model, data, q, v), h_ref, atol=1e-12)
    # the robot's own model is untouched
    assert arm.model.inertias[1].mass == pytest.approx(1.0, abs=0)


def test_unknown_link_lists_valid_ones(arm):
    with pytest.raises(ConfigurationError, match=r"'link3'.*valid: link1, link2"):
        PlantError(link_mass_scale={"link3": 1.1}).model(arm)


def test_payload_at_tip_is_a_point_mass(arm):
    m = 0.5
    model = perturbed_model(arm.model, arm.frame_id, payload=Payload(m))
    data = model.createData()
    g0 = np.array([0.0, 0.0, -G])
    for q in ([0.3, 1.1], [-0.7, 2.0], [1.4, -0.5]):
        q = np.array(q)
        dg = pin.computeGeneralizedGravity(model, data, q) - arm.gravity_torque(q)
        # the weight m g pulls on the tip: gravity torque J^T (-m g0)
        np.testing.assert_allclose(dg, -J_cf(q).T @ (m * g0), atol=1e-12)


def test_payload_with_offset_com(arm):
    m, c = 0.5, np.array([0.1, 0.0, 0.05])
    model = perturbed_model(arm.model, arm.frame_id, payload=Payload(m, c))
    data = model.createData()
    q = np.array([0.4, 0.9])
    dg = pin.computeGeneralizedGravity(model, data, q) - arm.gravity_torque(q)
    # point of the com: tip + R c; 2-link tip frame rotates by q1 + q2 about -y
    a = q[0] + q[1]
    Ry = np.array([[math.cos(a), 0, -math.sin(a)], [0, 1, 0], [math.sin(a), 0, math.cos(a)]])

    # d(p_com)/dq by central differences of the closed-form point
    def p_com(qq):
        aa = qq[0] + qq[1]
        R = np.array([[math.cos(aa), 0, -math.sin(aa)], [0, 1, 0], [math.sin(aa), 0, math.cos(aa)]])
        tip = np.array([math.cos(qq[0]) + math.cos(aa), 0.0, math.sin(qq[0]) + math.sin(aa)])
        return tip + R @ c

    np.testing.assert_allclose(arm.frame_pose(q).rotation, Ry, atol=1e-12)
    eps = 1e-6
    Jc = np.column_stack([(p_com(q + eps * e) - p_com(q - eps * e)) / (2 * eps) for e in np.eye(2)])
    np.testing.assert_allclose(dg, Jc.T @ (m * G * np.array([0, 0, 1.0])), atol=1e-8)


def test_friction_torque_closed_form():
    fr = JointFriction(coulomb=[0.5, 0.2], viscous=0.05, nv=2, v_eps=0.01)
    v = np.array([0.003, -0.4])
    expect = np.array([0.5 * math.tanh(0.3) + 0.05 * 0.003, 0.2 * math.tanh(-40.0) - 0.02])
    np.testing.assert_allclose(fr.torque(v), expect, rtol=1e-14)
    np.testing.assert_allclose(fr.slope(), [50.05, 20.05])
    with pytest.raises(ConfigurationError, match="coulomb needs 1 or 2"):
        JointFriction(coulomb=[1, 2, 3], nv=2)
    with pytest.raises(ConfigurationError, match=">= 0"):
        JointFriction(viscous=-1.0, nv=2)


def test_plant_subtracts_friction(arm):
    plane = Plane([5.0, 0.0, 0.0], [-1.0, 0.0, 0.0])  # out of reach: free space
    fr = JointFriction(coulomb=0.3, viscous=0.05, nv=2)
    model = PlantError(link_mass_scale={"link1": 1.03}).model(arm)
    plant = Plant(arm, plane, make_contact_model("spring", stiffness=86.9), model, fr)
    q, v, tau = np.array([0.2, 1.0]), np.array([0.5, -0.02]), np.array([3.0, 1.0])
    a = plant.acceleration(q, v, tau)
    M, h = _M_h(q, v, 1.03, 1.0)
    np.testing.assert_allclose(a, np.linalg.solve(M, tau - h - fr.torque(v)), atol=1e-12)
    assert plant.friction_rate(q) > 0


def test_plant_step_refuses_an_unknown_integrator(arm):
    plant = Plant(
        arm, Plane([5.0, 0, 0], [-1.0, 0, 0]), make_contact_model("spring", stiffness=1.0)
    )
    with pytest.raises(ConfigurationError, match="unknown integrator 'RK4'"):
        plant.step(np.zeros(2), np.zeros(2), np.zeros(2), 1e-3, "RK4")
