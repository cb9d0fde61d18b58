"""Fail fast, fail clearly, never lose a result: bad inputs found before a run starts.

Each case of the table runs ``ttcaf-pin`` (in this process through
:func:`ttcaf_pin.cli.main`, as tests/test_cli.py does, and a few through
``python -m ttcaf_pin.cli``) and checks the exit code and the first line on
stderr (SPEC section 9: 0 success, 2 bad input with one ``error: ...`` line, 3
diverged). Runs are a few tenths of a second of the paper preset, without
figures, so that the whole file stays quick.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_cli import write  # one helper for both CLI test files

from ttcaf_pin import preflight
from ttcaf_pin.cli import main
from ttcaf_pin.robot import bundled_urdf_dir
from ttcaf_pin.scenario import PAPER_TOML

ROOT = Path(__file__).resolve().parents[1]


def variant(*subs: tuple[str, str], duration: float = 0.3, extra: str = "") -> str:
    text = PAPER_TOML.replace("duration = 20.0", f"duration = {duration!r}")
    for old, new in subs:
        assert text.count(old) == 1, f"test bug: {old!r} not found exactly once"
        text = text.replace(old, new)
    return text + extra


def cli(capsys, *argv, env=None) -> tuple[int, str, str]:
    """``ttcaf-pin ARGV`` in this process (as tests/test_cli.py does): exit code, stdout, stderr."""
    saved = {k: os.environ.get(k) for k in (env or {})}
    os.environ.update(env or {})
    try:
        code = main([str(a) for a in argv])
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    out, err = capsys.readouterr()
    return code, out, err


def run_subprocess(*argv) -> tuple[int, str, str]:
    """``python -m ttcaf_pin.cli ARGV`` in a real process."""
    env = {k: v for k, v in os.environ.items() if k != "TTCAF_DEBUG"}
    r = subprocess.run(
        [sys.executable, "-m", "ttcaf_pin.cli", *map(str, argv)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    return r.returncode, r.stdout, r.stderr


def first_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines, "nothing on stderr"
    assert "Traceback" not in err, err
    return lines[0]


def one_error(err: str, *needles: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one line on stderr, got:\n{err}"
    line = first_line(err)
    assert line.startswith("error: "), line
    for n in needles:
        assert n in line, f"{n!r} not in {line!r}"
    return line


# ------------------------------------------------------------------ --out
def test_out_under_a_file_or_in_proc_is_refused_before_anything_runs(tmp_path, capsys):
    f = tmp_path / "taken"
    f.write_text("a file")
    sc = write(tmp_path, variant())
    sweep = write(tmp_path, 'base = "paper"\n[axes]\n"simulation.seed" = [1]\n', "s.toml")
    cases = [
        (["run", sc], f / "sub", ["is not writable", "is a file, not a folder"]),
        (["paper"], "/proc/ttcaf-out", ["is not writable", "/proc", "virtual file system"]),
        (["compare", sc], f / "sub", ["is not writable"]),
        (["sweep", sweep], "/proc/ttcaf-out", ["is not writable", "/proc"]),
        (["paper"], f, ["exists and is not a folder"]),
    ]
    for argv, out, needles in cases:
        t0 = time.perf_counter()
        code, _, err = cli(
            capsys, *argv, "--out", out, *(["--no-animation"] * (argv[0] != "sweep"))
        )
        assert code == 2, (argv, err)
        one_error(err, "--out", *needles)
        assert time.perf_counter() - t0 < 20.0  # refused before the simulation
    assert f.read_text() == "a file"
    code, _, err = run_subprocess("paper", "--out", "/proc/ttcaf-out", "--quiet")  # a real shell
    assert code == 2
    one_error(err, "--out /proc/ttcaf-out is not writable")


def test_out_read_only_is_refused_before_anything_runs():
    """A read-only folder. Root writes anywhere, so as root the CLI drops to user
    nobody once Python and the package are loaded."""
    import shutil
    import tempfile

    base = Path(tempfile.mkdtemp(prefix="ttcaf-ro-"))
    try:
        base.chmod(0o755)
        ro = base / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        code = (
            "import sys, gettext, locale, ttcaf_pin.cli as c, ttcaf_pin.scenario\n"
            "c.build_parser().parse_args(sys.argv[1:])\n"  # its lazy imports, as root
        )
        if os.geteuid() == 0:
            code += "import os; os.setgid(65534); os.setuid(65534)\n"
        code += "sys.exit(c.main(sys.argv[1:]))"
        r = subprocess.run(
            [sys.executable, "-c", code, "paper", "--out", str(ro / "out"), "--no-animation"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert r.returncode == 2, r.stderr
        one_error(r.stderr, "--out", "not writable", "ermission denied")
        assert list(ro.iterdir()) == []
    finally:
        shutil.rmtree(base, ignore_errors=True)


# ------------------------------------------------------------------ memory, time, progress
def test_huge_duration_is_refused_with_the_limit_and_how_to_lower_it(tmp_path, capsys):
    p = write(tmp_path, PAPER_TOML.replace("duration = 20.0", "duration = 1.0e9"))
    t0 = time.perf_counter()
    code, _, err = cli(
        capsys, "run", p, "--out", tmp_path / "o", "--no-animation", "--no-figures", "--quiet"
    )
    assert code == 2, err
    line = one_error(err, "key 'duration'", "TiB of memory", "above the limit of")
    assert "shorten duration or lower simulation.control_rate" in line
    assert time.perf_counter() - t0 < 20.0
    assert not (tmp_path / "o").exists()


def test_huge_control_rate_is_refused_and_log_every_is_suggested(tmp_path, capsys):
    code, _, err = cli(
        capsys,
        "paper",
        "--control-rate",
        "1e6",
        "--out",
        tmp_path / "o",
        "--quiet",
        env={"TTCAF_MEMORY_LIMIT_MB": "4000"},
    )
    assert code == 2, err
    line = one_error(err, "2e+07 control samples", "TTCAF_MEMORY_LIMIT_MB=4000")
    assert "simulation.log_every = " in line


def test_huge_sweep_is_refused_before_validating_its_variants(tmp_path, capsys):
    p = write(
        tmp_path,
        'base = "paper"\n[axes]\n"simulation.seed" = { range = [0, 100000] }\n',
        "big.toml",
    )
    code, _, err = cli(capsys, "sweep", p, "--out", tmp_path / "o", "--quiet")
    assert code == 2, err
    one_error(err, "100,000 variants", "above the limit of 10,000", "--max-variants")


def test_progress_flag_shows_planning_progress_off_a_terminal(tmp_path, capsys):
    code, _, err = cli(
        capsys,
        "run",
        write(tmp_path, variant(duration=0.05)),
        "--out",
        tmp_path / "o",
        "--no-animation",
        "--no-figures",
        "--progress",
    )
    assert code == 0, err
    assert "planning" in err
    code, _, err = cli(
        capsys,
        "run",
        write(tmp_path, variant(duration=0.05)),
        "--out",
        tmp_path / "q",
        "--no-animation",
        "--no-figures",
    )
    # only warnings (the 0.05 s run does not track yet), no progress bar
    noise = [ln for ln in err.splitlines() if not ln.startswith("warning: ")]
    assert code == 0 and noise == [], "no progress output off a terminal by default"


def test_memory_estimate_covers_a_real_log():
    """The estimate is not below what the log's arrays really take (oracle: nbytes)."""
    from ttcaf_pin.scenario import paper_scenario

    sc = paper_scenario(duration=0.5)
    r = sc.run()
    est = preflight.estimate_run(0.5, 1000.0, r.robot.nq, r.robot.nv)
    real = sum(getattr(r, k).nbytes for k in r.LOG_KEYS)
    assert est.log_samples == len(r.t) == 501
    assert real <= est.log_bytes <= 4.0 * real


