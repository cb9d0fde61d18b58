"""Replay a run in Meshcat: a self-contained HTML animation, or a live viewer.

:func:`record_animation` turns a simulation result into one HTML file that
plays the run in real time (1 s of simulated time in 1 s) as soon as it is
opened, offline: the Meshcat viewer's JavaScript and every command are inlined
and nothing is loaded from the network. :func:`show_live` plays the same scene
in a running Meshcat viewer instead.

The scene (all world coordinates):

- the robot, through Pinocchio's :class:`~pinocchio.visualize.MeshcatVisualizer`
  (its URDF meshes when the visual model has them, the primitives of the bundled
  arm, or a stick figure for a URDF without visual geometry);
- the contact surface, a thin translucent box whose outer face is the plane;
- three force arrows whose heads touch the contact point and which point along
  the force the robot applies to the environment, side by side so that they do
  not hide each other: **green** the desired force ``f_d``, **red** the true
  contact force ``f``, **blue** the estimate ``f_hat``. Length: ``|f|`` times a
  scale in m/N chosen automatically (shown in the legend) or given;
- the traces of the contact point over the whole run: **green** the reference
  ``p_ref``, **red** the actual ``p``;
- a legend with the run's name, controller, estimator and the replay time.

Pinocchio's Meshcat visualizer has no recorder; for frame ``k`` the
visualizer's viewer is swapped for ``meshcat.animation.Animation.at_frame``
while ``display(q)`` and the arrow transforms are called, then the animation
is attached with ``set_animation`` and the scene is serialised. The page applies
the commands in order once all are decoded, the animation last (after every
static transform: one applied after it would put the static pose back over a
paused or seeked one); ``scene_loaded`` (a JavaScript ``Promise``) resolves then.

By default no Meshcat server is started: the scene is kept in an
:class:`OfflineWindow`, an in-process stand-in for Meshcat's ZMQ server that
stores the commands exactly as the server does and renders the same static
HTML (no subprocess, no sockets, no port search; works without any network,
also in parallel runs). Pass ``viewer=`` a :class:`meshcat.Visualizer` to
record through a real server instead.

The result object is duck-typed: it needs ``robot`` (a :class:`~ttcaf_pin.robot.Robot`),
``plane`` (anything with ``point`` and ``normal``), ``t``, ``q``, ``p``,
``p_ref``, ``f``, ``f_hat``, ``f_d`` and, for the legend, ``name``,
``controller`` and ``estimator``.

The camera looks at the centre of the run from the free side of the surface.
Meshcat's orbit controls always turn about the world origin, so the whole scene
(robot, extras, floor grid and axes) is shifted by minus that centre in the
viewer; the run's coordinates are unchanged in the commands below ``/meshcat``.

When the replay ends, Meshcat's player rewinds to the first frame and stops;
"Open Controls > Animations" has play / pause / a time scrubber.

Size: the viewer's JavaScript is about 0.85 MB; each animated node costs about
0.1 kB per frame (base64 included), so the 20 s paper run at 30 fps is about
1.7 MB. Meshes are embedded as they are: a 10 s UR5 run with its COLLADA visual
meshes is about 10 MB (a Panda 16 MB); with ``geometry="collision"`` (STL
collision meshes, sent as triangles) about 1.5 MB.
"""

from __future__ import annotations

import html as html_lib
import math
import os
import time

import numpy as np

from ..exceptions import ConfigurationError
from .meshcat_offline import OfflineWindow, import_meshcat, quiet, server_page_in_order
from .outputs import write_atomic
from .scene import EXTRA_NODE, FORCE_COLORS, TRACE_COLORS, Scene

__all__ = [
    "record_animation",
    "show_live",
    "OfflineWindow",
    "FORCE_COLORS",
    "TRACE_COLORS",
]

_FORCE_LABELS = {"f_d": "f_d desired", "f": "f true", "f_hat": "f&#770; estimate"}


def _overlay_html(title: str, subtitle: str, scale_mm_per_n: float, t0: float) -> str:
    swatch = '<span style="color:#{:06x}">&#9632;</span> {}'
    forces = " &nbsp; ".join(swatch.format(FORCE_COLORS[k], _FORCE_LABELS[k]) for k in FORCE_COLORS)
    traces = " &nbsp; ".join(
        [
            swatch.format(TRACE_COLORS["p_ref"], "reference"),
            swatch.format(TRACE_COLORS["p"], "actual contact point"),
        ]
    )
    return f"""
<div id="ttcaf-overlay" style="position:absolute;left:8px;top:8px;z-index:10;
 font:13px/1.45 sans-serif;color:#222;background:rgba(255,255,255,0.85);
 padding:6px 9px;border-radius:4px;pointer-events:none">
<b>{html_lib.escape(title)}</b> <span style="color:#555">{html_lib.escape(subtitle)}</span><br>
arrows: {forces} &nbsp; (1 N = {scale_mm_per_n:.4g} mm)<br>
traces: {traces}<br>
<span id="ttcaf-time">t = {t0:.2f} s</span>
</div>
<script>
(function () {{
  var el = document.getElementById("ttcaf-time");
  setInterval(function () {{
    var a = viewer.animator;
    if (a) {{ el.textContent = "t = " + ({t0!r} + a.time).toFixed(2) + " s"; }}
  }}, 100);
}})();
</script>
"""


