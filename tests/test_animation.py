"""The Meshcat replay: command stream, real-time frames, offline HTML, size."""

from __future__ import annotations

import contextlib
import io
import math
import re
import time
import types

import numpy as np
import pytest
from viz_helpers import html_commands, network_urls, resource_loads, synthetic_result

from ttcaf_pin.exceptions import ConfigurationError
from ttcaf_pin.recording import FORCE_COLORS, OfflineWindow, record_animation, show_live

ROBOT_LINKS = ("link1_0", "link1_1", "link2_0", "link2_1")  # the moving visuals of planar-2link


@pytest.fixture(scope="module")
def paper_run():
    return synthetic_result(duration=20.0)


@pytest.fixture(scope="module")
def paper_html(paper_run, tmp_path_factory):
    path = tmp_path_factory.mktemp("anim") / "sub" / "animation.html"
    t0 = time.perf_counter()
    html = record_animation(paper_run, path, fps=30.0)
    return types.SimpleNamespace(html=html, path=path, seconds=time.perf_counter() - t0)


def _animation(html: str) -> dict:
    anims = [c for c in html_commands(html) if c["type"] == "set_animation"]
    assert len(anims) == 1
    return anims[0]


def _clips(html: str) -> dict[str, dict]:
    return {a["path"]: a["clip"] for a in _animation(html)["animations"]}


def test_html_written_and_returned(paper_html):
    assert paper_html.path.read_text(encoding="utf-8") == paper_html.html
    assert paper_html.html.lstrip().startswith("<!DOCTYPE html>")
    assert "paper" in paper_html.html and "ttcaf" in paper_html.html  # legend


def test_animation_clips_cover_robot_and_arrows(paper_html):
    clips = _clips(paper_html.html)
    for link in ROBOT_LINKS:
        clip = clips[f"/meshcat/robot/visuals/{link}"]
        names = {tr["name"] for tr in clip["tracks"]}
        assert names == {".position", ".quaternion"}
    for key in FORCE_COLORS:
        assert f"/meshcat/ttcaf/forces/{key}" in clips
        shaft = clips[f"/meshcat/ttcaf/forces/{key}/shaft"]
        assert {tr["name"] for tr in shaft["tracks"]} == {".scale"}  # length follows |f|
    # The base never moves: its track is left to the static scene.
    assert "/meshcat/robot/visuals/base_link_0" not in clips


def test_frames_and_fps_give_real_time(paper_html, paper_run):
    anim = _animation(paper_html.html)
    assert anim["options"]["play"] is True
    n_frames = int(math.floor(paper_run.t[-1] * 30.0 + 1e-9)) + 1
    assert n_frames == 601
    for clip in (a["clip"] for a in anim["animations"]):
        assert clip["fps"] == 30.0
        for track in clip["tracks"]:
            times = [k["time"] for k in track["keys"]]
            assert times == list(range(n_frames))
            # three.js plays key k at k / fps seconds: the last key at the run's end.
            assert times[-1] / clip["fps"] == pytest.approx(paper_run.t[-1])


def test_robot_keys_follow_the_log(paper_html, paper_run):
    """Frame k shows the logged sample nearest to t = k / fps."""
    import pinocchio as pin

    robot = paper_run.robot
    clip = _clips(paper_html.html)["/meshcat/robot/visuals/link2_1"]  # the tip sphere
    keys = next(tr for tr in clip["tracks"] if tr["name"] == ".position")["keys"]
    data = robot.model.createData()
    gdata = pin.GeometryData(robot.visual_model)
    gid = robot.visual_model.getGeometryId("link2_1")
    for k in (0, 150, 300, 451, 600):
        i = int(np.argmin(np.abs(paper_run.t - k / 30.0)))
        pin.forwardKinematics(robot.model, data, paper_run.q[i])
        pin.updateGeometryPlacements(robot.model, data, robot.visual_model, gdata)
        np.testing.assert_allclose(keys[k]["value"], gdata.oMg[gid].translation, atol=1e-9)
        # ... which is the logged contact point: the sphere sits at the tip.
        np.testing.assert_allclose(keys[k]["value"], paper_run.p[i], atol=1e-9)


