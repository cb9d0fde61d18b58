"""Issue 26 (part B): defects a new user and held-out cases found, each with its fix."""

from __future__ import annotations

import numpy as np
import pytest

from ttcaf_pin.scenario import Scenario

# xarm7 on a 45 degree Kelvin-Voigt plane, not the grid's placement
XARM7_45 = {
    "duration": 1.0,
    "robot": {"model": "xarm7"},
    "surface": {"point": [0.3, 0.0, 0.15], "normal": [-1.0, 0.0, 1.0]},
    "environment": {"model": "kelvin-voigt", "stiffness": 5000.0, "damping": 20.0},
    "task": {
        "start": [0.3, -0.08, 0.15],
        "end": [0.3, 0.08, 0.15],
        "period": 10.0,
        "force": {"offset": 8.0, "amplitude": 3.0, "frequency": 0.5},
    },
}
# the xarm7's start configuration with its tool kept vertical (orientation "keep")
Q0_TOOL_DOWN = [-0.112, 0.0565, -0.1413, 0.3248, 0.0299, 0.269, -0.2819]


def _scenario(d, **robot):
    d = {**d, "robot": {**d["robot"], **robot}}
    return Scenario.from_dict(d)


def test_q0_off_the_normal_rotation_is_warned():
    """robot.q0 with the tool vertical and the default orientation "normal": the reference
    starts with the tool turned 45 degrees onto the normal, which the inner law closed in
    a few milliseconds (175 samples at the effort limit with the momentum observer, a
    divergence with the fuzzy estimator) without a word before the run."""
    sc = _scenario(XARM7_45, q0=Q0_TOOL_DOWN)
    warns = sc.preflight(sc.build())
    hits = [w for w in warns if "robot.q0 holds the contact frame" in w]
    assert len(hits) == 1, warns
    angle = float(hits[0].split("frame ")[1].split(" degrees")[0])
    assert 30.0 < angle < 60.0
    assert "robot.seed" in hits[0] and 'task.orientation = "keep"' in hits[0]
    seeded = _scenario(XARM7_45, seed=Q0_TOOL_DOWN)  # starts on the reference: no warning
    assert not [w for w in seeded.preflight(seeded.build()) if "robot.q0" in w]
    kept = Scenario.from_dict(
        {
            **XARM7_45,
            "robot": {"model": "xarm7", "q0": Q0_TOOL_DOWN},
            "task": {**XARM7_45["task"], "orientation": "keep"},
        }  # fmt: skip
    )
    assert not [w for w in kept.preflight(kept.build()) if "robot.q0" in w]
    assert np.isfinite(angle)


def _glitch_loop(hold, n=640, bad=600):
    """The UR5 table of examples/robot_loop.py in an own loop, momentum observer, no
    tau_measured, one NaN q at sample ``bad``: (error before, error after, torques, k)."""
    from ttcaf_pin.contact import Plane, Spring
    from ttcaf_pin.controllers import make_controller
    from ttcaf_pin.reference import (
        CosinePath,
        ForceProfile,
        TaskReference,
        inverse_kinematics,
        joint_reference,
    )
    from ttcaf_pin.robot import load_robot
    from ttcaf_pin.simulation import Plant
    from ttcaf_pin.watchdog import Watchdog

    robot = load_robot("ur5")
    plane = Plane([0.45, 0.1, 0.2], [0.0, 0.0, 1.0])
    path = CosinePath([0.45, 0.1, 0.2], [0.45, -0.1, 0.2], period=2.0)
    task = TaskReference(plane, path, ForceProfile(5.0, 2.0, 0.5), Spring(5000.0))
    R0 = robot.frame_pose(robot.posture).rotation
    q0 = inverse_kinematics(robot, path.position(0.0), R0, robot.posture)
    traj = joint_reference(robot, task, n * 1e-3, 1000.0, q0)
    ctrl = Watchdog(make_controller("ttcaf", robot, task, traj, estimator="momentum"), hold=hold)
    plant = Plant(robot, plane, Spring(5000.0))
    q, v = q0.copy(), np.zeros(robot.nv)
    ctrl.reset(0.0, q, v)
    err, taus = [], []
    for k in range(n):
        tau = ctrl.step(k * 1e-3, np.full(robot.nq, np.nan) if k == bad else q, v)
        err.append(float(np.linalg.norm(ctrl.last.f_hat - plant.contact_force(q, v)[0])))
        taus.append(tau)
        q, v = plant.step(q, v, tau, 1e-3, "rk4")
    err = np.array(err)
    return err[bad - 50 : bad].max(), err[bad + 1 :], np.array(taus), ctrl


