"""The path family and force profiles: closed forms and finite differences."""

import math

import numpy as np
import pytest

from ttcaf_pin.exceptions import ConfigurationError
from ttcaf_pin.paths import PATHS, CallableForce, Circle, PiecewiseLinearForce, Waypoints, make_path
from ttcaf_pin.reference import CosinePath


def _fd_check(path, ts, h=1e-5, tol_v=1e-7, tol_a=1e-4):
    for t in ts:
        v = (path.position(t + h) - path.position(t - h)) / (2 * h)
        a = (path.velocity(t + h) - path.velocity(t - h)) / (2 * h)
        np.testing.assert_allclose(path.velocity(t), v, atol=tol_v)
        np.testing.assert_allclose(path.acceleration(t), a, atol=tol_a)


def test_line_is_the_registered_cosine_law():
    assert PATHS["line"] is CosinePath
    p = make_path("line", start=[1.2, 0, 1], end=[1.2, 0, 0], period=20.0)
    for t in (0.0, 3.0, 7.5):
        assert p.position(t)[2] == pytest.approx(0.5 * math.cos(math.pi * t / 10) + 0.5, abs=1e-15)


def test_circle_closed_form_after_the_ramp():
    c = Circle([0.4, 0.0, 0.3], 0.05, axis=[0, 0, 1], period=8.0)
    # after the ramp (2 s, covering half its length in angle): phi = w (t - T_r / 2)
    w = 2 * math.pi / 8.0
    for t in (2.5, 5.0, 11.0):
        phi = w * (t - 1.0)
        u, v = c._u, c._v
        np.testing.assert_allclose(
            c.position(t), c.center + 0.05 * (math.cos(phi) * u + math.sin(phi) * v), atol=1e-14
        )
        assert np.linalg.norm(c.velocity(t)) == pytest.approx(0.05 * w, rel=1e-12)
        assert np.linalg.norm(c.acceleration(t)) == pytest.approx(0.05 * w * w, rel=1e-12)
    np.testing.assert_allclose(c.velocity(0.0), 0.0, atol=1e-15)  # starts at rest
    _fd_check(c, np.linspace(0.1, 9.0, 23))
    np.testing.assert_allclose(c.positions([0.3, 4.0]), [c.position(0.3), c.position(4.0)])
    with pytest.raises(ConfigurationError, match="radius"):
        Circle([0, 0, 0], 0.0)


def test_waypoints_bounded_speed_and_acceleration():
    pts = [[0.4, -0.1, 0.2], [0.5, -0.1, 0.2], [0.5, 0.05, 0.2], [0.42, 0.1, 0.2]]
    w = Waypoints(pts, speed=0.05, blend=0.02, acceleration=0.05)
    T = w._s.t_stop
    ts = np.linspace(0.0, T + 1.0, 4001)
    speed = np.array([np.linalg.norm(w.velocity(t)) for t in ts])
    acc = np.array([np.linalg.norm(w.acceleration(t)) for t in ts])
    assert speed.max() <= 0.05 + 1e-12
    # tangential and centripetal parts, each within the bound; together within sqrt(2) of it
    assert acc.max() <= 0.05 * math.sqrt(2) + 1e-9
    np.testing.assert_allclose(w.position(0.0), pts[0], atol=1e-15)
    np.testing.assert_allclose(w.position(T + 0.5), pts[-1], atol=1e-12)  # stops at the end
    # velocity continuous (no jump between neighbouring samples larger than a * dt)
    V = np.array([w.velocity(t) for t in ts])
    assert np.abs(np.diff(V, axis=0)).max() <= 0.075 * (ts[1] - ts[0]) + 1e-9
    _fd_check(w, np.linspace(0.05, T - 0.05, 37), tol_a=2e-3)  # (a jumps at blend ends)
    # the blends pass within blend * (1 - cos(turn / 2)) / cos... of each corner: at least near
    P = w.positions(ts)
    for c in pts[1:-1]:
        assert np.min(np.linalg.norm(P - np.array(c), axis=1)) < 0.02


def test_closed_waypoints_loop():
    sq = [[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0]]
    w = Waypoints(sq, speed=0.05, blend=0.01, closed=True)
    L = w.length
    assert L == pytest.approx(0.4 - 4 * 0.02 + 4 * (math.pi / 2) * 0.01, rel=1e-12)
    # after the ramp the motion is periodic with period L / v
    T0, per = 5.0, L / w.cruise_speed
    np.testing.assert_allclose(w.position(T0), w.position(T0 + per), atol=1e-12)


def test_waypoint_errors():
    with pytest.raises(ConfigurationError, match="at least 2"):
        Waypoints([[0, 0, 0]])
    with pytest.raises(ConfigurationError, match="coincide"):
        Waypoints([[0, 0, 0], [0, 0, 0]])


def test_piecewise_linear_force():
    f = PiecewiseLinearForce([0.0, 2.0, 6.0], [2.0, 10.0, 10.0])
    assert f.value(1.0) == pytest.approx(6.0)
    assert f.rate(1.0) == pytest.approx(4.0) and f.rate(3.0) == 0.0
    assert f.value(-1.0) == 2.0 and f.value(9.0) == 10.0 and f.max == 10.0
    np.testing.assert_allclose(f.values([0.5, 4.0]), [4.0, 10.0])
    with pytest.raises(ConfigurationError, match="strictly increasing"):
        PiecewiseLinearForce([0.0, 2.0, 2.0], [1.0, 2.0, 3.0])
    with pytest.raises(ConfigurationError, match="pull"):
        PiecewiseLinearForce([0.0, 1.0], [1.0, -2.0])


def test_callable_force():
    f = CallableForce(lambda t: 5.0 + math.sin(t))
    assert f.value(1.0) == pytest.approx(5.0 + math.sin(1.0))
    assert f.rate(1.0) == pytest.approx(math.cos(1.0), abs=1e-7)
    assert f.accel(1.0) == pytest.approx(-math.sin(1.0), abs=1e-4)
    assert f.max == pytest.approx(6.0, abs=1e-4)


def test_samples_are_the_three_laws_per_time():
    """``samples(ts)``: ``(p, p', p'')`` per time; the cosine line's array pass gives the
    per-time laws to rounding (a subclass that changes a law is evaluated per time)."""
    ts = np.linspace(0.0, 25.0, 2501)
    line = CosinePath([1.2, 0, 1], [1.2, 0, 0], 20.0)
    circle = Circle([0.4, 0.0, 0.3], 0.05, axis=[0, 0, 1], period=8.0)

    class Shifted(CosinePath):
        def position(self, t):
            return super().position(t) + 1.0

    for path in (line, circle, Shifted([1.2, 0, 1], [1.2, 0, 0], 20.0)):
        want = np.array([np.concatenate([path.position(t), path.velocity(t),
                                         path.acceleration(t)]) for t in ts])  # fmt: skip
        np.testing.assert_allclose(path.samples(ts), want, rtol=1e-15, atol=1e-15)
