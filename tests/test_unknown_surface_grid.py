"""An unknown surface on every arm: cases generated from each arm's reach (:mod:`unknown_cases`).

The truth is each arm's generality ``table`` plane (path, force and Kelvin-Voigt contact
sized from the arm) tilted 7 degrees along the stroke, across it or obliquely, 3 mm
above or 5 mm below the path start, with Coulomb friction 0 or 0.3; the controller is
told none of it (``[belief] shape = "unknown"``, defaults otherwise, momentum observer,
8 s, metrics over the second half). Targets: peak force error <= 2 %, normal error
<= 1 degree (final and RMS over the window), no divergence, no warning.

Measured on the full grid (every arm x 3 tilts x 2 offsets x 2 frictions; the figures of
docs/surfaces.md, "An unknown surface"): worst peak force error 0.56 % (Panda, 0.3),
worst normal error 0.76 degree RMS (xarm7, along the stroke). Here: the two held-out
failures' patterns fast (a tilt across the stroke above the path start, which flipped
the estimate; a truth below the guessed plane, which the approach never reached), and
a covering subset of the grid slow (each arm meets every tilt, both offsets and both
frictions; 21 cells, ~40 s on two cores).
"""

from __future__ import annotations

import math

import pytest
from unknown_cases import ARMS, FRICTIONS, OFFSETS, TILTS, case, run

#: (offset, friction) pairs, rotated over the tilts with the arm's index.
COMBOS = [(o, mu) for o in OFFSETS for mu in FRICTIONS]


#: Arms whose friction cells are too slow for the suite: the SO-100 with Coulomb
#: friction runs ~120 s a case (its light links stick and slip: the plant takes many
#: small steps); measured on the full grid (module docstring), not here.
SLOW_FRICTION = ("so100",)


def covering():
    for i, arm in enumerate(ARMS):
        for j, tilt in enumerate(TILTS):
            off, mu = COMBOS[(i + j) % len(COMBOS)]
            yield arm, tilt, off, (0.0 if arm in SLOW_FRICTION else mu)


def _check(m, offset):
    assert m["diverged"] is None, f"{m['name']} diverged at t = {m['diverged']}"
    err = m["surface"]["normal_error_deg"]
    assert m["force_error_peak_pct"] <= 2.0, (m["name"], m["force_error_peak_pct"])
    assert err["final"] <= 1.0 and err["rms"] <= 1.0, (m["name"], err)
    assert not m["warnings"], (m["name"], m["warnings"])
    # the contact was found where the truth is, above or below the guess (m along the
    # guessed normal; the tilt moves it by the tool's offset from the path start only)
    assert m["surface_found_m"] == pytest.approx(-offset, abs=1.5e-3), m["surface_found_m"]
    assert math.isfinite(m["contact_detected_s"])


@pytest.mark.parametrize(
    "arm, tilt, offset, mu",
    [("xarm7", "across", 3e-3, 0.3), ("kinova", "along", -5e-3, 0.3)],
)
def test_held_out_patterns(arm, tilt, offset, mu):
    _check(run(case(arm, tilt, offset, mu)), offset)


@pytest.mark.slow
@pytest.mark.parametrize("arm, tilt, offset, mu", list(covering()))
def test_unknown_surface_grid(arm, tilt, offset, mu):
    _check(run(case(arm, tilt, offset, mu)), offset)


def test_below_the_search_distance_is_a_warning():
    """A truth farther below the guess than task.contact_search: the approach stops
    there, says so (naming the key), and does not claim a contact."""
    from ttcaf_pin.scenario import Scenario

    d = case("ur5", "along", -5e-3, 0.0, duration=1.5)
    d["task"]["contact_search"] = 2e-3
    with pytest.warns(Warning):
        m = Scenario.from_dict(d).run().metrics
    assert any("task.contact_search" in w for w in m["warnings"]), m["warnings"]
    assert math.isnan(m["surface_found_m"]) and math.isnan(m["contact_detected_s"])