def _inject(html: str, overlay: str, title: str) -> str:
    i = html.rfind("</body>")
    html = html[:i] + overlay + html[i:] if i >= 0 else html + overlay
    return html.replace("<title>MeshCat</title>", f"<title>{html_lib.escape(title)}</title>", 1)


def _prune_constant_tracks(anim) -> None:
    """Drop animation tracks whose value never changes (the static scene has it)."""
    for path in list(anim.clips):
        clip = anim.clips[path]
        for name in list(clip.tracks):
            values = np.asarray(clip.tracks[name].values, dtype=float)
            if len(values) and np.all(np.abs(values - values[0]) <= 1e-12):
                del clip.tracks[name]
        if not clip.tracks:
            del anim.clips[path]


# ------------------------------------------------------------------ public API
def record_animation(
    result,
    path: str | os.PathLike | None = None,
    fps: float = 30.0,
    *,
    force_scale: float | None = None,
    geometry: str = "visual",
    camera=None,
    play: bool = True,
    viewer=None,
) -> str:
    """Self-contained HTML that replays ``result`` in real time.

    Args:
        result: A simulation result (see the module docstring for the attributes used).
        path: Write the HTML there too (UTF-8), creating parent folders.
        fps: Frames per second of the replay. Frames are taken every ``1/fps`` s
            of simulated time (the nearest logged sample) and the animation
            plays at ``fps``: 1 s of simulation lasts 1 s.
        force_scale: Arrow length per newton (m/N); default: a round number
            that makes the largest force about 0.3 of the scene's half size.
        geometry: ``"visual"`` (URDF visual meshes, the default) or
            ``"collision"`` (the collision geometry: much smaller files for
            arms with detailed COLLADA meshes).
        camera: ``(eye, target)`` world points; default: from the free side of
            the surface, 30 degrees off the plane.
        play: Start playing when the file is opened.
        viewer: Record through this :class:`meshcat.Visualizer` (e.g. one
            connected to a running ``meshcat-server``; the scene is added
            to what it shows) instead of an in-process :class:`OfflineWindow`. The
            server's page is re-rendered with the animation applied last, after the
            static scene, as the offline page is.

    Returns:
        The HTML text (its size in bytes is ``len(html.encode())``). It loads
        nothing from the network.
    """
    meshcat = import_meshcat()
    from meshcat.animation import Animation

    scene = Scene(result, fps, force_scale, geometry, camera)
    vis = meshcat.Visualizer(window=OfflineWindow()) if viewer is None else viewer
    scene.build(vis)
    anim = Animation(default_framerate=scene.fps)
    # scene.apply(anim.at_frame(vis, k), k) for every k, in array passes
    from .animation_tracks import record_frames

    record_frames(anim, vis, scene, EXTRA_NODE, tuple(FORCE_COLORS))
    _prune_constant_tracks(anim)
    vis.set_animation(anim, play=play, repetitions=1)
    html = vis.static_html() if viewer is None else server_page_in_order(vis.static_html())
    overlay = _overlay_html(
        scene.title, scene.subtitle, 1000.0 * scene.force_scale, float(scene.frame_times[0])
    )
    html = _inject(html, overlay, f"{scene.title}: {scene.subtitle}")
    if path is not None:
        write_atomic(path, html)
    return html


def show_live(
    result,
    viewer=None,
    realtime: bool = True,
    *,
    fps: float = 30.0,
    speed: float = 1.0,
    force_scale: float | None = None,
    geometry: str = "visual",
    camera=None,
    open: bool = False,
):
    """Play ``result`` in a live Meshcat viewer.

    Args:
        result: A simulation result.
        viewer: A :class:`meshcat.Visualizer`; default: start a Meshcat server
            (a local subprocess listening on 127.0.0.1) and return its visualizer.
            Open ``viewer.url()`` in a browser to watch.
        realtime: Pace the frames at ``speed`` times real time; ``False`` sends
            them as fast as possible.
        fps: Frames per second of simulated time sent to the viewer.
        speed: Replay speed factor when ``realtime``.
        force_scale, geometry, camera: as for :func:`record_animation`.
        open: Open the viewer in the default web browser first.

    Returns:
        The :class:`meshcat.Visualizer` (left showing the last frame). The
        scene is added under ``/meshcat/robot`` and ``/meshcat/ttcaf``, and
        ``/meshcat`` is shifted to centre the camera (module docstring).
    """
    meshcat = import_meshcat()
    speed = float(speed)
    if not (speed > 0 and math.isfinite(speed)):
        raise ConfigurationError(f"speed must be a positive number, got {speed!r}")
    scene = Scene(result, fps, force_scale, geometry, camera)
    if viewer is None:
        with quiet():
            viewer = meshcat.Visualizer()
    if open:
        viewer.open()
    scene.build(viewer)
    start = time.perf_counter()
    for k in range(len(scene.frame_times)):
        if realtime:
            delay = start + k / (scene.fps * speed) - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        scene.apply(viewer, k)
    return viewer
