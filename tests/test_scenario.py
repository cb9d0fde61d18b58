"""Scenario files: strict validation, round trips, the paper preset, and a
contact that is lost and regained.

Every invalid input raises :class:`ScenarioError` (or, for a step that cannot
be stable, :class:`UnstableStep`) whose message names the offending key and
the file it came from, and lists the valid choices where there is a finite set.
"""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from ttcaf_pin.contact import Plane
from ttcaf_pin.exceptions import (
    ConfigurationError,
    ScenarioError,
    SimulationDiverged,
    UnstableStep,
)
from ttcaf_pin.reference import CosinePath
from ttcaf_pin.robot import bundled_urdf_dir
from ttcaf_pin.scenario import PAPER_TOML, Scenario, paper_scenario

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib


# ------------------------------------------------------------------ helpers
def variant(*subs: tuple[str, str], extra: str = "") -> str:
    """PAPER_TOML with exact text substitutions (each must match once) and extra lines."""
    text = PAPER_TOML
    for old, new in subs:
        assert text.count(old) == 1, f"test bug: {old!r} not found exactly once"
        text = text.replace(old, new)
    return text + extra


def write(tmp_path, text: str, name: str = "scenario.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def load_error(tmp_path, text: str, *, build: bool = False) -> ScenarioError:
    """The ScenarioError that loading (and optionally building) ``text`` raises."""
    p = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        sc = Scenario.from_toml(p)
        if build:
            sc.build()
    exc = info.value
    assert exc.file == str(p)
    assert str(p) in str(exc), "the message must name the file"
    return exc


SHORT = ("duration = 20.0", "duration = 0.5")  # builds quickly


# ------------------------------------------------------------- the preset
def test_paper_toml_file_equals_preset(tmp_path):
    p = write(tmp_path, PAPER_TOML, "paper.toml")
    assert Scenario.from_toml(p).to_dict() == paper_scenario().to_dict()


def test_paper_scenario_options():
    sc = paper_scenario("sensor", 0.5, **{"simulation.control_rate": 500.0})
    d = sc.to_dict()
    assert d["controller"]["type"] == "sensor"
    assert d["task"]["force"]["frequency"] == 0.5
    assert d["simulation"]["control_rate"] == 500.0


# ------------------------------------------------------------ round trips
def test_round_trip_paper():
    sc = paper_scenario()
    again = Scenario.from_dict(tomllib.loads(sc.to_toml()))
    assert again.to_dict() == sc.to_dict()


def test_round_trip_many_keys(tmp_path):
    text = variant(
        ("gain_ratio = 11.507479861910241", 'gain = 2500.0\ninit = "table"\ncontact_gate = true'),
        ("K = [100.0, 80.0]", "K = [120.0, 90.0]\nrho = false"),
        ("rho_max = 1.0", "rho_max = 0.5"),
        ('model = "spring"', 'model = "kelvin-voigt"\ndamping = 2.0\nfriction = 0.1'),
        extra='[simulation]\ncontrol_rate = 500.0\nintegrator = "semi-implicit-euler"\n'
        "substeps = 4\nseed = 3\nq_noise = 1e-5\n",
    )
    text = "window = [12.0, 20.0]\n" + text  # top-level keys come before the tables
    sc = Scenario.from_toml(write(tmp_path, text))
    d = sc.to_dict()
    assert d["window"] == [12.0, 20.0]
    assert d["simulation"]["substeps"] == 4 and isinstance(d["simulation"]["substeps"], int)
    assert d["estimator"]["contact_gate"] is True
    again = Scenario.from_dict(tomllib.loads(sc.to_toml()))
    assert again.to_dict() == d
    # and through a file once more
    again2 = Scenario.from_toml(write(tmp_path, sc.to_toml(), "again.toml"))
    assert again2.to_dict() == d


def test_replace_dotted():
    sc = paper_scenario()
    sc2 = sc.replace(
        **{"controller.type": "ttc", "task.force.frequency": 0.5, "simulation.control_rate": 250.0}
    )
    d, d2 = sc.to_dict(), sc2.to_dict()
    assert d2["controller"]["type"] == "ttc"
    assert d2["task"]["force"]["frequency"] == 0.5
    assert d2["simulation"]["control_rate"] == 250.0
    # the original is untouched
    assert d["controller"]["type"] == "ttcaf" and "simulation" not in d
    # plain keys work too
    assert sc.replace(duration=3.0).duration == 3.0


def test_replace_is_validated():
    with pytest.raises(ScenarioError) as info:
        paper_scenario().replace(**{"controller.typo": "ttc"})
    assert info.value.key == "controller.typo"
    assert "'type'" in str(info.value)  # the suggestion
    with pytest.raises(ScenarioError) as info:
        paper_scenario().replace(**{"environment.stiffness": -1.0})
    assert info.value.key == "environment.stiffness"


# ------------------------------------------------------- file-level errors
def test_missing_file(tmp_path):
    p = tmp_path / "nope.toml"
    with pytest.raises(ScenarioError) as info:
        Scenario.from_toml(p)
    assert str(p) in str(info.value) and "not found" in str(info.value)


def test_invalid_toml(tmp_path):
    exc = load_error(tmp_path, 'name = "x"\nduration = \n')
    assert "invalid TOML" in str(exc)
    assert "line 2" in str(exc)


@pytest.mark.parametrize(
    "sub, key, suggestion",
    [
        (("duration = 20.0", "duraton = 20.0"), "duraton", "duration"),
        (("period = 20.0", "peroid = 20.0"), "task.peroid", "period"),
        (("offset = 0.3", "ofset = 0.3"), "task.force.ofset", "offset"),
        (('frame = "tip"', 'fram = "tip"'), "robot.fram", "frame"),
        (("[surface]", "[surfaces]"), "surfaces", "surface"),
        (("stiffness = 86.9", "stifness = 86.9"), "environment.stifness", "stiffness"),
        (('type = "fuzzy"', 'type = "fuzzy"\ngian = 10.0'), "estimator.gian", "gain"),
    ],
)
def test_unknown_key_suggests_close_match(tmp_path, sub, key, suggestion):
    exc = load_error(tmp_path, variant(sub))
    assert exc.key == key
    assert f"did you mean {suggestion!r}" in str(exc)


def test_unknown_key_without_close_match_lists_valid(tmp_path):
    exc = load_error(tmp_path, variant(extra="[simulation]\nwibble = 1\n"))
    assert exc.key == "simulation.wibble"
    assert "control_rate" in str(exc)  # the valid keys are listed


def test_missing_required_key(tmp_path):
    exc = load_error(tmp_path, variant(("period = 20.0\n", "")))
    assert exc.key == "task.period"
    assert "missing" in str(exc)


@pytest.mark.parametrize(
    "sub, key, words",
    [
        (("duration = 20.0", 'duration = "20"'), "duration", "expected a number"),
        (("stiffness = 86.9", "stiffness = true"), "environment.stiffness", "expected a number"),
        (("offset = 0.3", 'offset = "0.3"'), "task.force.offset", "expected a number"),
        (("normal = [-1.0, 0.0, 0.0]", "normal = [-1.0, 0.0]"), "surface.normal", "3 numbers"),
        (("normal = [-1.0, 0.0, 0.0]", 'normal = "-x"'), "surface.normal", "list of numbers"),
        (('frame = "tip"', "frame = 3"), "robot.frame", "expected a string"),
        (('type = "ttcaf"', 'type = "ttcaf"\nrho = 1'), "controller.rho", "true or false"),
        (("[task.force]", "force = 3\n[task.x]"), "task.force", "table"),
    ],
)
def test_wrong_type(tmp_path, sub, key, words):
    exc = load_error(tmp_path, variant(sub))
    assert exc.key == key
    assert words in str(exc)


def test_wrong_type_substeps_and_seed(tmp_path):
    exc = load_error(tmp_path, variant(extra="[simulation]\nsubsteps = 2.5\n"))
    assert exc.key == "simulation.substeps"
    exc = load_error(tmp_path, variant(extra="[simulation]\nsubsteps = true\n"))
    assert exc.key == "simulation.substeps"
    exc = load_error(tmp_path, variant(extra="[simulation]\nseed = 1.5\n"))
    assert exc.key == "simulation.seed"


@pytest.mark.parametrize(
    "sub, key",
    [
        (("stiffness = 86.9", "stiffness = nan"), "environment.stiffness"),
        (("duration = 20.0", "duration = inf"), "duration"),
        (("offset = 0.3", "offset = -inf"), "task.force.offset"),
        (("point = [1.2, 0.0, 0.0]", "point = [1.2, nan, 0.0]"), "surface.point"),
    ],
)
def test_non_finite(tmp_path, sub, key):
    exc = load_error(tmp_path, variant(sub))
    assert exc.key == key
    assert "finite" in str(exc)


@pytest.mark.parametrize(
    "sub, key, words",
    [
        (("stiffness = 86.9", "stiffness = -86.9"), "environment.stiffness", "> 0"),
        (("stiffness = 86.9", "stiffness = 0.0"), "environment.stiffness", "> 0"),
        (("duration = 20.0", "duration = -1.0"), "duration", "> 0"),
        (("duration = 20.0", "duration = 0"), "duration", "> 0"),
        (("period = 20.0", "period = 0.0"), "task.period", "> 0"),
        (("offset = 0.3", "offset = -0.3"), "task.force.offset", ">= 0"),
    ],
)
def test_non_positive(tmp_path, sub, key, words):
    exc = load_error(tmp_path, variant(sub))
    assert exc.key == key
    assert words in str(exc)


def test_pulling_force_profile(tmp_path):
    exc = load_error(tmp_path, variant(("amplitude = 0.2", "amplitude = 0.5")))
    assert exc.key == "task.force.amplitude"
    assert "pull" in str(exc)


@pytest.mark.parametrize("rate", ["0.0", "-1000.0", "nan"])
def test_control_rate_must_be_positive(tmp_path, rate):
    exc = load_error(tmp_path, variant(extra=f"[simulation]\ncontrol_rate = {rate}\n"))
    assert exc.key == "simulation.control_rate"


def test_bad_window(tmp_path):
    exc = load_error(tmp_path, "window = [15.0, 25.0]\n" + PAPER_TOML)
    assert exc.key == "window"


# ----------------------------------------------------------------- normal
def test_zero_normal(tmp_path):
    exc = load_error(tmp_path, variant(("normal = [-1.0, 0.0, 0.0]", "normal = [0.0, 0.0, 0.0]")))
    assert exc.key == "surface.normal"
    assert "zero" in str(exc)


def test_non_unit_normal_is_normalised(tmp_path):
    """A scenario accepts any non-zero outward normal and normalises it when
    built; the scenario keeps what was written; Plane itself wants a unit one."""
    sc = Scenario.from_toml(
        write(tmp_path, variant(SHORT, ("normal = [-1.0, 0.0, 0.0]", "normal = [-2.0, 0.0, 0.0]")))
    )
    assert sc.to_dict()["surface"]["normal"] == [-2.0, 0.0, 0.0]
    plane = sc.build()["plane"]
    np.testing.assert_allclose(plane.normal, [-1.0, 0.0, 0.0], atol=1e-15)
    # same run as the unit normal
    ref = paper_scenario(duration=0.5).build()["trajectory"]
    np.testing.assert_allclose(sc.build()["trajectory"].q, ref.q, atol=1e-12)
    # a slightly tilted wall written as [-3, 0, 0.3]
    sl = paper_scenario(duration=0.2).replace(**{"surface.normal": [-3.0, 0.0, 0.3]})
    n = sl.build()["plane"].normal
    np.testing.assert_allclose(n, np.array([-3.0, 0.0, 0.3]) / math.sqrt(9.09), atol=1e-15)
    with pytest.raises(ConfigurationError, match="unit"):
        Plane([0.0, 0.0, 0.0], [-2.0, 0.0, 0.0])


# ------------------------------------------------------------ unknown names
@pytest.mark.parametrize(
    "sub, extra, key, valid, build",
    [
        (('model = "planar-2link"', 'model = "planar-3link"'), "", "robot.model", "ur5", True),
        (('frame = "tip"', 'frame = "tipp"'), "", "robot.frame", "tip", True),
        (('type = "ttcaf"', 'type = "ttcaff"'), "", "controller.type", "no-force", False),
        (('type = "fuzzy"', 'type = "fuzy"'), "", "estimator.type", "momentum", False),
        (
            ('model = "spring"', 'model = "sprung"'),
            "",
            "environment.model",
            "hunt-crossley",
            False,
        ),
        (None, '[simulation]\nintegrator = "euler"\n', "simulation.integrator", "rk4", False),
    ],
)
def test_unknown_names_list_valid_ones(tmp_path, sub, extra, key, valid, build):
    subs = (SHORT,) if sub is None else (SHORT, sub)
    exc = load_error(tmp_path, variant(*subs, extra=extra), build=build)
    assert exc.key == key
    assert valid in str(exc)
    assert "valid" in str(exc)


def test_unknown_estimator_parameter(tmp_path):
    exc = load_error(tmp_path, variant(('type = "fuzzy"', 'type = "fuzzy"\nbandwidth = 3.0')))
    assert exc.key == "estimator.bandwidth"
    assert "gain" in str(exc)  # lists the valid parameters


def test_estimator_parameter_of_the_default_estimator(tmp_path):
    """Parameters are checked against the estimator actually used (the controller's default)."""
    text = variant(
        (
            '[estimator]\ntype = "fuzzy"\ngain_ratio = 11.507479861910241\n',
            "[estimator]\ngain = 10.0\n",
        )
    )
    assert Scenario.from_toml(write(tmp_path, text)).estimator == {"gain": 10.0}
    text = variant(
        ('type = "ttcaf"', 'type = "sensor"'),
        (
            '[estimator]\ntype = "fuzzy"\ngain_ratio = 11.507479861910241\n',
            "[estimator]\ngain = 10.0\n",
        ),
    )
    exc = load_error(tmp_path, text)
    assert exc.key == "estimator.gain"


def test_robot_model_and_urdf_exclusive(tmp_path):
    exc = load_error(tmp_path, variant(('frame = "tip"', 'frame = "tip"\nurdf = "x.urdf"')))
    assert exc.key == "robot.model"


# ------------------------------------------------------------------ URDFs
def test_urdf_relative_to_scenario_file(tmp_path):
    sub = tmp_path / "robots"
    sub.mkdir()
    shutil.copy(bundled_urdf_dir() / "planar_2link.urdf", sub / "arm.urdf")
    text = variant(
        SHORT,
        ('model = "planar-2link"', 'urdf = "robots/arm.urdf"\ngravity = [0.0, 0.0, -9.8]'),
    )
    b = Scenario.from_toml(write(tmp_path, text)).build()
    assert b["robot"].name == "arm" and b["robot"].frame == "tip"


def test_missing_urdf(tmp_path):
    exc = load_error(
        tmp_path, variant(SHORT, ('model = "planar-2link"', 'urdf = "nope.urdf"')), build=True
    )
    assert exc.key == "robot.urdf"
    assert "not found" in str(exc) and "nope.urdf" in str(exc)


@pytest.mark.parametrize(
    "content",
    [
        "<robot",  # not XML
        "<robot name='x'><link name='a'/><joint name='j' type='revolute'>"
        "<parent link='a'/></joint></robot>",  # a joint without child nor limits
    ],
)
def test_malformed_urdf(tmp_path, content, capfd):
    (tmp_path / "bad.urdf").write_text(content)
    exc = load_error(
        tmp_path, variant(SHORT, ('model = "planar-2link"', 'urdf = "bad.urdf"')), build=True
    )
    assert exc.key == "robot.urdf"
    assert "malformed URDF" in str(exc) and "bad.urdf" in str(exc)
    # urdfdom's console output is folded into the message, not left on stderr
    assert "Error:" not in capfd.readouterr().err


# ----------------------------------------------------------- reachability
def test_unreachable_path(tmp_path):
    # The 2-link arm reaches 2 m; the path goes 3 m down the wall.
    text = variant(
        ("duration = 20.0", "duration = 1.0"),
        ("end = [1.2, 0.0, 0.0]", "end = [1.2, 0.0, -3.0]"),
        ("period = 20.0", "period = 2.0"),
    )
    exc = load_error(tmp_path, text, build=True)
    assert exc.key == "task"
    assert "unreachable" in str(exc) and "t = " in str(exc)


def test_unreachable_start(tmp_path):
    text = variant(SHORT, ("start = [1.2, 0.0, 1.0]", "start = [3.2, 0.0, 1.0]"))
    exc = load_error(tmp_path, text, build=True)
    assert exc.key == "task.start"  # the file sets no robot.q0 (issue 26)
    assert "does not reach" in str(exc)


def test_q0_wrong_length(tmp_path):
    text = variant(SHORT, ('frame = "tip"', 'frame = "tip"\nq0 = [0.1, 0.2, 0.3]'))
    exc = load_error(tmp_path, text, build=True)
    assert exc.key == "robot.q0"


# ------------------------------------------------------- runtime failures
def test_contact_too_stiff_for_fixed_substeps(tmp_path):
    text = variant(
        SHORT, ("stiffness = 86.9", "stiffness = 1e9"), extra="[simulation]\nsubsteps = 1\n"
    )
    sc = Scenario.from_toml(write(tmp_path, text))
    with pytest.raises(UnstableStep) as info:
        sc.run()
    msg = str(info.value)
    assert "largest stable rk4 step is" in msg
    assert "substeps >=" in msg
    # the step it names is stable: asking for that many substeps is accepted
    need = int(msg.split("substeps >= ")[1].split()[0])
    h_max = float(msg.split("step is ")[1].split(" s")[0])
    assert 1e-3 / need <= h_max


def test_diverging_gains_raise_with_time(tmp_path):
    """Without torque limits, absurd gains make the 1 kHz loop unstable (with the
    stability check off: it would refuse them, see test_check.py)."""
    urdf = (bundled_urdf_dir() / "planar_2link.urdf").read_text()
    assert 'effort="500"' in urdf
    (tmp_path / "free.urdf").write_text(urdf.replace('effort="500"', 'effort="0"'))
    text = variant(
        SHORT,
        ('model = "planar-2link"', 'urdf = "free.urdf"\ngravity = [0.0, 0.0, -9.8]'),
        ("K = [100.0, 80.0]", "K = [1e9, 1e9]"),
        extra="[simulation]\ncheck = false\n",
    )
    with pytest.raises(SimulationDiverged) as info:
        Scenario.from_toml(write(tmp_path, text)).run()
    assert 0 < info.value.time <= 0.5
    assert "t = " in str(info.value)


# ------------------------------------------------ loss and regain of contact
def test_contact_lost_and_regained():
    """The path leaves the wall along its normal (15 mm out, twice) and comes
    back: the run stays bounded, the force is exactly zero while lifted, the
    contact comes back, and the metrics stay finite and meaningful."""
    sc = paper_scenario(
        duration=20.0,
        **{"task.start": [1.2, 0.0, 0.7], "task.end": [1.185, 0.0, 0.3], "task.period": 10.0},
    )
    r = sc.run()
    for k in ("q", "v", "tau", "f", "f_hat", "p"):
        assert np.all(np.isfinite(getattr(r, k))), k
    m = r.metrics
    for k in (
        "force_error_peak_pct",
        "force_error_rms_pct",
        "force_estimate_rms_error",
        "position_error_peak",
    ):
        assert math.isfinite(m[k]), k
    # tracking stays tight through the impacts (mm, not cm)
    assert m["position_error_peak"] < 5e-3
    assert np.max(np.linalg.norm(r.p - r.p_ref, axis=1)) < 5e-3
    # lifted: the reference is more than 5 mm off the wall, so no force at all
    path = CosinePath(sc.task["start"], sc.task["end"], sc.task["period"])
    path_x = np.array([path.position(t)[0] for t in r.t[::100]])
    lifted = path_x < 1.2 - 0.012
    assert lifted.sum() > 20
    assert np.all(r.f_n[::100][lifted] == 0.0)
    # contact lost and regained twice (at least)
    c = (r.f_n > 0).astype(int)
    assert np.count_nonzero(np.diff(c) == -1) >= 2
    assert np.count_nonzero(np.diff(c) == 1) >= 2
    assert r.f_n[-1] > 0.0 and r.f_n[r.t.searchsorted(10.0)] > 0.0
    # the window [10, 20] holds a lift-off: peak error is f_d itself (100 %)
    assert 99.0 <= m["force_error_peak_pct"] <= 150.0
    assert 30.0 < m["force_error_rms_pct"] < 100.0
    # back in contact, the force tracks again (within the impact transient)
    s = (r.t >= 9.7) & (r.t <= 10.3)
    err = 100 * np.max(np.abs(r.f_d_n[s] - r.f_n[s])) / np.max(r.f_d_n[s])
    assert err < 40.0
    # the estimate does not run away while lifted (ungated fuzzy: it relaxes)
    assert np.max(np.abs(r.f_hat_n)) < 2 * 0.5
