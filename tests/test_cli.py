"""The ``ttcaf-pin`` command line: exit codes and messages (SPEC section 9).

Bad input exits 2 with exactly one ``error: ...`` line on stderr and no
traceback; a diverged simulation exits 3 and says when; a failed run never
leaves (or replaces) a ``metrics.json``. Most cases run in-process through
:func:`ttcaf_pin.cli.main`; a few go through a real interpreter
(``python -m ttcaf_pin.cli``) to check what a shell user sees, C++ console
output included.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ttcaf_pin.cli import main
from ttcaf_pin.robot import bundled_urdf_dir
from ttcaf_pin.scenario import PAPER_TOML

ROOT = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------ helpers
def variant(*subs: tuple[str, str], extra: str = "", duration: float | None = 0.3) -> str:
    """PAPER_TOML with exact substitutions (each must match once), short by default."""
    text = PAPER_TOML
    if duration is not None:
        subs = (("duration = 20.0", f"duration = {duration!r}"), *subs)
    for old, new in subs:
        assert text.count(old) == 1, f"test bug: {old!r} not found exactly once"
        text = text.replace(old, new)
    return text + extra


def write(tmp_path, text: str, name: str = "scenario.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def cli(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_error(err: str, *needles: str) -> str:
    """stderr is exactly one ``error: ...`` line, with no traceback."""
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one line on stderr, got:\n{err}"
    assert lines[0].startswith("error: "), lines[0]
    for n in needles:
        assert n in lines[0], f"{n!r} not in {lines[0]!r}"
    return lines[0]


def free_arm_urdf(tmp_path) -> Path:
    """The bundled 2-link arm without torque limits (so that it can diverge)."""
    urdf = (bundled_urdf_dir() / "planar_2link.urdf").read_text()
    assert 'effort="500"' in urdf
    p = tmp_path / "free.urdf"
    p.write_text(urdf.replace('effort="500"', 'effort="0"'))
    return p


def diverging_scenario(tmp_path) -> Path:
    """K = 1e9 at 1 kHz on an arm without torque limits: unstable at once (the
    stability check, which would refuse K, is switched off)."""
    free_arm_urdf(tmp_path)
    return write(
        tmp_path,
        variant(
            ('model = "planar-2link"', 'urdf = "free.urdf"\ngravity = [0.0, 0.0, -9.8]'),
            ("K = [100.0, 80.0]", "K = [1e9, 1e9]"),
            extra="[simulation]\ncheck = false\n",
        ),
        "diverge.toml",
    )


def run_subprocess(*argv, cwd=ROOT) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "TTCAF_DEBUG"}
    return subprocess.run(
        [sys.executable, "-m", "ttcaf_pin.cli", *map(str, argv)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


# ------------------------------------------------------- bad-input table
MALFORMED_URDF = (
    "<robot name='x'><link name='a'/><joint name='j' type='revolute'>"
    "<parent link='a'/></joint></robot>"
)

BAD_FILES = {
    # case: (scenario text, words the error line must contain)
    "invalid-toml": ('name = "x"\nduration = \n', ["invalid TOML"]),
    "misspelled-key": (
        variant(("stiffness = 86.9", "stifness = 86.9")),
        ["environment.stifness", "did you mean 'stiffness'"],
    ),
    "misspelled-top-key": (
        PAPER_TOML.replace("duration = 20.0", "duraton = 0.3"),
        ["'duraton'", "did you mean 'duration'"],
    ),
    "wrong-type": (variant(("period = 20.0", 'period = "20"')), ["task.period", "number"]),
    "bool-for-number": (
        variant(("offset = 0.3", "offset = true")),
        ["task.force.offset", "number"],
    ),
    "nan": (variant(("stiffness = 86.9", "stiffness = nan")), ["environment.stiffness", "finite"]),
    "negative-stiffness": (
        variant(("stiffness = 86.9", "stiffness = -86.9")),
        ["environment.stiffness", "> 0"],
    ),
    "negative-duration": (PAPER_TOML.replace("duration = 20.0", "duration = -2.0"), ["duration"]),
    "zero-normal": (
        variant(("normal = [-1.0, 0.0, 0.0]", "normal = [0.0, 0.0, 0.0]")),
        ["surface.normal", "zero"],
    ),
    "unknown-robot": (
        variant(('model = "planar-2link"', 'model = "no-such-arm"')),
        ["robot.model", "'no-such-arm'", "planar-2link", "ur5"],
    ),
    "unknown-frame": (
        variant(('frame = "tip"', 'frame = "tool0"')),
        ["robot.frame", "'tool0'", "valid frames", "tip"],
    ),
    "unknown-controller": (
        variant(('type = "ttcaf"', 'type = "pid"')),
        ["controller.type", "'pid'", "ttcaf", "no-force", "sensor"],
    ),
    "unknown-estimator": (
        variant(('type = "fuzzy"', 'type = "kalman"')),
        ["estimator.type", "momentum"],
    ),
    "unknown-contact-model": (
        variant(('model = "spring"', 'model = "rubber"')),
        ["environment.model", "hunt-crossley"],
    ),
    "missing-urdf": (
        variant(('model = "planar-2link"', 'urdf = "missing.urdf"')),
        ["robot.urdf", "not found", "missing.urdf"],
    ),
    "malformed-urdf": (
        variant(('model = "planar-2link"', 'urdf = "bad.urdf"')),
        ["robot.urdf", "malformed URDF", "bad.urdf"],
    ),
    "unreachable-path": (
        variant(
            ("end = [1.2, 0.0, 0.0]", "end = [1.2, 0.0, -3.0]"),
            ("period = 20.0", "period = 1.0"),
            duration=0.6,
        ),
        ["unreachable", "t = "],
    ),
    "control-rate-zero": (
        variant(extra="[simulation]\ncontrol_rate = 0.0\n"),
        ["simulation.control_rate", "> 0"],
    ),
    "control-rate-negative": (
        variant(extra="[simulation]\ncontrol_rate = -100.0\n"),
        ["simulation.control_rate"],
    ),
    "too-stiff-for-step": (
        variant(("stiffness = 86.9", "stiffness = 1e9"), extra="[simulation]\nsubsteps = 1\n"),
        ["largest stable rk4 step", "substeps >="],
    ),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_scenario_file_exits_2(tmp_path, capsys, case):
    text, needles = BAD_FILES[case]
    (tmp_path / "bad.urdf").write_text(MALFORMED_URDF)
    p = write(tmp_path, text)
    out = tmp_path / "out"
    code, _, err = cli(capsys, "run", p, "--out", out, "--no-animation", "--quiet")
    assert code == 2, err
    line = assert_one_error(err, *needles)
    if case not in ("too-stiff-for-step",):
        assert str(p) in line, "a scenario error names the file"
    assert not (out / "metrics.json").exists()


def test_missing_scenario_file(tmp_path, capsys):
    code, _, err = cli(capsys, "run", tmp_path / "nope.toml", "--no-animation")
    assert code == 2
    assert_one_error(err, "not found", "nope.toml")


def test_paper_control_rate_zero(tmp_path, capsys):
    out = tmp_path / "out"
    for rate in ("0", "-5"):
        code, _, err = cli(capsys, "paper", "--control-rate", rate, "--out", out, "--no-animation")
        assert code == 2
        assert_one_error(err, "--control-rate", "> 0")
    assert not out.exists()


def test_paper_unknown_controller(tmp_path, capsys):
    code, _, err = cli(capsys, "paper", "--controller", "pid", "--out", tmp_path / "o")
    assert code == 2
    assert_one_error(err, "'pid'", "ttcaf")


def test_out_is_an_existing_file(tmp_path, capsys):
    f = tmp_path / "taken"
    f.write_text("not a folder")
    p = write(tmp_path, variant())
    for argv in (["run", p], ["paper"], ["compare", p]):
        code, _, err = cli(capsys, *argv, "--out", f, "--no-animation", "--quiet")
        assert code == 2, argv
        assert_one_error(err, "--out", "not a folder")
    assert f.read_text() == "not a folder"


def test_usage_errors_are_one_line(capsys):
    for argv in (
        ["run"],
        ["nosuchcommand"],
        ["paper", "--bogus"],
        ["paper", "--control-rate", "x"],
    ):
        code, _, err = cli(capsys, *argv)
        assert code == 2, argv
        assert_one_error(err)


# -------------------------------------------------------------- divergence
def test_diverged_run_exits_3_and_says_when(tmp_path, capsys):
    p = diverging_scenario(tmp_path)
    code, _, err = cli(capsys, "run", p, "--out", tmp_path / "o", "--no-animation", "--quiet")
    assert code == 3
    assert_one_error(err, "diverged", "t = ")


def test_failed_run_keeps_the_previous_result(tmp_path, capsys):
    """A diverged run into a folder holding a good metrics.json leaves it byte-identical."""
    out = tmp_path / "out"
    good = write(tmp_path, variant(duration=0.5), "good.toml")
    code, stdout, err = cli(capsys, "run", good, "--out", out, "--no-animation", "--quiet")
    assert code == 0, err
    before = (out / "metrics.json").read_bytes()
    m = json.loads(before)
    for key in (
        "controller",
        "estimator",
        "force_error_peak_pct",
        "force_error_rms_pct",
        "force_estimate_rms_error",
        "position_error_peak",
        "window",
        "duration",
        "control_rate",
        "wall_time_s",
        "real_time_factor",
    ):
        assert key in m, key
    assert m["duration"] == 0.5 and m["controller"] == "ttcaf"
    listing = sorted(p.name for p in out.iterdir())

    code, _, err = cli(
        capsys, "run", diverging_scenario(tmp_path), "--out", out, "--no-animation", "--quiet"
    )
    assert code == 3
    assert_one_error(err, "diverged")
    assert (out / "metrics.json").read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == listing  # no staging folder left

    # bad input into the same folder: same guarantee
    code, _, err = cli(capsys, "run", write(tmp_path, "x = \n", "broken.toml"), "--out", out)
    assert code == 2
    assert (out / "metrics.json").read_bytes() == before


def test_failed_run_into_fresh_folder_leaves_no_metrics(tmp_path, capsys):
    out = tmp_path / "fresh"
    code, _, err = cli(
        capsys, "run", diverging_scenario(tmp_path), "--out", out, "--no-animation", "--quiet"
    )
    assert code == 3
    assert not (out / "metrics.json").exists()
    if out.exists():
        assert not [p for p in out.rglob("metrics.json")]


# ------------------------------------------------------------ inspection
def test_robots(capsys):
    code, out, err = cli(capsys, "robots")
    assert code == 0, err
    for name in ("planar-2link", "ur5", "panda"):
        assert name in out
    assert "tool0" in out and "panda_hand_tcp" in out


def test_frames_by_name(capsys):
    code, out, err = cli(capsys, "frames", "planar-2link")
    assert code == 0, err
    assert "tip" in out.split("frames:")[1]
    assert "joint1" in out


def test_frames_of_a_urdf_path(tmp_path, capsys):
    urdf = tmp_path / "my_arm.urdf"
    urdf.write_text((bundled_urdf_dir() / "planar_2link.urdf").read_text())
    code, out, err = cli(capsys, "frames", urdf)
    assert code == 0, err
    assert "my_arm" in out
    assert "  tip " in out.split("frames:")[1]


def test_frames_of_an_erd_urdf_with_package_dir(capsys):
    from ttcaf_pin.robot import load_robot

    ur5 = load_robot("ur5")
    argv = ["frames", ur5.urdf_path]
    for d in ur5.package_dirs:
        argv += ["--package-dir", d]
    code, out, err = cli(capsys, *argv)
    assert code == 0, err
    assert "tool0" in out and "shoulder_pan_joint" in out


def test_frames_errors(tmp_path, capsys):
    code, _, err = cli(capsys, "frames", "no-such-arm")
    assert code == 2
    assert_one_error(err, "unknown robot", "planar-2link")
    code, _, err = cli(capsys, "frames", tmp_path / "gone.urdf")
    assert code == 2
    assert_one_error(err, "not found")
    (tmp_path / "bad.urdf").write_text(MALFORMED_URDF)
    code, _, err = cli(capsys, "frames", tmp_path / "bad.urdf")
    assert code == 2
    assert_one_error(err, "malformed URDF")


# -------------------------------------------------- through a real process
def test_subprocess_robots():
    r = run_subprocess("robots")
    assert r.returncode == 0, r.stderr
    assert "planar-2link" in r.stdout and "ur5" in r.stdout and "panda" in r.stdout
    assert r.stderr == ""


@pytest.mark.parametrize("case", ["invalid-toml", "malformed-urdf", "unknown-robot", "nan"])
def test_subprocess_bad_input(tmp_path, case):
    text, needles = BAD_FILES[case]
    (tmp_path / "bad.urdf").write_text(MALFORMED_URDF)
    p = write(tmp_path, text)
    r = run_subprocess("run", p, "--out", tmp_path / "out", "--no-animation", "--quiet")
    assert r.returncode == 2, r.stderr
    # nothing else on stderr: not even urdfdom's console messages
    assert_one_error(r.stderr, *needles)


def test_subprocess_paper_control_rate_zero(tmp_path):
    r = run_subprocess("paper", "--control-rate", "0", "--out", tmp_path / "o")
    assert r.returncode == 2
    assert_one_error(r.stderr, "--control-rate")


def test_subprocess_diverged(tmp_path):
    p = diverging_scenario(tmp_path)
    r = run_subprocess("run", p, "--out", tmp_path / "o", "--no-animation", "--quiet")
    assert r.returncode == 3, r.stderr
    assert_one_error(r.stderr, "diverged", "t = ")
    assert not (tmp_path / "o" / "metrics.json").exists()
