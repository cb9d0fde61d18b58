"""Scenario keys of issue 23: [surface] shape, [task] path, [task.force] times/values,
and one clear `error:` line (exit 2) for each bad input."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ttcaf_pin.exceptions import ScenarioError
from ttcaf_pin.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]

BASE = {
    "duration": 1.0,
    "robot": {"model": "ur5", "frame": "tool0"},
    "environment": {"model": "spring", "stiffness": 2000.0},
    "controller": {"type": "ttcaf"},
    "estimator": {"type": "momentum"},
}
SPHERE = {"shape": "sphere", "center": [0.45, 0.1, 0.05], "radius": 0.15}
CIRCLE = {"path": "circle", "center": [0.45, 0.1, 0.2], "radius": 0.03, "period": 2.0,
          "force": {"offset": 5.0}}  # fmt: skip


def _sc(surface, task, **more):
    d = dict(BASE, surface=surface, task=task, **more)
    return Scenario.from_dict(d)


def _key_error(surface, task, key, match=None, build=True):
    with pytest.raises(ScenarioError) as ei:
        sc = _sc(surface, task)
        if build:
            sc.build()
    assert ei.value.key == key, (ei.value.key, str(ei.value))
    if match:
        assert match in str(ei.value)


def test_todays_plane_and_line_keys_still_work():
    sc = _sc({"point": [0.45, 0.1, 0.2], "normal": [0, 0, 1]},
             {"start": [0.45, 0.1, 0.2], "end": [0.45, -0.1, 0.2], "period": 10.0,
              "force": {"offset": 5.0, "amplitude": 2.0, "frequency": 0.5}})  # fmt: skip
    b = sc.build()
    assert type(b["task"].path).__name__ == "CosinePath" and b["task"].surface is None


def test_sphere_circle_reference_is_on_the_surface_along_the_local_normal():
    b = _sc(SPHERE, CIRCLE).build()
    task, sph = b["task"], b["plane"]
    ts = np.linspace(0.0, 1.0, 11)
    P = task.points(ts)
    d = task.belief.penetration_for(5.0)
    np.testing.assert_allclose(sph.signed_distances(P), -d, atol=1e-12)
    F = task.desired_forces(ts)
    np.testing.assert_allclose(F, -5.0 * sph.normals(P), atol=1e-12)
    # the planned contact frame follows the normal: its tool axis along -n
    traj, robot = b["trajectory"], b["robot"]
    for k in (0, 500, 1000):
        R = robot.frame_rotation(traj.q[k]) if hasattr(robot, "frame_rotation") else None
        if R is None:
            import pinocchio as pin

            pin.framesForwardKinematics(robot.model, robot.data, traj.q[k])
            R = robot.data.oMf[robot.frame_id].rotation
        axis = R @ robot.tool_axis
        np.testing.assert_allclose(axis, -sph.normal_at(traj.p[k]), atol=1e-6)


def test_piecewise_linear_force_key():
    task = dict(CIRCLE, force={"times": [0.0, 0.5, 1.0], "values": [2.0, 6.0, 6.0]})
    b = _sc(SPHERE, task).build()
    assert b["task"].force.value(0.25) == pytest.approx(4.0)


def test_bad_inputs_name_the_key(tmp_path):
    _key_error(dict(SPHERE, radius=0.0), CIRCLE, "surface.radius", "radius")
    _key_error({"shape": "cylinder", "point": [0.45, 0.1, 0.05], "axis": [0, 1, 0],
                "radius": -1.0}, CIRCLE, "surface.radius")  # fmt: skip
    _key_error({"shape": "sphere", "center": [0, 0, 0]}, CIRCLE, "surface.radius", "missing")
    _key_error({"shape": "mesh", "file": str(tmp_path / "nope.stl")}, CIRCLE, "surface.file",
               "does not exist")  # fmt: skip
    bad = tmp_path / "bad.stl"
    bad.write_text("solid nothing\nendsolid\n")
    _key_error({"shape": "mesh", "file": str(bad)}, CIRCLE, "surface.file")
    import trimesh

    box = trimesh.creation.box([0.1, 0.1, 0.1])
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-2], process=False)
    f = tmp_path / "open.stl"
    open_box.export(f)
    _key_error({"shape": "mesh", "file": str(f)}, CIRCLE, "surface.file", "not closed")
    _key_error(SPHERE, {"path": "waypoints", "points": [[0.45, 0.1, 0.2]],
                        "force": {"offset": 5.0}}, "task.points", "at least 2")  # fmt: skip
    _key_error(SPHERE, dict(CIRCLE, force={"times": [0.0, 1.0, 1.0], "values": [1, 2, 3]}),
               "task.force.times", "increasing", build=False)  # fmt: skip
    # a path through the sphere's center: its projection jumps to the other side
    through = {"path": "waypoints", "points": [[0.45, 0.0, 0.05], [0.45, 0.2, 0.05]],
               "speed": 0.2, "force": {"offset": 5.0}}  # fmt: skip
    _key_error(SPHERE, through, "task.path", "leaves the surface")
    _key_error(SPHERE, dict(CIRCLE, start=[0, 0, 0]), "task.start", "not used by")


def test_cli_error_line_and_exit_2(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(
        'duration = 1.0\n[robot]\nmodel = "ur5"\n[surface]\nshape = "sphere"\n'
        'center = [0.45, 0.1, 0.05]\nradius = -0.1\n[environment]\nmodel = "spring"\n'
        'stiffness = 2000.0\n[task]\npath = "circle"\ncenter = [0.45, 0.1, 0.2]\n'
        "radius = 0.03\nperiod = 2.0\n[task.force]\noffset = 5.0\n"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "ttcaf_pin.cli", "run", str(f), "--out", str(tmp_path / "out")]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    assert r.returncode == 2, r.stderr
    lines = [x for x in r.stderr.strip().splitlines() if x]
    assert len(lines) == 1 and lines[0].startswith("error:") and "surface.radius" in lines[0]
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("name", ["sphere_polish.toml", "mesh_waypoints.toml"])
def test_surface_examples_run(name):
    sc = Scenario.from_toml(ROOT / "examples" / name).replace(duration=1.0)
    res = sc.run()
    m = res.metrics
    assert m["surface"]["shape"] in ("sphere", "mesh")
    assert np.isfinite(m["force_error_peak_pct"]) and m["force_error_peak_pct"] < 5.0
    from ttcaf_pin import native

    if native.available():  # shape and piecewise-linear profile: the compiled loop
        assert m["backend"] == "native", m.get("backend_reason")


def test_animation_draws_the_curved_surface():
    from viz_helpers import html_commands

    from ttcaf_pin.recording import record_animation

    sc = Scenario.from_toml(ROOT / "examples" / "sphere_polish.toml").replace(duration=0.3)
    res = sc.run()
    cmds = html_commands(record_animation(res))
    objects = {c["path"]: c["object"] for c in cmds if c["type"] == "set_object"}
    geom = objects["/meshcat/ttcaf/surface"]["geometries"][0]
    assert geom["type"] == "SphereGeometry" and geom["radius"] == pytest.approx(0.15)
    tf = next(
        c for c in cmds if c["type"] == "set_transform" and c["path"] == "/meshcat/ttcaf/surface"
    )
    T = np.array(tf["matrix"]).reshape(4, 4).T
    np.testing.assert_allclose(T[:3, 3], [0.45, 0.1, 0.05], atol=1e-12)


def test_cli_run_on_a_sphere_writes_the_path_force_figure(tmp_path):
    f = tmp_path / "s.toml"
    text = (ROOT / "examples" / "sphere_polish.toml").read_text()
    f.write_text(text.replace("duration = 8.0", "duration = 0.4"))
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "ttcaf_pin.cli", "run", str(f), "--out", str(out),
           "--no-animation", "--quiet"]  # fmt: skip
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    assert (out / "path_force.png").is_file()
    import json

    m = json.loads((out / "metrics.json").read_text())
    assert m["surface"]["shape"] == "sphere" and m["surface"]["radius"] == 0.15
