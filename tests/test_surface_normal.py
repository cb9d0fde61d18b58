"""The online normal estimate of an unknown surface (ttcaf_pin.estimation.surface_normal)."""

import math

import numpy as np
import pytest

from ttcaf_pin.estimation.surface_normal import SurfaceNormalEstimator
from ttcaf_pin.exceptions import ConfigurationError


def _tilted(deg):
    a = math.radians(deg)
    return np.array([-math.sin(a), 0.0, math.cos(a)])


def _slide(n, mu, seconds=6.0, dt=1e-3, f_noise=0.05, v_noise=1e-3, seed=0, tangent=None):
    """Samples of a tool sliding back and forth on a plane of normal ``n``: the force on
    the surface (-f_n n + mu f_n v_hat, N) with noise, the velocity (m/s) with noise."""
    rng = np.random.default_rng(seed)
    t1 = np.cross(n, [0.0, 1.0, 0.0]) if tangent is None else np.asarray(tangent, float)
    t1 /= np.linalg.norm(t1)
    for k in range(int(seconds / dt)):
        t = k * dt
        speed = 0.05 * math.sin(2 * math.pi * t / 4.0)  # m/s, reverses every 2 s
        v = speed * t1
        f_n = 5.0 + 2.0 * math.sin(math.pi * t)
        vh = v / abs(speed) if abs(speed) > 1e-9 else np.zeros(3)
        f = -f_n * n + mu * f_n * vh
        yield f + rng.normal(0.0, f_noise * f_n, 3), v + rng.normal(0.0, v_noise, 3)


def test_friction_corrected_normal_within_half_a_degree():
    n = _tilted(10.0)
    est = SurfaceNormalEstimator([0.0, 0.0, 1.0], 1e-3)
    errs = []
    for k, (f, v) in enumerate(_slide(n, mu=0.3)):
        est.update(f, v)
        if k >= 3000:
            errs.append(est.angle_to(n))
    assert est.samples == 6000 and est.sliding > 5000
    assert max(errs) < 0.5, max(errs)
    assert est.normal @ n > 0


def test_raw_force_direction_is_off_by_the_friction_angle():
    """What the correction removes: the force's own direction is atan(mu) off."""
    n = _tilted(10.0)
    f, v = next(x for k, x in enumerate(_slide(n, mu=0.3, f_noise=0.0, v_noise=0.0)) if k == 500)
    raw = -f / np.linalg.norm(f)
    assert math.degrees(math.acos(raw @ n)) == pytest.approx(math.degrees(math.atan(0.3)), abs=0.1)


def test_at_rest_the_prior_and_force_direction_only():
    n = _tilted(10.0)
    est = SurfaceNormalEstimator([0.0, 0.0, 1.0], 1e-3)
    for _ in range(3000):  # no motion, no friction: the force direction takes over
        assert est.update(-5.0 * n, np.zeros(3))
    assert est.sliding == 0
    assert est.angle_to(n) < 0.5  # the prior (1 sample) against 3000 x 0.02
    est.reset()
    assert est.angle_to([0, 0, 1]) == 0.0
    assert not est.update(np.zeros(3), np.ones(3))  # out of contact: ignored


def test_refuses_a_zero_guess():
    with pytest.raises(ConfigurationError, match="non-zero"):
        SurfaceNormalEstimator([0.0, 0.0, 0.0], 1e-3)


def test_the_sign_follows_the_guess_not_the_previous_estimate():
    """An intermediate estimate near 90 degrees (a push sideways at rest) must not leave
    the estimate flipped: the arm came in along -n0, the outward normal faces n0."""
    n = _tilted(7.0)
    est = SurfaceNormalEstimator([0.0, 0.0, 1.0], 1e-3, rest_weight=1.0)
    for _ in range(200):  # a force almost along x: the estimate passes near 90 degrees
        est.update(np.array([-5.0, 0.0, -0.2]), np.zeros(3))
    assert est.angle_to([1.0, 0.0, 0.0]) < 10.0
    for f, v in _slide(n, mu=0.3, seconds=4.0):
        est.update(f, v)
    assert est.normal @ [0.0, 0.0, 1.0] > 0.0 and est.angle_to(n) < 0.5


def test_a_motion_along_the_normal_is_no_sliding():
    """The approach, the ramp, a rebound: mostly along the normal, with the small
    tangent part the guess's tilt gives it; it must not enter the motion constraint."""
    n = _tilted(7.0)
    est = SurfaceNormalEstimator([0.0, 0.0, 1.0], 1e-3)
    v = -0.03 * n + 0.006 * np.array([1.0, 0.0, 0.0])  # 6 mm/s tangent to the guess
    for _ in range(500):
        est.update(-5.0 * n, v)
    assert est.sliding == 0 and est.angle_to([0.0, 0.0, 1.0]) < 1e-9  # nothing learnt