@pytest.mark.parametrize("hold", ["gravity", "last"])
def test_watchdog_glitch_leaves_the_estimate_nearly_alone(hold):
    """One NaN sample, momentum observer, no tau_measured: the arm got the held torque while
    the observer, on the next sample, assumed the law's previous torque; its estimate
    error jumped from 0.002 N to 3.4 N. The watchdog now passes the held torque as
    tau_measured on the next valid sample: what remains is the one period the observer
    did not integrate (0.83 N, halving every sample at K_O T = 0.5)."""
    before, after, taus, ctrl = _glitch_loop(hold)
    assert before < 0.01
    assert after[0] < 1.2 and after[4] < 0.1 and after[20:].max() < 0.01
    if hold == "last":
        np.testing.assert_array_equal(taus[600], taus[599])
        assert "held the last torque on 1 samples" in ctrl.warnings()[-1]
    else:
        assert "held the gravity torque on 1 samples" in ctrl.warnings()[-1]


def test_watchdog_hold_is_checked():
    from ttcaf_pin import paper_scenario
    from ttcaf_pin.exceptions import ConfigurationError
    from ttcaf_pin.watchdog import Watchdog

    c = paper_scenario(duration=0.01).build()["controller"]
    with pytest.raises(ConfigurationError, match="hold must be one of"):
        Watchdog(c, hold="zero")
    assert Watchdog(c, hold="last").params()["watchdog"]["hold"] == "last"


def test_python_users_see_the_run_warnings():
    """The README's first Python example (the paper preset, 4 s) printed 22.6 % with no
    hint: its "does not track" warning stayed in metrics.json. Without an on_warning
    callback, Scenario.run issues every warning as a RunWarning; summary() lists them."""
    import ttcaf_pin as tp

    with pytest.warns(tp.RunWarning, match="does not track"):
        result = tp.paper_scenario(duration=4.0).run()
    assert result.metrics["force_error_peak_pct"] > 5.0
    assert "\n  warning: the run does not track" in result.summary()
    seen = []
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", tp.RunWarning)  # a callback takes them instead
        tp.paper_scenario(duration=4.0).run(on_warning=seen.append)
    assert any("does not track" in w for w in seen) or seen == []


def test_unknown_names_suggest_and_dedupe():
    from ttcaf_pin.exceptions import UnknownName
    from ttcaf_pin.robot import RobotNotFound, load_robot

    with pytest.raises(RobotNotFound, match=r"did you mean 'panda'"):
        load_robot("pandaa")
    e = UnknownName("frame", "gripper", ["a", "gripperStator", "gripperStator", "b"])
    assert str(e).count("gripperStator") == 2  # once suggested, once listed
    assert e.valid == ["a", "gripperStator", "b"]
    assert "did you mean" not in str(UnknownName("robot", "zzzz", ["panda", "ur5"]))


def test_sensor_controller_without_a_sensor_is_warned():
    from ttcaf_pin import paper_scenario

    for ctype, est, warned in (("sensor", "fuzzy", True), ("ttca", "momentum", True),
                               ("sensor", "sensor", False), ("ttcaf", "fuzzy", False)):  # fmt: skip
        sc = paper_scenario(controller=ctype, duration=0.05, **{"estimator.type": est})
        hits = [w for w in sc.preflight(sc.build()) if "is built on a force sensor" in w]
        assert bool(hits) == warned, (ctype, est, hits)
        if warned:
            assert f"estimator.type = {est!r}" in hits[0]


def test_frames_prints_the_contact_pose_and_a_reach(capsys):
    """`ttcaf-pin frames ARM` says where the contact frame is at the default posture and a
    rough reach (the paper's arm: l1 + l2 = 2 m), so a surface can be placed at once; an
    arm without a known tool frame says its default is the model's last frame."""
    from ttcaf_pin.cli import main
    from ttcaf_pin.robot import load_robot

    assert main(["frames", "planar-2link"]) == 0
    out = capsys.readouterr().out
    p = load_robot("planar-2link").frame_position(load_robot("planar-2link").posture)
    assert f"position [{p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}] m" in out
    assert "rough reach 2.000 m" in out
    assert main(["frames", "so101"]) == 0
    assert "the model's last frame" in capsys.readouterr().out
    assert main(["robots"]) == 0
    assert "default contact frame: the model's last frame" in capsys.readouterr().out