def test_log_every_decimates_the_log_and_keeps_the_loop():
    from ttcaf_pin.scenario import paper_scenario

    full = paper_scenario(duration=0.5).run()
    dec = paper_scenario(duration=0.5, **{"simulation.log_every": 10}).run()
    assert len(dec.t) == 51 and dec.t[-1] == pytest.approx(0.5)
    # the same closed loop, sampled: every 10th sample of the full log
    assert abs(dec.f_n - full.f_n[::10]).max() < 1e-12
    assert dec.metrics["log_every"] == 10


def test_time_estimate_is_within_a_factor_of_three_of_the_planning():
    from ttcaf_pin.reference import plan_joint_reference
    from ttcaf_pin.scenario import Scenario

    sc = Scenario.from_toml(ROOT / "examples" / "ur5_table.toml").replace(duration=0.5)
    b = sc.build()
    t0 = time.process_time()  # CPU time: what the estimate is in
    plan_joint_reference(b["robot"], b["task"], 0.5, 1000.0, b["q0"])
    measured = time.process_time() - t0
    est, _ = preflight.estimate_seconds(b["robot"], 501)
    assert measured / 3.0 < est < 3.0 * measured, (est, measured)


# ------------------------------------------------------------------ compare, output folders
def test_compare_records_a_diverged_row_and_goes_on(tmp_path, capsys):
    # k_f = 1e6: the force loops of ttc, ttca, spr and ttcaf-fb run away; ttcaf has none
    p = write(tmp_path, variant(('type = "ttcaf"', 'type = "ttcaf"\nk_f = 1e6'), duration=0.3))
    out = tmp_path / "cmp"
    code, stdout, err = cli(
        capsys, "compare", p, "--out", out, "--no-animation", "--no-figures", "--quiet"
    )
    assert code == 0, err
    line = first_line(err)
    from ttcaf_pin.compare import COMPARE_ROWS

    looped = [r for r in COMPARE_ROWS if r in ("ttc", "ttca", "spr", "ttcaf-fb", "ttca+id")]
    assert line.startswith(f"warning: {len(looped)} of {len(COMPARE_ROWS)} rows failed"), line
    # each looped row diverges, or the stability check refuses it before it runs
    assert "ttc: simulation diverged at t = " in line or "ttc: gain controller.k_f" in line, line
    data = json.loads((out / "compare.json").read_text())
    assert list(data) == list(COMPARE_ROWS)
    assert all(data[r]["status"] in ("diverged", "error") for r in looped)
    assert data["ttc"]["status"] in ("diverged", "error")
    assert "force_error_peak_pct" in data["ttcaf"] and "force_error_peak_pct" in data["sensor"]
    md = (out / "compare.md").read_text()
    assert "diverged at t = " in md or "refused" in md


