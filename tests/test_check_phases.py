"""The pre-run check of a run with an approach linearises each phase where it runs
(issue 26): approach in free space, the force ramp, then tracking on its own clock.
Before, it linearised the tracking trajectory with the approach's state machine and a
zero desired force, and refused or de-tuned loops that run well."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

from ttcaf_pin.check_phases import frozen_phases, nominal_detection
from ttcaf_pin.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
TILTED = ROOT / "examples" / "tilted_plane.toml"


def _kinova_table_with_approach() -> Scenario:
    sys.path.insert(0, str(ROOT / "tests"))
    try:
        import generality
    finally:
        sys.path.remove(str(ROOT / "tests"))
    d = generality.case("kinova", "table", "hunt-crossley", "momentum")
    d["task"]["approach"] = 0.03
    return Scenario.from_dict(d)


def test_frozen_phases_follow_the_state_machine():
    sc = Scenario.from_toml(TILTED)
    ref = sc.build()["task"]
    views, t_track = frozen_phases(ref)
    assert [v.phase for v in views] == ["approach", "ramp", "ramp"]
    k_c = nominal_detection(ref)
    # the believed force crosses the threshold there, not one sample before
    s = ref._S
    assert ref.belief.normal_force(s[k_c], 0.0) > ref.threshold
    assert not (s[k_c - 1] > 0 and ref.belief.normal_force(s[k_c - 1], 0.0) > ref.threshold)
    ramp = views[1].task
    assert ramp.t_contact == pytest.approx(k_c * ref.dt)
    assert t_track == ramp.t_track > ramp.t_contact
    # a view stays in its phase through a controller's reset
    ramp.joint_reference(t_track + 1.0, 0.0)
    assert ramp.phase == "track"
    ramp.reset()
    assert ramp.phase == "ramp" and ramp.t_track == t_track
    # free space half-way in; the original reference is untouched
    app = views[0]
    assert app.task.depth(app.t)[0] == pytest.approx(
        -0.5 * ref.distance, abs=2 * ref.speed * ref.dt
    )
    assert ref.phase == "approach" and math.isinf(ref.t_contact)


@pytest.mark.slow
def test_tilted_plane_example_passes_the_check_at_full_length():
    """examples/tilted_plane.toml as shipped (10 s): refused before (modulus 1.0449 at
    t = 7.50 s); every phase is linearised and stable, no default gain is lowered."""
    sc = Scenario.from_toml(TILTED)
    assert sc.duration == 10.0
    b = sc.build()
    rep = sc.check_built(b, inner=False)
    assert rep.stable and rep.lowered == {} and rep.warnings == []
    phases = [p.phase for p in rep.points]
    assert phases[0] == "approach" and "ramp" in phases and phases[-1] == "track"
    t_track = min(p.t for p in rep.points if p.phase == "track")
    assert 1.0 < t_track < 3.0
    assert max(p.t for p in rep.points) <= sc.duration
    assert rep.radius < 0.99
    assert rep.to_dict()["loop_points"][0]["phase"] == "approach"
    assert "(approach)" in rep.format()


@pytest.mark.slow
@pytest.mark.parametrize("case", ["kinova-table", "xarm7-tilted-normal"])
def test_approach_runs_keep_their_default_gains(case):
    """Kinova Hunt-Crossley table and xarm7 tilted plane (tool along the normal), each
    with an approach: stable loops the check refused before (kappa 'halved 8 times')."""
    if case == "kinova-table":
        sc = _kinova_table_with_approach()
    else:
        sc = Scenario.from_toml(ROOT / "tests" / "data" / "xarm7_tilted_kv.toml").replace(
            **{"task.orientation": "normal", "task.approach": 0.03}
        )
    b = sc.build()
    rep = sc.check_built(b, inner=False)
    assert rep.stable and rep.lowered == {}, (rep.lowered, rep.warnings)
