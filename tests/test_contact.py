"""Contact planes and force laws (SPEC sections 1 and 7)."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
import pytest

from ttcaf_pin.contact import (
    CONTACT_MODELS,
    ContactModel,
    Friction,
    HuntCrossley,
    KelvinVoigt,
    Plane,
    Spring,
    available_contact_models,
    make_contact_model,
    register_contact_model,
)
from ttcaf_pin.exceptions import ConfigurationError, UnknownName

WALL = Plane([1.2, 0.0, 0.0], [-1.0, 0.0, 0.0])  # the paper's wall


def _models():
    return [
        Spring(86.9),
        KelvinVoigt(2.0e4, 40.0),
        HuntCrossley(2.0e5, 0.3),
        HuntCrossley(5.0e3, 0.5, exponent=1.0),
    ]


class Cubic(ContactModel):
    """A user law without closed forms: ``k d + k3 d^3`` (generic bisection / differences)."""

    name: ClassVar[str] = "test-cubic"

    def __init__(self, k: float = 100.0, k3: float = 1e7, friction=None):
        super().__init__(friction=friction)
        self.k, self.k3 = k, k3

    def normal_force(self, delta, delta_dot):
        return self.k * delta + self.k3 * delta**3 if delta > 0.0 else 0.0


# ----------------------------------------------------------------------- plane
def test_plane_geometry_and_signs():
    p_in = np.array([1.21, 0.0, 0.4])  # 1 cm into the wall
    assert WALL.penetration(p_in) == pytest.approx(0.01, abs=1e-15)
    assert WALL.penetration([1.19, 0.0, 0.4]) == pytest.approx(-0.01, abs=1e-15)
    assert WALL.penetration_rate([0.3, 0.0, 0.0]) == pytest.approx(0.3)  # moving into it
    np.testing.assert_allclose(WALL.tangential_velocity([0.3, 0.1, -0.2]), [0, 0.1, -0.2])
    np.testing.assert_allclose(WALL.project(p_in), [1.2, 0.0, 0.4], atol=1e-15)


@pytest.mark.parametrize("seed", range(5))
def test_plane_tangents_orthonormal(seed):
    n = np.random.default_rng(seed).normal(size=3)
    n /= np.linalg.norm(n)
    pl = Plane(np.zeros(3), n)
    T = pl.tangents
    assert T.shape == (3, 2)
    np.testing.assert_allclose(T.T @ T, np.eye(2), atol=1e-14)
    np.testing.assert_allclose(T.T @ n, 0.0, atol=1e-14)
    np.testing.assert_allclose(np.cross(T[:, 0], T[:, 1]), n, atol=1e-14)


def test_plane_is_read_only_and_validated():
    with pytest.raises(ValueError):
        WALL.normal[0] = 1.0
    with pytest.raises(ValueError):
        WALL.point[0] = 1.0
    with pytest.raises(ConfigurationError, match=r"unit vector.*norm 2"):
        Plane([0, 0, 0], [0, 0, 2])
    with pytest.raises(ConfigurationError, match="3 finite numbers, got 2"):
        Plane([0, 0, 0], [0, 1])
    with pytest.raises(ConfigurationError, match="finite"):
        Plane([0, float("nan"), 0], [0, 0, 1])
    Plane([0, 0, 0], [0, 0, 1 + 5e-7])  # within 1e-6: accepted


# ---------------------------------------------------------------- normal laws
@pytest.mark.parametrize("model", _models(), ids=repr)
def test_never_pulls_and_zero_out_of_contact(model):
    deltas = np.linspace(-0.02, 0.02, 81)
    rates = np.concatenate([np.linspace(-50.0, 50.0, 41), [-1e3, 1e3]])
    for d in deltas:
        for dd in rates:
            fn = model.normal_force(float(d), float(dd))
            assert fn >= 0.0
            if d <= 0.0:
                assert fn == 0.0


def test_fast_separation_is_clamped_not_pulling():
    """A damper leaving fast would pull: KV with k d + b dd < 0 and HC with 1 + 1.5 c dd < 0."""
    kv = KelvinVoigt(1.0e4, 100.0)
    assert kv.k * 1e-3 + kv.b * -1.0 < 0  # the unclamped law pulls here
    assert kv.normal_force(1e-3, -1.0) == 0.0
    hc = HuntCrossley(1.0e5, 0.5)
    assert 1 + 1.5 * 0.5 * -10.0 < 0
    assert hc.normal_force(1e-3, -10.0) == 0.0
    for m in (kv, hc):
        f, delta, ddot = m.force(WALL, [1.201, 0.0, 0.0], [-10.0, 0.0, 0.3])
        assert np.all(f == 0.0) and delta > 0 and ddot == pytest.approx(-10.0)  # leaving


@pytest.mark.parametrize(
    "model", [Spring(86.9), HuntCrossley(2e5, 0.3), HuntCrossley(1e4, 1.0, 2.0)]
)
def test_continuous_at_zero_penetration(model):
    """Spring and Hunt-Crossley: f_n -> 0 as delta -> 0+, whatever the speed."""
    for dd in (-1.0, 0.0, 0.5, 3.0):
        assert model.normal_force(0.0, dd) == 0.0
        assert model.normal_force(1e-12, dd) < 1e-8  # N
        assert model.normal_force(1e-9, dd) < model.normal_force(1e-6, dd) or dd <= -1.0


def test_kelvin_voigt_continuous_only_at_rest():
    """KV is continuous at delta = 0 only at zero speed; pressing in, it jumps to b delta_dot."""
    kv = KelvinVoigt(1.0e4, 50.0)
    assert kv.normal_force(1e-12, 0.0) == pytest.approx(1e-8)
    assert kv.normal_force(1e-12, 0.2) == pytest.approx(50.0 * 0.2 + 1e4 * 1e-12, rel=1e-12)
    assert kv.normal_force(0.0, 0.2) == 0.0


def test_force_vector_convention():
    """f = f_n (-n): pressing into the wall at x = 1.2 (n = -x) pushes along +x."""
    f, delta, ddot = Spring(86.9).force(WALL, np.array([1.2 + 0.5 / 86.9, 0, 0.3]), np.zeros(3))
    np.testing.assert_allclose(f, [0.5, 0.0, 0.0], atol=1e-15)
    assert delta == pytest.approx(0.5 / 86.9)
    assert ddot == 0.0
    f2, _, _ = Spring(86.9).force(WALL, np.array([1.19, 0, 0.3]), np.zeros(3))
    assert np.all(f2 == 0.0)


def test_hunt_crossley_restitution_falls_with_impact_speed():
    """A 1 kg mass hitting the surface at v0 leaves at e v0; Hunt-Crossley: e falls with v0,
    following the first-order relation 1 - e = c v0 (1 + O(c v0)): |(1 - e)/(c v0) - 1| <= 1.5 c v0.

    Kelvin-Voigt, linear, has the same e at every speed (by scaling): a contrast oracle.
    RK4 at 1e-5 s (>= 2500 steps per contact).
    """

    def bounce(model, v0, m=1.0, h=1e-5):
        def acc(x, v):
            return -model.normal_force(x, v) / m

        x, v = h * v0, v0  # x = delta, v = delta_dot; start just inside
        for _ in range(1_000_000):
            k1x, k1v = v, acc(x, v)
            k2x, k2v = v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v)
            k3x, k3v = v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v)
            k4x, k4v = v + h * k3v, acc(x + h * k3x, v + h * k3v)
            x += h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
            v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            if x <= 0.0:
                return -v / v0
        raise AssertionError("no exit")

    c = 0.2  # s/m
    hc = HuntCrossley(2.0e5, c)
    speeds = (0.1, 0.25, 0.5, 1.0)
    e = [bounce(hc, v0) for v0 in speeds]
    assert all(a > b for a, b in zip(e, e[1:]))
    for ei, v0 in zip(e, speeds):
        ratio = (1.0 - ei) / (c * v0)
        assert ratio == pytest.approx(1.0, abs=1.5 * c * v0)
    kv = KelvinVoigt(2.0e5, 100.0)
    e_kv = [bounce(kv, v0) for v0 in (0.1, 1.0)]
    assert e_kv[0] == pytest.approx(e_kv[1], abs=1e-9)
    assert e_kv[0] < 0.8  # it does dissipate


# -------------------------------------------------------------------- friction
def test_friction_opposes_sliding():
    """The reaction -f_t on the robot opposes the sliding velocity; magnitude as SPEC 7."""
    fr = Friction(0.4, viscous=2.0, v_eps=1e-3)
    model = KelvinVoigt(1.0e4, 20.0, friction=fr)
    plane = Plane([0.3, 0.1, 0.2], np.array([0.0, 0.6, 0.8]))
    rng = np.random.default_rng(0)
    n = plane.normal
    for _ in range(200):
        p = plane.point + plane.tangents @ rng.normal(size=2) * 0.1 - n * rng.uniform(1e-4, 2e-3)
        pdot = rng.normal(size=3) * 0.05
        f, delta, ddot = model.force(plane, p, pdot)
        fn = model.normal_force(delta, ddot)
        vt = plane.tangential_velocity(pdot)
        speed = np.linalg.norm(vt)
        ft = f + fn * n  # tangential part
        if fn == 0.0:
            assert np.all(f == 0.0)
            continue
        assert f @ n == pytest.approx(-fn, rel=1e-12)
        assert ft @ n == pytest.approx(0.0, abs=1e-12)
        assert -ft @ vt < 0.0  # reaction opposes sliding
        np.testing.assert_allclose(np.cross(ft, vt), 0.0, atol=1e-12)
        expect = 0.4 * fn * math.tanh(speed / 1e-3) + 2.0 * speed
        assert np.linalg.norm(ft) == pytest.approx(expect, rel=1e-12)
    # no friction without contact, none without sliding
    f, _, _ = model.force(plane, plane.point + 0.01 * n, [0.1, 0.0, 0.0])
    assert np.all(f == 0.0)
    f, delta, ddot = model.force(plane, plane.point - 1e-3 * n, np.zeros(3))
    np.testing.assert_allclose(f, -model.normal_force(delta, ddot) * n, atol=1e-15)


# --------------------------------------------------------------------- inverse
@pytest.mark.parametrize("model", _models() + [HuntCrossley(1e4, 0.1, 2.3), Cubic()], ids=repr)
def test_penetration_for_inverts_normal_force(model):
    for f in (1e-3, 0.3, 0.5, 5.0, 120.0):
        d = model.penetration_for(f)
        assert d > 0
        assert model.normal_force(d, 0.0) == pytest.approx(f, rel=1e-10)
    assert model.penetration_for(0.0) == 0.0
    with pytest.raises(ConfigurationError, match="cannot pull"):
        model.penetration_for(-1.0)


def test_paper_spring_penetration():
    assert Spring(86.9).penetration_for(0.5) == pytest.approx(5.7537e-3, rel=1e-4)


def test_generic_stiffness_damping_defaults():
    c = Cubic(100.0, 1e7)
    d = 2e-3
    assert c.stiffness(d) == pytest.approx(100.0 + 3e7 * d * d, rel=1e-5)
    assert c.damping(d) == pytest.approx(0.0, abs=1e-6)
    hc = HuntCrossley(2e5, 0.3)
    assert hc.stiffness(d) == pytest.approx(1.5 * 2e5 * d**0.5, rel=1e-14)
    assert hc.damping(d) == pytest.approx(1.5 * 0.3 * 2e5 * d**1.5, rel=1e-14)
    assert ContactModel.stiffness(hc, d) == pytest.approx(hc.stiffness(d), rel=1e-4)
    assert ContactModel.damping(hc, d) == pytest.approx(hc.damping(d), rel=1e-4)


# ------------------------------------------------------------------- stability
def _grows(m, k, c, h, integrator, steps=4000) -> float:
    """Growth of the linear oscillator ``m x'' + c x' + k x = 0`` stepped at ``h``.

    Returns max |state| over the second half of the run divided by max |state|
    over the first half: <= ~1 when stable (also when marginally stable), huge
    when unstable.
    """
    x, v = 1.0, 1.0
    scale = math.sqrt(k / m) if k > 0 else c / m  # make x and v comparable

    def a(x, v):
        return -(k * x + c * v) / m

    first = second = 0.0
    for i in range(steps):
        if integrator == "rk4":
            k1x, k1v = v, a(x, v)
            k2x, k2v = v + 0.5 * h * k1v, a(x + 0.5 * h * k1x, v + 0.5 * h * k1v)
            k3x, k3v = v + 0.5 * h * k2v, a(x + 0.5 * h * k2x, v + 0.5 * h * k2v)
            k4x, k4v = v + h * k3v, a(x + h * k3x, v + h * k3v)
            x += h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
            v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        else:  # semi-implicit Euler: v first, then x with the new v
            v += h * a(x, v)
            x += h * v
        norm = math.hypot(x if k > 0 else 0.0, v / scale)
        if not math.isfinite(norm):
            return math.inf
        if i < steps // 2:
            first = max(first, norm)
        else:
            second = max(second, norm)
    return second / first


@pytest.mark.parametrize(
    "model, m, delta",
    [
        (Spring(1.0e4), 2.0, 1e-3),
        (KelvinVoigt(1.0e4, 60.0), 1.0, 1e-3),  # under-damped
        (KelvinVoigt(1.0e2, 200.0), 1.0, 1e-3),  # over-damped: the damper limits the step
        (HuntCrossley(2.0e5, 0.3), 3.0, 2e-3),
    ],
    ids=["spring", "kv-under", "kv-over", "hunt-crossley"],
)
@pytest.mark.parametrize("integrator", ["rk4", "semi-implicit-euler"])
def test_max_stable_step_is_the_boundary(model, m, delta, integrator):
    """The linearised contact oscillator: stable at 0.95 h_max, unstable at 1.1 h_max."""
    h = model.max_stable_step(m, delta, integrator)
    k, c = model.stiffness(delta), model.damping(delta)
    assert 0 < h < math.inf
    assert _grows(m, k, c, 0.95 * h, integrator) <= 1.0 + 1e-3  # (marginal when undamped)
    assert _grows(m, k, c, 1.1 * h, integrator) > 10.0


def test_max_stable_step_closed_forms():
    k, m = 1.0e4, 2.0
    omega = math.sqrt(k / m)
    assert Spring(k).max_stable_step(m, 0.0) == pytest.approx(2 * math.sqrt(2) / omega, rel=1e-12)
    assert Spring(k).max_stable_step(m, 0.0, "semi-implicit-euler") == pytest.approx(
        2 / omega, rel=1e-12
    )
    assert Spring(k).max_stable_step(m, 0.0, "euler") == 0.0  # never stable undamped
    # strongly over-damped: RK4's real-axis limit 2.785 on the fast eigenvalue ~ -c/m
    kv = KelvinVoigt(1.0, 1.0e3)
    lam = (1e3 + math.sqrt(1e6 - 4.0)) / 2.0
    assert kv.max_stable_step(1.0, 1e-3) == pytest.approx(2.785293563405 / lam, rel=1e-9)
    # zero stiffness and damping at first touch (Hunt-Crossley, n = 1.5): no limit
    assert HuntCrossley(2e5, 0.3).max_stable_step(1.0, 0.0) == math.inf
    # the Hunt-Crossley bound shrinks as it stiffens
    hc = HuntCrossley(2e5, 0.3)
    assert hc.max_stable_step(1.0, 1e-3) > hc.max_stable_step(1.0, 4e-3)
    with pytest.raises(UnknownName, match="rk4"):
        Spring(1.0).max_stable_step(1.0, 0.0, "leapfrog")
    with pytest.raises(ConfigurationError, match="m_eff"):
        Spring(1.0).max_stable_step(0.0, 0.0)


def test_max_stable_step_includes_friction_damper():
    """Regularised Coulomb friction is a tangential damper mu f_n / v_eps: h < 2.785 m / b."""
    model = Spring(1.0e3, friction=Friction(0.5, v_eps=1e-3))
    delta, m = 0.01, 1.0
    b = 0.5 * model.normal_force(delta, 0.0) / 1e-3  # 5000 N s/m
    h = model.max_stable_step(m, delta)
    assert h == pytest.approx(2.785293563405 * m / b, rel=1e-9)
    assert h < Spring(1.0e3).max_stable_step(m, delta)
    assert _grows(m, 0.0, b, 0.95 * h, "rk4") <= 1.0
    assert _grows(m, 0.0, b, 1.1 * h, "rk4") > 10.0


# -------------------------------------------------------------------- registry
def test_registry_and_round_trip():
    assert {"spring", "kelvin-voigt", "hunt-crossley"} <= set(available_contact_models())
    for name in ("spring", "kelvin-voigt", "hunt-crossley"):
        assert CONTACT_MODELS[name].name == name
    m = make_contact_model("hunt-crossley", stiffness=2e5, damping=0.3, friction=0.2)
    assert isinstance(m, HuntCrossley) and m.friction == Friction(0.2)
    assert m.params() == {
        "stiffness": 2e5,
        "damping": 0.3,
        "exponent": 1.5,
        "friction": {"mu": 0.2, "viscous": 0.0, "v_eps": 1e-3},
    }
    assert make_contact_model(m.name, **m.params()) == m
    assert make_contact_model("spring", stiffness=1.0, friction=0.0).friction is None
    assert "HuntCrossley(stiffness=200000.0" in repr(m)


def test_registry_errors_list_valid_choices():
    with pytest.raises(UnknownName, match="spring, kelvin-voigt, hunt-crossley"):
        make_contact_model("rubber", stiffness=1.0)
    with pytest.raises(ConfigurationError, match="valid parameters: stiffness, damping, friction"):
        make_contact_model("kelvin-voigt", stiffness=1.0, damping=1.0, dampng=2.0)
    with pytest.raises(ConfigurationError, match="needs parameter"):
        make_contact_model("kelvin-voigt", stiffness=1.0)
    with pytest.raises(ConfigurationError, match="stiffness must be finite and > 0, got -1"):
        make_contact_model("spring", stiffness=-1)
    with pytest.raises(ConfigurationError, match="stiffness must be finite"):
        Spring(float("inf"))
    with pytest.raises(ConfigurationError, match="damping must be finite and >= 0"):
        KelvinVoigt(1.0, -0.1)
    with pytest.raises(ConfigurationError, match="exponent must be >= 1"):
        HuntCrossley(1.0, 0.1, exponent=0.5)
    with pytest.raises(ConfigurationError, match="v_eps must be finite and > 0"):
        Friction(0.3, v_eps=0.0)
    with pytest.raises(ConfigurationError, match="unknown parameter 'nu'"):
        Spring(1.0, friction={"nu": 0.3})


def test_register_user_model():
    register_contact_model(Cubic)
    try:
        m = make_contact_model("test-cubic", k=50.0, k3=1e6)
        assert m.normal_force(0.01, 0.0) == pytest.approx(50.0 * 0.01 + 1e6 * 1e-6)
        assert m.params() == {"k": 50.0, "k3": 1e6, "friction": None}
        register_contact_model(Cubic)  # re-registering the same class is fine

        class Other(Cubic):
            name: ClassVar[str] = "test-cubic"

        with pytest.raises(ConfigurationError, match="already registered"):
            register_contact_model(Other)
        with pytest.raises(ConfigurationError, match="ContactModel subclass"):
            register_contact_model(dict)

        class Nameless(Cubic):
            name: ClassVar[str] = ""

        with pytest.raises(ConfigurationError, match="name"):
            register_contact_model(Nameless)
    finally:
        CONTACT_MODELS.pop("test-cubic", None)
