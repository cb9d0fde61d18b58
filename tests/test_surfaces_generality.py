"""Issue 23's generality check: curved surfaces from each arm's own reach, sensorless, at defaults.

Sphere, cylinder and (slow) mesh surfaces with circle and waypoint paths on the
UR5, the Panda and the xarm7 (:mod:`surface_cases`), momentum observer, every
gain at its default: no divergence, peak force error <= 1 % in the second half,
on the compiled loop when the extension is there (the planning stays in Python:
a sphere or cylinder case takes ~15-30 s here, a mesh case ~10-45 s, most of it the
projection of the path onto the 5120 facets).
"""

from __future__ import annotations

import math

import pytest
from generality import run_case as _run_case
from surface_cases import ARMS, PATHS, case

from ttcaf_pin import native

DURATION = 3.0
#: Exact measurements: these cells check the geometry (and their bounds were measured on
#: exact signals); the plane grid (test_generality.py) runs the realistic model, compiled.
MEASUREMENT = "exact"


def run_case(d):
    return _run_case(d, measurement=MEASUREMENT)


def _check(m):
    assert m["diverged"] is None, f"{m['name']} diverged at t = {m['diverged']}"
    if native.available():  # the built-in shapes run on the compiled loop
        assert m["backend"] == "native", m.get("backend_reason")
    assert math.isfinite(m["force_error_peak_pct"])
    assert m["force_error_peak_pct"] <= 1.0, (m["name"], m["force_error_peak_pct"])
    assert m["surface"]["shape"] in ("sphere", "cylinder", "mesh")


def test_ur5_sphere_circle_tracks_at_defaults():
    m = run_case(case("ur5", "sphere", "circle", DURATION))
    _check(m)


@pytest.mark.slow
@pytest.mark.parametrize("arm", ARMS)
@pytest.mark.parametrize("shape", ("sphere", "cylinder"))
@pytest.mark.parametrize("path", PATHS)
def test_curved_surface_tracks_at_defaults(arm, shape, path):
    if (arm, shape, path) == ("ur5", "sphere", "circle"):
        pytest.skip("the fast test above")
    _check(run_case(case(arm, shape, path, DURATION)))


@pytest.mark.slow
@pytest.mark.parametrize("arm", ARMS)
def test_mesh_surface_tracks_at_defaults(arm):
    """A 5120-facet sphere, smooth contact. Measured 0.103 % (UR5), 0.104 % (Panda),
    0.120 % (xarm7), as the analytic sphere; 1.10 / 0.47 / 1.22 % when the smooth
    mesh took the facets' closest point (its velocity turned at every edge: 82 m/s^2
    spikes in the reference's acceleration saturated the UR5's joints)."""
    _check(run_case(case(arm, "mesh", "circle", DURATION)))


@pytest.mark.slow
def test_surface_friction_is_held_sensorless():
    """Coulomb friction 0.3 on the sphere: the momentum observer's estimate is the
    force vector (normal + friction); the feed-forward compensates the friction."""
    d = case("ur5", "sphere", "circle", DURATION)
    d["environment"]["friction"] = 0.3
    m = run_case(d)
    _check(m)
    # measured 0.0126 N RMS of the tangential estimate error for friction forces of 1-3 N
    assert m["force_tangential_estimate_rms_N"] < 0.05


def test_ur5_box_part_circle_tracks_at_defaults():
    """A box part, the circle 1 cm from an edge, smooth contact: the box's edges are
    creases, its top face stays flat (measured 0.101 %; 2.04 % when the smooth
    surface bulged 25 mm above the face, before creases were kept)."""
    _check(run_case(case("ur5", "box", "circle", DURATION)))


@pytest.mark.slow
@pytest.mark.parametrize("arm", ARMS)
@pytest.mark.parametrize("shape", ("box", "cylmesh", "coarse"))
def test_other_meshes_track_at_defaults(arm, shape):
    """Meshes unlike the fine icosphere, smooth contact (``surface_cases.MESHES``):
    measured 0.08-0.13 % on the three arms (the circle); faceted, the cylinder's and
    the coarse sphere's edges make the sampled loop unstable at the check."""
    if (arm, shape) == ("ur5", "box"):
        pytest.skip("the fast test above")
    _check(run_case(case(arm, shape, "circle", DURATION)))


@pytest.mark.slow
@pytest.mark.parametrize("arm", ARMS)
def test_wavy_plate_tracks_at_defaults(arm):
    """The classic polishing part: a plate with 2 mm waves 5 cm long (concave valleys of
    32 mm radius), smooth contact. Following the normal would need the wrist to turn at
    230-510 rad/s^2 (1.4-4 times an effort limit), so the default orientation keeps the
    start's rotation and says so (a warning naming ``task.orientation``). Measured:
    0.126 / 0.113 / 0.092 % (UR5, Panda, xarm7); the check refused every arm before
    (the saturated joint's neutral mode), and without the check the normal-following
    runs gave 7.4 / 0.21 / 1.5 %."""
    m = run_case(case(arm, "wavy", "circle", DURATION))
    _check(m)
    assert any(w.startswith("task.orientation: the tool keeps") for w in m["warnings"])