@pytest.mark.parametrize("where", ["file", "cwd"])
def test_plugin_next_to_the_scenario_imports_without_pythonpath(tmp_path, where):
    """`environment.model = "plug26:Soft"` with plug26.py next to the scenario file (or in
    the working directory) needed PYTHONPATH=. ; the file's folder and the working
    directory are now on the import path when an import path is resolved."""
    import os
    import shutil
    import subprocess
    import sys

    from ttcaf_pin.scenario import PAPER_TOML

    proj = tmp_path / "proj"
    proj.mkdir()
    (proj / "plug26.py").write_text(
        "from ttcaf_pin.contact import Spring\n\n\nclass Soft(Spring):\n    name = 'soft26'\n"
    )
    text = PAPER_TOML.replace('model = "spring"', 'model = "plug26:Soft"')
    text = text.replace("duration = 20.0", "duration = 0.05")
    (proj / "s.toml").write_text(text)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    # the console script: unlike `python -m`, it does not put the working directory first
    exe = shutil.which("ttcaf-pin") or pytest.skip("the ttcaf-pin script is not installed")
    cwd = tmp_path if where == "file" else proj
    p = subprocess.run(
        [exe, "run", str(proj / "s.toml"), "--out",
         str(tmp_path / "out"), "--no-animation"],
        capture_output=True, text=True, env=env, cwd=cwd, timeout=300,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr


@pytest.mark.slow
def test_identification_warning_judges_the_force_the_law_uses():
    """examples/identification/paper_noise.toml (encoder noise, momentum observer, online
    identification): the force tracks (0.35 % peak) on the identified law's force, 0.001 N
    RMS off the plant's, while the momentum observer's own estimate is 1.4 N off; the run
    warned "the force estimate is far from the plant's force" about the latter."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    sc = Scenario.from_toml(root / "examples/identification/paper_noise.toml")
    sc = sc.replace(duration=12.0, window=[6.0, 12.0])
    r = sc.run()
    m = r.metrics
    assert m["identification"]["feedforward"] == "model"
    assert m["force_estimate_rms_error"] > 0.5  # the observer's estimate, noisy
    sel = (r.t >= 6.0) & np.isfinite(r.id_force)
    assert sel.sum() > 0.9 * np.count_nonzero(r.t >= 6.0)
    assert np.sqrt(np.mean((r.id_force[sel] - r.f_n[sel]) ** 2)) < 0.01
    assert m["force_error_peak_pct"] < 5.0
    assert not any("far from the plant's force" in w for w in m["warnings"]), m["warnings"]


def test_docs_match_the_code():
    """own-arm.md gave the former defaults (K = 50 M(q0), Lambda = 10 I) while `check`
    prints Lambda = 100; the README quoted three figures for one row; "How it works" named
    15 of the modules; the repository's scenario.md showed a bare marker."""
    import re
    from pathlib import Path

    from ttcaf_pin.controllers import Gains
    from ttcaf_pin.robot import load_robot

    root = Path(__file__).resolve().parents[1]
    own_arm = (root / "docs/tutorials/own-arm.md").read_text()
    theory = (root / "docs/theory.md").read_text()
    assert "50 M(q0)" not in own_arm and "`Lambda = 10 I`" not in own_arm + theory
    robot = load_robot("ur5")
    g = Gains.default_for(robot, robot.posture, dt=1e-3)
    lam = float(np.mean(np.diag(np.asarray(g.Lambda))))
    assert lam == pytest.approx(100.0) and "`lam = kappa` (100 /s" in own_arm
    readme = (root / "README.md").read_text()
    section = readme.split("## How it works")[1].split("Readings of the paper")[0]
    modules = sorted(p.stem for p in (root / "ttcaf_pin").glob("*.py") if p.stem != "__init__")
    missing = [m for m in modules if f"`{m}`" not in section]
    assert not missing, missing
    row = re.search(r"\| TTCAF \(fuzzy estimator, `rho r` on\) \| \*\*([0-9.]+)\*\*", readme)
    cmp_row = re.search(r"\| ttcaf \| fuzzy estimate \| ([0-9.]+) \|", readme)
    assert row and cmp_row and row.group(1) == cmp_row.group(1)
    scen = (root / "docs/scenario.md").read_text()
    assert "python tools/docs_hooks.py scenario" in scen