def test_arrow_lengths_are_scaled_forces(paper_html, paper_run):
    html = paper_html.html
    scale = float(re.search(r"1 N = ([0-9.eE+-]+) mm", html).group(1)) / 1000.0  # m/N (legend)
    clips = _clips(html)
    objects = {c["path"]: c["object"] for c in html_commands(html) if c["type"] == "set_object"}
    for key in FORCE_COLORS:
        shaft = clips[f"/meshcat/ttcaf/forces/{key}/shaft"]["tracks"][0]["keys"]
        head = {
            tr["name"]: tr["keys"] for tr in clips[f"/meshcat/ttcaf/forces/{key}/head"]["tracks"]
        }
        head_len = objects[f"/meshcat/ttcaf/forces/{key}/head/body"]["geometries"][0]["height"]
        # Head base at the shaft's end; total length = |f| * scale.
        for k in (0, 200, 400, 600):
            i = int(np.argmin(np.abs(paper_run.t - k / 30.0)))
            ls = shaft[k]["value"][1]
            assert head[".position"][k]["value"][1] == pytest.approx(ls)
            hs = head[".scale"][k]["value"][1] if ".scale" in head else 1.0
            fmag = np.linalg.norm(getattr(paper_run, key)[i])
            assert ls + hs * head_len == pytest.approx(fmag * scale, abs=2e-6)


def test_scene_has_surface_traces_and_colours(paper_html):
    cmds = html_commands(paper_html.html)
    objects = {c["path"]: c["object"] for c in cmds if c["type"] == "set_object"}
    surface = objects["/meshcat/ttcaf/surface"]
    assert surface["geometries"][0]["type"] == "BoxGeometry"
    assert surface["materials"][0]["transparent"] is True
    assert surface["materials"][0]["opacity"] < 1
    for key in ("p_ref", "p"):
        assert objects[f"/meshcat/ttcaf/traces/{key}"]["object"]["type"] == "Line"
    for key, color in FORCE_COLORS.items():
        assert objects[f"/meshcat/ttcaf/forces/{key}/shaft/body"]["materials"][0]["color"] == color
    # The surface's outer face is the plane x = 1.2 (normal -x): centre at 1.2 + thickness/2.
    tf = next(
        c for c in cmds if c["type"] == "set_transform" and c["path"] == "/meshcat/ttcaf/surface"
    )
    T = np.array(tf["matrix"]).reshape(4, 4).T
    thick = surface["geometries"][0]["depth"]
    np.testing.assert_allclose(T[:3, 2], [-1.0, 0.0, 0.0], atol=1e-12)
    assert T[0, 3] == pytest.approx(1.2 + thick / 2)


def test_no_network_loads(paper_html):
    html = paper_html.html
    assert network_urls(html) == []
    assert resource_loads(html) == []
    assert "<script src" not in html.lower()
    # Every command is inline data, and the viewer's JavaScript is inlined.
    assert html.count('fetch("data:application/octet-binary;base64,') == len(html_commands(html))
    assert "MeshCat.Viewer" in html and len(html) > 800_000


def test_animation_comes_after_the_static_scene(paper_html):
    # The viewer binds the animation to the nodes it finds when it loads it, and a
    # static transform applied after that load puts the static pose back over the
    # animated (or seeked) one until the player's next update, for good when paused.
    kinds = [c["type"] for c in html_commands(paper_html.html)]
    assert kinds.count("set_animation") == 1 and kinds[-1] == "set_animation", kinds
    # ... and the page applies the commands in that order, once all are decoded (one
    # fetch each; their completions may come in any order).
    html = paper_html.html
    assert html.count("Promise.all([") == 1 and "var scene_loaded = Promise.all([" in html
    assert html.index("var scene_loaded") < html.index('fetch("data:')
    assert html.count("viewer.handle_command_bytearray(") == 1


def test_size_bounds(paper_html):
    size = len(paper_html.html.encode("utf-8"))
    assert 0.9e6 < size < 5e6, size
    # Roughly what dominates: viewer JS (~0.85 MB) + the animation (~0.7 MB base64).
    anim_b64 = len(paper_html.html) - len(re.sub(r'fetch\("data:[^"]*"\)', "", paper_html.html))
    assert anim_b64 < 2.5e6


def test_fps_decimation(paper_run):
    html = record_animation(paper_run, fps=10.0)
    clip = _clips(html)["/meshcat/robot/visuals/link2_1"]
    assert clip["fps"] == 10.0
    assert len(clip["tracks"][0]["keys"]) == 201
    assert len(html) < len(record_animation(paper_run, fps=30.0))


def test_offline_window_matches_meshcat_server(paper_run):
    """The in-process window stores the same commands as Meshcat's ZMQ server."""
    import meshcat

    short = synthetic_result(duration=1.0)
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            vis = meshcat.Visualizer()
    except Exception as exc:  # no loopback sockets here: the offline path is all we have
        pytest.skip(f"cannot start a meshcat server: {exc}")
    try:
        via_server = record_animation(short, viewer=vis)
    finally:
        vis.window.server_proc.kill()
        vis.window.server_proc.wait()
    offline = record_animation(short)

    def normalised(html):
        out = []
        for c in html_commands(html):
            c = dict(c)
            if c["type"] == "set_object":  # fresh uuids per object
                c = repr(c["path"]) + c["type"]
            out.append(repr(c) if not isinstance(c, str) else c)
        return out

    assert normalised(via_server) == normalised(offline)