def test_an_output_folder_holds_one_runs_files(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    sc = write(tmp_path, variant(duration=0.05))
    code, _, err = cli(capsys, "run", sc, "--out", out, "--quiet", "--no-figures")
    assert code == 0, err
    assert (out / "animation.html").is_file()
    code, _, err = cli(capsys, "run", sc, "--out", out, "--quiet", "--no-animation", "--no-figures")
    assert code == 0, err
    names = sorted(p.name for p in out.iterdir())
    assert "animation.html" not in names, "stale file of the earlier run"
    assert {"metrics.json", "log.npz", "notes.txt"} <= set(names)
    assert (out / "notes.txt").read_text() == "mine", "a user's file is never removed"
    assert "animation_bytes" not in json.loads((out / "metrics.json").read_text())


# ------------------------------------------------------------------ robots
def _arm(tmp_path, urdf: str, frame: str = "tip") -> Path:
    (tmp_path / "arm.urdf").write_text(urdf)
    return write(
        tmp_path,
        variant(('model = "planar-2link"', 'urdf = "arm.urdf"'), ('"tip"', f'"{frame}"')),
    )


LINK = (
    "<link name='{n}'><inertial><mass value='1'/><origin xyz='0 0 0.5'/>"
    "<inertia ixx='0.01' iyy='0.01' izz='0.01' ixy='0' ixz='0' iyz='0'/></inertial></link>"
)
JOINT = (
    "<joint name='{n}' type='{t}'><parent link='{p}'/><child link='{c}'/>"
    "<origin xyz='0 0 1'/><axis xyz='0 1 0'/>"
    "<limit lower='-3' upper='3' effort='100' velocity='5'/></joint>"
)


def test_locked_joints_error_names_its_key(tmp_path, capsys):
    p = write(tmp_path, variant(('frame = "tip"', 'frame = "tip"\nlocked_joints = ["nope"]')))
    code, _, err = cli(
        capsys, "run", p, "--out", tmp_path / "o", "--no-animation", "--no-figures", "--quiet"
    )
    assert code == 2
    one_error(err, "key 'robot.locked_joints'", "unknown joint 'nope'", "joint1, joint2")


def test_urdf_with_a_joint_loop(tmp_path, capsys):
    links = "".join(LINK.format(n=n) for n in ("base", "l1", "l2", "l3", "l4"))
    joints = "".join(
        JOINT.format(n=n, t="revolute", p=p, c=c)
        for n, p, c in (
            ("j1", "base", "l1"),
            ("j2", "l1", "l2"),
            ("j3", "l2", "l4"),
            ("j4", "base", "l3"),
            ("j5", "l3", "l4"),
        )  # fmt: skip
    )
    p = _arm(tmp_path, f"<robot name='loop'>{links}{joints}</robot>", frame="l4")
    code, _, err = cli(
        capsys, "run", p, "--out", tmp_path / "o", "--no-animation", "--no-figures", "--quiet"
    )
    assert code == 2
    one_error(err, "robot.urdf", "joint loop at link 'l4'", "'j3'", "'j5'")


def test_urdf_with_no_movable_joint(tmp_path, capsys):
    links = "".join(LINK.format(n=n) for n in ("base", "l1", "tip"))
    joints = JOINT.format(n="j1", t="fixed", p="base", c="l1") + JOINT.format(
        n="j2", t="fixed", p="l1", c="tip"
    )
    p = _arm(tmp_path, f"<robot name='stiff'>{links}{joints}</robot>")
    code, _, err = cli(
        capsys, "run", p, "--out", tmp_path / "o", "--no-animation", "--no-figures", "--quiet"
    )
    assert code == 2
    one_error(err, "robot.urdf", "no movable joint between the root and frame 'tip'")


def test_urdf_with_missing_meshes_warns_naming_them(tmp_path, capsys):
    urdf = (bundled_urdf_dir() / "planar_2link.urdf").read_text()
    cyl = '<geometry><cylinder radius="0.025" length="1.0"/></geometry>'
    assert urdf.count(cyl) == 1
    urdf = urdf.replace(cyl, '<geometry><mesh filename="meshes/link1.stl"/></geometry>')
    urdf = urdf.replace(
        '<geometry><sphere radius="0.05"/></geometry>',
        '<geometry><mesh filename="package://arm_description/meshes/elbow.dae"/></geometry>',
        1,
    )
    p = _arm(tmp_path, urdf)
    out = tmp_path / "o"
    code, _, err = cli(capsys, "run", p, "--out", out, "--no-animation", "--no-figures", "--quiet")
    assert code == 0, err
    line = first_line(err)
    assert line.startswith("warning: 2 mesh file(s) of arm not found"), line
    assert "meshes/link1.stl" in line and "package://arm_description/meshes/elbow.dae" in line
    assert any("meshes/link1.stl" in w for w in json.loads((out / "metrics.json").read_text())[
        "warnings"])  # fmt: skip


# ------------------------------------------------------------------ geometry warnings
GEOMETRY = {
    "path-off-surface": (
        (
            ("start = [1.2, 0.0, 1.0]", "start = [1.05, 0.0, 1.0]"),
            ("end = [1.2, 0.0, 0.0]", "end = [1.05, 0.0, 0.0]"),
        ),  # fmt: skip
        "warning: no contact along the path: it runs 15 cm",
    ),
    "normal-away": (
        (("normal = [-1.0, 0.0, 0.0]", "normal = [1.0, 0.0, 0.0]"),),
        "warning: the surface normal [1.0, 0.0, 0.0] points away from the arm: at the start, "
        "2 of its 2 joints",
    ),
    "too-stiff": (
        (("stiffness = 86.9", "stiffness = 1e9"),),
        "warning: contact too stiff for the control step: stiffness 1e+09 N/m",
    ),
}


@pytest.mark.parametrize("case", list(GEOMETRY))
def test_geometry_warnings_before_the_run_and_in_metrics(tmp_path, case, capsys):
    subs, start = GEOMETRY[case]
    p = write(tmp_path, variant(*subs, duration=0.05))
    out = tmp_path / "o"
    code, _, err = cli(capsys, "run", p, "--out", out, "--no-animation", "--no-figures", "--quiet")
    line = first_line(err)
    assert line.startswith(start), line
    if case == "too-stiff" and code == 2:
        # the sampled-loop check then refuses the run, naming the stiffness (no gain
        # can hold it at this rate); the warning came first
        last = err.strip().splitlines()[-1]
        assert last.startswith("error: setting environment.stiffness refused"), err
        return
    assert code == 0, err
    warnings = json.loads((out / "metrics.json").read_text())["warnings"]
    assert [f"warning: {w}" for w in warnings][0] == line


def test_the_shipped_examples_give_no_warning():
    from ttcaf_pin.scenario import Scenario, paper_scenario

    for sc in (paper_scenario(), Scenario.from_toml(ROOT / "examples" / "ur5_table.toml")):
        sc = sc.replace(duration=0.2)
        assert sc.preflight(sc.build()) == []


# ------------------------------------------------------------------ usage
def test_usage_errors_are_plain_text(capsys):
    for argv, prog in (
        ([], "ttcaf-pin"),
        (["run"], "ttcaf-pin run"),
        (["paper", "--x"], "ttcaf-pin"),
        (["run", "a.toml", "--control-rate", "x"], "ttcaf-pin"),
    ):
        code, _, err = cli(capsys, *argv)
        assert code == 2
        line = one_error(err)
        assert line.endswith(f"(see: {prog} --help)"), line
        assert "ttcaf-pin ttcaf-pin" not in line
    for argv in ([], ["run"], ["paper"], ["compare"], ["sweep"]):
        code, out, _ = cli(capsys, *argv, "--help")
        assert code == 0
        assert "``" not in out and ":class:" not in out and ":func:" not in out


# ------------------------------------------------------------------ outputs, Result
def test_publish_removes_only_files_an_earlier_run_listed(tmp_path):
    from ttcaf_pin.outputs import MANIFEST, publish, staging

    out = tmp_path / "out"
    with staging(out) as st:
        for n in ("metrics.json", "a.png", "animation.html"):
            (st / n).write_text(n)
        publish(st, out, "metrics.json")
    (out / "mine.png").write_text("user")
    (out / "sub").mkdir()
    with staging(out) as st:
        (st / "metrics.json").write_text("new")
        (st / "b.png").write_text("b")
        assert publish(st, out, "metrics.json") == ["b.png", "metrics.json"]
    assert sorted(p.name for p in out.iterdir()) == [
        MANIFEST, "b.png", "metrics.json", "mine.png", "sub"
    ]  # fmt: skip
    # a manifest never reaches outside its folder
    (tmp_path / "outside.txt").write_text("keep")
    (out / MANIFEST).write_text(json.dumps({"files": ["../outside.txt", "/etc/hosts", "b.png"]}))
    with staging(out) as st:
        (st / "metrics.json").write_text("newer")
        publish(st, out, "metrics.json")
    assert (tmp_path / "outside.txt").read_text() == "keep"
    assert not (out / "b.png").exists()


def test_result_leaves_the_callers_dicts_alone(tmp_path, monkeypatch):
    import copy

    from ttcaf_pin.scenario import paper_scenario
    from ttcaf_pin.simulation import Result

    r = paper_scenario(duration=0.05).run()
    extra = {"substeps": 1, "wall_time_s": 1.0, "real_time_factor": 1.0}
    log = {k: getattr(r, k) for k in Result.LOG_KEYS}
    Result("x", r.robot, r.plane, "c", "e", log, r.config, r.window, extra)
    assert extra == {"substeps": 1, "wall_time_s": 1.0, "real_time_factor": 1.0}
    before = copy.deepcopy(r.metrics)
    monkeypatch.setattr(Result, "animation_html", lambda self, fps=30.0: "<html></html>")
    info = r.save(tmp_path / "o", figures=False, animation=True)
    assert info["animation_bytes"] == 13
    assert r.metrics == before
    assert json.loads((tmp_path / "o" / "metrics.json").read_text())["animation_bytes"] == 13


def test_a_long_run_says_how_long_before_it_starts(tmp_path, capsys, monkeypatch):
    """The time notes come before planning and before simulating (here the estimate is
    forced long; its accuracy is test_time_estimate_is_within_a_factor_of_three...)."""
    monkeypatch.setattr(preflight, "estimate_seconds", lambda robot, n, sub=1: (600.0, 1200.0))
    code, _, err = cli(
        capsys, "run", write(tmp_path, variant(duration=0.05)), "--out", tmp_path / "o",
        "--no-animation", "--no-figures", "--quiet",
    )  # fmt: skip
    assert code == 0, err
    lines = err.splitlines()
    assert lines[0] == "note: planning the reference: 51 samples, about 10 min (rough)"
    assert lines[1].startswith("note: simulating 51 control steps x 1 plant substeps: about 20")
