"""Refusals of the pre-run check that name the right setting, in seconds (issue 26)."""

from __future__ import annotations

import pytest

from ttcaf_pin import check
from ttcaf_pin.check import LoopPoint
from ttcaf_pin.check_contact import CONTACT_OMEGA_T_NYQUIST, contact_beyond_nyquist
from ttcaf_pin.exceptions import GainRefused
from ttcaf_pin.scenario import Scenario, paper_scenario


def _no_linearisation(monkeypatch):
    def fail(*a, **k):
        raise AssertionError("the check linearised the loop")

    monkeypatch.setattr(check, "loop_spectrum", fail)


@pytest.mark.parametrize("k", [1e8, 1e10, 1e12])
def test_an_absurd_stiffness_is_refused_before_any_linearisation(monkeypatch, k):
    """1e12 N/m on the paper arm took 13 min and blamed controller.kappa; now the
    contact's frequency alone refuses it (omega_c T > pi), before linearising."""
    _no_linearisation(monkeypatch)
    sc = paper_scenario(duration=1.0).replace(**{"environment.stiffness": k})
    with pytest.raises(GainRefused) as info:
        sc.check_built(sc.build())
    assert info.value.gain == "environment.stiffness"
    msg = str(info.value)
    assert msg.startswith("setting environment.stiffness refused")
    assert "simulation.control_rate" in msg and "kappa" not in msg
    lam_c = float(msg.split("on the arm's ")[1].split(" kg")[0])
    w = float(msg.split("oscillates at ")[1].split(" rad/s")[0])
    assert w == pytest.approx((k / lam_c) ** 0.5, rel=1e-2)
    assert w * 1e-3 > CONTACT_OMEGA_T_NYQUIST


def test_an_absurd_stiffness_is_refused_by_run_too(monkeypatch):
    _no_linearisation(monkeypatch)
    sc = Scenario.from_toml(check.__file__.rsplit("ttcaf_pin", 1)[0] + "examples/ur5_table.toml")
    sc = sc.replace(duration=1.0, **{"environment.stiffness": 1e14})
    with pytest.raises(GainRefused) as info:
        sc.run()
    assert info.value.gain == "environment.stiffness"


def test_an_overdamped_stiff_contact_is_left_to_the_linearisation():
    """Kelvin-Voigt damping above critical: no oscillation to alias, not refused from
    the frequency alone."""

    class Step:
        k_probe, d_probe = 1e10, 1e-6

    class Damped:
        def damping(self, delta):
            return 2.0 * (1e10 * 1.0) ** 0.5

    assert contact_beyond_nyquist(Damped(), Step, 1.0, 1e-3) is None

    class Undamped:
        def damping(self, delta):
            return 0.0

    assert "Nyquist" in contact_beyond_nyquist(Undamped(), Step, 1.0, 1e-3)


def test_unhelpful_halving_does_not_say_lower_it(monkeypatch):
    """When halving a default gain 8 times does not stabilise the loop, the message
    does not tell the user to lower that gain (it was lowered)."""

    def unstable(ctrl, plant, duration, sub, h, integ, inner):
        return [LoopPoint(t=0.0, radius=1.2, inner_radius=0.5, neutral=0, states=4)]

    monkeypatch.setattr(check, "_points", unstable)
    sc = paper_scenario(duration=0.2).replace(estimator={"type": "momentum"})
    with pytest.raises(GainRefused) as info:
        sc.check_built(sc.build())
    msg = str(info.value)
    assert "lower it" not in msg and "not the cause" in msg
    assert "simulation.check = false" in msg
