"""Online model-error correction: the part of the residual no contact force explains."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ttcaf_pin import load_robot
from ttcaf_pin.contact import Plane
from ttcaf_pin.estimation import make_estimator
from ttcaf_pin.plant_model import PlantError


@pytest.mark.slow
def test_mass_error_is_not_read_as_contact_force():
    """Quasi-static sweep along a wall with a random pressing force: the plain observer
    reads the link-mass error as force, the corrected one recovers the true force."""
    arm = load_robot("planar-2link")
    plant = PlantError(link_mass_scale={"link1": 1.03, "link2": 0.98}).model(arm)
    pdata = plant.createData()
    n = np.array([-1.0, 0.0, 0.0])
    plane = Plane([1.2, 0.0, 0.0], n)
    dt = 1e-3
    plain = make_estimator("momentum")
    corr = make_estimator("momentum-corrected", friction=False, payload=False, memory=5.0)
    q0 = np.array([0.2, 1.5])
    v = np.zeros(2)
    for e in (plain, corr):
        e.reset(arm, plane, dt, q0, v)
    rng = np.random.default_rng(1)
    f_n = 0.3
    err_plain, err_corr = [], []
    tau = np.zeros(2)
    for k in range(6000):
        t = k * dt
        q = q0 + np.array([0.4, -0.6]) * np.sin(2 * np.pi * t / 6.0)  # slow sweep, v ~ 0
        if k % 200 == 0:
            f_n = rng.uniform(0.1, 0.5)
        terms = arm.compute(q, v)
        fp = plain.update(t, terms, v, None, tau, None).copy()
        fc = corr.update(t, terms, v, None, tau, None).copy()
        if t > 4.0 and k % 200 > 60:  # after the fit settled and the observer caught up
            err_plain.append(abs(-fp @ n - f_n))
            err_corr.append(abs(-fc @ n - f_n))
        # the torque that holds the plant at rest at q while it presses with f_n
        J = arm.frame_jacobian(q)
        tau = pin.computeGeneralizedGravity(plant, pdata, q) + J.T @ (-n * f_n)
    assert max(err_plain) > 0.02  # the mass error, read as force (N)
    assert max(err_corr) < 0.03 * max(err_plain)  # 0.0019 N of 0.108 N measured
    # the fitted scale errors (residual sign: theta = -(scale - 1))
    np.testing.assert_allclose(corr.theta, [-0.03, 0.02], atol=1e-3)