def test_show_live_plays_every_frame():
    from meshcat import Visualizer

    short = synthetic_result(duration=2.0)
    window = OfflineWindow()
    sent = []
    send = window.send
    window.send = lambda cmd: (sent.append((cmd.lower()["type"], cmd.lower()["path"])), send(cmd))[
        1
    ]
    vis = show_live(short, viewer=Visualizer(window=window), realtime=False, fps=10.0)
    assert vis.window is window
    tip = [c for c in sent if c == ("set_transform", "/meshcat/robot/visuals/link2_1")]
    # Pinocchio places the model once when loading it, then the first frame, then frames 0..20.
    assert len(tip) == 2 + 21
    # Realtime pacing: 2 s at speed 4 lasts about 0.5 s.
    t0 = time.perf_counter()
    show_live(short, viewer=Visualizer(window=OfflineWindow()), fps=10.0, speed=4.0)
    assert 0.45 < time.perf_counter() - t0 < 3.0


def test_robot_without_visuals_gets_a_stick_figure():
    run = synthetic_result(duration=1.0)
    run.robot.visual_model = None
    run.robot.collision_model = None
    clips = _clips(record_animation(run, fps=5.0))
    assert any("/meshcat/robot/visuals/link_" in p for p in clips)


def test_bad_arguments():
    run = synthetic_result(duration=1.0)
    with pytest.raises(ConfigurationError, match="fps"):
        record_animation(run, fps=0)
    with pytest.raises(ConfigurationError, match="geometry"):
        record_animation(run, geometry="wire")
    with pytest.raises(ConfigurationError, match="force_scale"):
        record_animation(run, force_scale=-1.0)
    run.p = run.p[:-3]
    with pytest.raises(ConfigurationError, match="result.p "):
        record_animation(run)


@pytest.mark.slow
def test_ur5_with_meshes_size():
    """A UR5 run with its COLLADA meshes: bigger, still offline; collision geometry is small."""
    from ttcaf_pin.robot import load_robot

    robot = load_robot("ur5")
    t = np.arange(0, 5.0001, 0.001)
    q = robot.posture + 0.3 * np.sin(np.outer(t, np.ones(robot.nv)) * 0.8)
    p = np.array([robot.frame_position(qi) for qi in q[::50]])
    p = np.repeat(p, 50, axis=0)[: len(t)]
    f = np.tile([0.0, 0.0, -5.0], (len(t), 1))
    plane = types.SimpleNamespace(point=[0.0, 0.0, 0.2], normal=[0.0, 0.0, 1.0])
    run = types.SimpleNamespace(
        name="ur5-table", robot=robot, plane=plane, controller="ttcaf", estimator="fuzzy",
        t=t, q=q, p=p, p_ref=p, f=f, f_hat=f * 1.02, f_d=f * 0.98,
    )  # fmt: skip
    visual = record_animation(run)
    collision = record_animation(run, geometry="collision")
    assert network_urls(visual) == [] and resource_loads(visual) == []
    assert len(collision.encode()) < 3e6 < len(visual.encode()) < 20e6
    clips = _clips(visual)
    assert "/meshcat/robot/visuals/wrist_3_link_0" in clips


def test_framing_skips_unbounded_geometry_without_shifting_the_others():
    # A half-space (unbounded box) first, then a unit box on a joint placed at x = 2:
    # the framing points must be the box's corners at its own placement.
    import coal
    import pinocchio as pin

    from ttcaf_pin.recording import _geometry_points

    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([2.0, 0, 0])), "j")
    gm = pin.GeometryModel()
    gm.addGeometryObject(
        pin.GeometryObject("floor", 0, pin.SE3.Identity(), coal.Halfspace(np.array([0, 0, 1.0]), 0))
    )
    gm.addGeometryObject(pin.GeometryObject("box", jid, pin.SE3.Identity(), coal.Box(1, 1, 1)))
    pts = _geometry_points(model, gm, np.zeros((1, 1)))
    assert pts.shape == (8, 3)
    np.testing.assert_allclose(pts.min(axis=0), [1.5, -0.5, -0.5], atol=1e-12)
    np.testing.assert_allclose(pts.max(axis=0), [2.5, 0.5, 0.5], atol=1e-12)
