"""An approach on realistic signals (``[simulation] measurement = "realistic"``).

The momentum observer's gain is chosen by a probe of the signals' noise; until then it
runs at its default ``0.5 / T``, whose noise (about 1 N RMS on the xarm7) crosses the
default detection threshold (``0.2 f_d(0)``, 1 N) within milliseconds. Before the fix the
approach "detected" a contact at 0.021 s, 0.46 s before the tool touched the plane, and
the probe kept the default gain, for the approach's desired force (0 until the contact)
has no rate to balance the noise with. Now the reference holds still for the probe, the
gain comes from the tracking task's force rate, and a detection needs the estimate above
the threshold for one time constant of the observer.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from ttcaf_pin.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.filterwarnings("ignore::ttcaf_pin.exceptions.RunWarning")


def test_the_approach_waits_for_the_probe_and_detects_the_real_contact():
    sc = Scenario.from_toml(ROOT / "examples" / "tilted_plane.toml").replace(
        duration=6.0, window=[3.0, 6.0], **{"simulation.measurement": "realistic"}
    )
    m = sc.run().metrics
    choice = m["tuning"]["estimator"]["gain_choice"]
    hold = m["approach"]["hold_s"]
    assert hold == pytest.approx(0.6)  # a tenth of the run
    assert choice["probe_s"] == pytest.approx(hold)
    assert choice["force_rate_N_s"] > 0.0  # the tracking task's, not the approach's 0
    gain = m["tuning"]["estimator"]["gain"]
    assert 0.0 < gain < choice["default_gain"]
    assert m["approach"]["confirm_samples"] == math.ceil(1.0 / (gain * 1e-3))
    # detection after the hold, after the touch, and soon after it
    touch, seen = m["first_contact_s"], m["contact_detected_s"]
    assert hold < touch <= seen < touch + 0.2, (touch, seen)


def test_an_unknown_plane_on_realistic_signals_finds_its_normal():
    """examples/unknown_plane.toml (UR5, the plane tilted 10 degrees and not told, friction
    0.3) on realistic signals. Before: the approach "detected" a contact at 0.002 s (the
    noise of the observer at its probe's gain), re-anchored 2 cm above the plane and lost
    it (normal 28 degrees off, peak error 100 %); with the approach fixed, the surface
    tracker still decided contact on the raw external torque (the observer inverted),
    whose noise crossed its threshold and zeroed the surface's rate on those samples: the
    rate fell short and the normal came out 2.3 degrees off, the force lost at the
    stroke's turn. Measured now: 0.05 degrees; the force's peak error 13.8 % (the
    tracker's bandwidth passes the raw torque's noise; issue 23, open)."""
    sc = Scenario.from_toml(ROOT / "examples" / "unknown_plane.toml").replace(
        **{"simulation.measurement": "realistic"}
    )
    m = sc.run().metrics
    assert m["first_contact_s"] <= m["contact_detected_s"] < m["first_contact_s"] + 0.2
    assert abs(m["surface_found_m"]) < 1e-3  # the plane passes through the path start
    assert m["surface"]["normal_error_deg"]["final"] < 0.5
    assert m["force_error_peak_pct"] < 30.0  # in contact to the end (100 % before)
