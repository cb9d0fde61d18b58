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
is attached with ``set_animation`` and the scene is serialised.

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

import base64
import contextlib
import html as html_lib
import io
import math
import os
import time
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin

from .exceptions import ConfigurationError
from .outputs import write_atomic

__all__ = [
    "record_animation",
    "show_live",
    "OfflineWindow",
    "FORCE_COLORS",
    "TRACE_COLORS",
]

#: Arrow colours (0xRRGGBB) by log name: desired, true, estimated force.
FORCE_COLORS: dict[str, int] = {"f_d": 0x2CA02C, "f": 0xD62728, "f_hat": 0x1F77B4}
#: Trace colours (0xRRGGBB): reference and actual contact point.
TRACE_COLORS: dict[str, int] = {"p_ref": 0x2CA02C, "p": 0xD62728}
_FORCE_LABELS = {"f_d": "f_d desired", "f": "f true", "f_hat": "f&#770; estimate"}
_SURFACE_COLOR = 0xA8B0BC
_SURFACE_OPACITY = 0.35
_BACKGROUND = [0.97, 0.97, 0.97]
_STICK_COLOR = np.array([0.55, 0.6, 0.68, 1.0])
_COLLISION_COLOR = [0.62, 0.66, 0.72, 1.0]
_ROBOT_NODE = "robot"
_EXTRA_NODE = "ttcaf"


# ------------------------------------------------------------------ offline window
class OfflineWindow:
    """A Meshcat "window" that keeps the scene in memory: no server, no sockets.

    It stands in for ``meshcat.visualizer.ViewerWindow`` (``meshcat.Visualizer(window=...)``):
    every command is packed with ``umsgpack`` and stored in a scene tree with the
    semantics of Meshcat's ZMQ server (an object replaces the node's object and
    clears its properties, a transform replaces the transform, properties
    accumulate, the animation is stored at the root), and :meth:`get_scene`
    renders the same self-contained HTML as the server's ``static_html``.
    """

    web_url = None

    def __init__(self):
        _meshcat()
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()

    def send(self, command) -> None:
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        data = command.lower()
        kind = data["type"]
        path = [p for p in data.get("path", "").split("/") if p]
        packed = umsgpack.packb(data)
        if kind == "set_transform":
            find_node(self.tree, path).transform = packed
        elif kind == "set_object":
            node = find_node(self.tree, path)
            node.object = packed
            node.properties = []
        elif kind == "set_property":
            find_node(self.tree, path).properties.append(packed)
        elif kind == "set_animation":
            find_node(self.tree, path).animation = packed
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
        elif kind == "capture_image":
            raise ConfigurationError("an offline Meshcat window cannot capture images")
        else:
            raise ConfigurationError(f"unknown Meshcat command {kind!r}")

    def commands(self) -> list[bytes]:
        """The packed commands of the scene, in the order the HTML replays them."""
        from meshcat.servers.tree import walk

        out = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out

    def get_scene(self) -> str:
        """Self-contained HTML of the scene (as Meshcat's server ``get_scene``)."""
        return _static_html(self.commands())

    def get_image(self, *args, **kwargs):
        raise ConfigurationError("an offline Meshcat window cannot capture images")

    def open(self):
        raise ConfigurationError("an offline Meshcat window has no URL to open")

    def wait(self) -> str:
        return "ok"

    def close(self) -> None:
        pass


def _viewer_js() -> str:
    import meshcat

    path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    return path.read_text(encoding="utf-8")


def _command_js(data: bytes) -> str:
    # Same encoding as meshcat.servers.zmqserver.create_command: an inline data: URL.
    return (
        '\nfetch("data:application/octet-binary;base64,{}")\n'
        "    .then(res => res.arrayBuffer())\n"
        "    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));\n"
    ).format(base64.b64encode(data).decode("ascii"))


def _static_html(commands: list[bytes], title: str = "MeshCat") -> str:
    # The template of meshcat.servers.zmqserver (get_scene), with a title.
    return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{html_lib.escape(title)}</title></head>
<body>
<div id="meshcat-pane">
</div>
<script>
{_viewer_js()}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
{"".join(_command_js(c) for c in commands)}
</script>
<style>
body {{margin: 0; }}
#meshcat-pane {{
    width: 100vw;
    height: 100vh;
    overflow: hidden;
}}
</style>
<script id="embedded-json"></script>
</body>
</html>
"""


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


# ------------------------------------------------------------------ geometry helpers
def _rotation_y_to(d: np.ndarray) -> np.ndarray:
    """A rotation matrix whose y column is the unit vector ``d``."""
    y = np.array([0.0, 1.0, 0.0])
    c = float(np.dot(y, d))
    if c > 1.0 - 1e-12:
        return np.eye(3)
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    axis = np.cross(y, d)
    axis /= np.linalg.norm(axis)
    return pin.AngleAxis(math.acos(max(-1.0, min(1.0, c))), axis).toRotationMatrix()


def _homogeneous(R: np.ndarray | None = None, p=None) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def _plane_basis(plane) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    p0 = np.asarray(plane.point, dtype=float).reshape(3)
    n = np.asarray(plane.normal, dtype=float).reshape(3)
    n = n / np.linalg.norm(n)
    tangents = getattr(plane, "tangents", None)
    if tangents is not None:
        tangents = np.asarray(tangents, dtype=float)
        t1, t2 = tangents[:, 0], tangents[:, 1]
    else:
        a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        t1 = np.cross(a, n)
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
    if np.linalg.det(np.column_stack([t1, t2, n])) < 0:
        t2 = -t2
    return p0, n, t1, t2


def _nice(x: float) -> float:
    """The nearest (in ratio) of 1, 2 or 5 times a power of ten."""
    if not (x > 0 and math.isfinite(x)):
        return 1.0
    e = math.floor(math.log10(x))
    cands = [m * 10.0**k for k in (e - 1, e, e + 1) for m in (1.0, 2.0, 5.0)]
    return min(cands, key=lambda c: abs(math.log(c / x)))


def _stick_figure(model: pin.Model, frame_id: int, radius: float) -> pin.GeometryModel:
    """Spheres at the joints and cylinders along the links, for URDFs without visuals.

    A link is drawn from each joint to its child joints and to the contact frame.
    """
    import coal

    gm = pin.GeometryModel()

    def segment(name, joint, start, end):
        offset = np.asarray(end, dtype=float) - np.asarray(start, dtype=float)
        length = float(np.linalg.norm(offset))
        if length > 1e-6:
            # coal cylinders are along z; rotate z onto the segment.
            R = pin.Quaternion.FromTwoVectors(
                np.array([0.0, 0.0, 1.0]), offset / length
            ).toRotationMatrix()
            link = pin.GeometryObject(
                name, joint, pin.SE3(R, (start + end) / 2), coal.Cylinder(radius, length)
            )
            link.meshColor = _STICK_COLOR
            gm.addGeometryObject(link)

    def ball(name, joint, where, r):
        sphere = pin.GeometryObject(name, joint, pin.SE3(np.eye(3), where), coal.Sphere(r))
        sphere.meshColor = _STICK_COLOR
        gm.addGeometryObject(sphere)

    zero = np.zeros(3)
    for j in range(1, model.njoints):
        ball(f"joint_{j}", j, zero, 1.6 * radius)
        segment(f"link_{j}", model.parents[j], zero, model.jointPlacements[j].translation)
    frame = model.frames[frame_id]
    tip = frame.placement.translation
    segment("link_tip", frame.parentJoint, zero, tip)
    ball("tip", frame.parentJoint, tip, 1.3 * radius)
    return gm


def _with_computed_normals(gm: pin.GeometryModel) -> pin.GeometryModel:
    """A copy whose STL meshes are sent as triangles, not as the file.

    Many STL files store zero facet normals, which Meshcat's STL loader keeps
    (the mesh renders black). Sent as vertices and faces (Pinocchio's
    ``loadMesh`` path, taken when ``meshPath`` is empty), the normals are
    computed by the viewer. The loaded vertices are already scaled.
    """
    try:
        import coal
    except ImportError:  # pragma: no cover - Pinocchio without coal has no meshes at all
        return gm
    if not any(
        isinstance(g.geometry, coal.BVHModelBase) and g.meshPath.lower().endswith(".stl")
        for g in gm.geometryObjects
    ):
        return gm
    out = pin.GeometryModel()
    for g in gm.geometryObjects:
        c = g.copy()
        if isinstance(g.geometry, coal.BVHModelBase) and g.meshPath.lower().endswith(".stl"):
            c.meshPath = ""
            c.meshScale = np.ones(3)
        out.addGeometryObject(c)
    return out


def _geometry_points(model: pin.Model, gm: pin.GeometryModel, qs: np.ndarray) -> np.ndarray:
    """World corners of the geometry objects' bounding boxes at the configurations ``qs``."""
    boxes = []  # (geometry index, corners): skipped geometries keep the others' indices
    for gid, g in enumerate(gm.geometryObjects):
        try:
            g.geometry.computeLocalAABB()
            lo = np.asarray(g.geometry.aabb_local.min_, dtype=float)
            hi = np.asarray(g.geometry.aabb_local.max_, dtype=float)
        except Exception:  # a geometry without a bounding box: its origin only
            lo = hi = np.zeros(3)
        # Unbounded shapes (half-spaces, planes) report +-DBL_MAX: useless for framing.
        if not (np.all(np.abs(lo) < 1e6) and np.all(np.abs(hi) < 1e6)):
            continue
        corners = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        boxes.append((gid, corners * np.asarray(g.meshScale, dtype=float)))
    if not boxes:
        return np.zeros((0, 3))
    data, gdata = model.createData(), pin.GeometryData(gm)
    out = []
    for q in qs:
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, gm, gdata)
        for gid, corners in boxes:
            M = gdata.oMg[gid]
            out.append(corners @ M.rotation.T + M.translation)
    return np.vstack(out) if out else np.zeros((0, 3))


def _arr(result, name: str, n: int, width: int) -> np.ndarray:
    a = np.asarray(getattr(result, name), dtype=float)
    if a.ndim == 1 and width == 1:
        a = a.reshape(-1, 1)
    if a.shape != (n, width):
        raise ConfigurationError(f"result.{name} has shape {a.shape}, expected ({n}, {width})")
    return a


# ------------------------------------------------------------------ the scene
class _Scene:
    """Everything drawn, computed once from a result, and the per-frame updates."""

    def __init__(self, result, fps: float, force_scale, geometry: str, camera):
        fps = float(fps)
        if not (fps > 0 and math.isfinite(fps)):
            raise ConfigurationError(f"fps must be a positive number, got {fps!r}")
        if geometry not in ("visual", "collision"):
            raise ConfigurationError(f"geometry must be 'visual' or 'collision', got {geometry!r}")
        robot = result.robot
        self.robot = robot
        self.fps = fps
        t = np.asarray(result.t, dtype=float).reshape(-1)
        n = t.size
        if n == 0:
            raise ConfigurationError("the result has no samples to animate")
        self.t = t
        q = _arr(result, "q", n, robot.nq)
        self.p = _arr(result, "p", n, 3)
        self.p_ref = _arr(result, "p_ref", n, 3)
        forces = {k: _arr(result, k, n, 3) for k in FORCE_COLORS}

        # Frames: one every 1/fps s of simulated time, the nearest logged sample.
        n_frames = int(math.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
        self.frame_times = t[0] + np.arange(n_frames) / fps
        idx = np.clip(np.searchsorted(t, self.frame_times), 0, n - 1)
        prev = np.clip(idx - 1, 0, n - 1)
        use_prev = np.abs(t[prev] - self.frame_times) <= np.abs(t[idx] - self.frame_times)
        self.index = np.where(use_prev, prev, idx)
        self.q = q[self.index]
        self.forces = {k: v[self.index] for k, v in forces.items()}
        self.p_frames = self.p[self.index]

        # Extent of the scene: contact points, joint origins over the frames ...
        model, data = robot.model, robot.model.createData()
        pts = [self.p, self.p_ref]
        for qk in self.q:
            pin.forwardKinematics(model, data, qk)
            pts.append(np.array([data.oMi[j].translation for j in range(model.njoints)]))
        pts = np.vstack(pts)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        stick_r = 0.012 * max(float(np.linalg.norm(hi - lo)) / 2, 0.2)

        # Robot geometry.
        if geometry == "collision" and robot.collision_model is not None:
            self.geom_model, self.geom_color = robot.collision_model, _COLLISION_COLOR
        elif robot.visual_model is not None and robot.visual_model.ngeoms > 0:
            self.geom_model, self.geom_color = robot.visual_model, None
        elif robot.collision_model is not None and robot.collision_model.ngeoms > 0:
            self.geom_model, self.geom_color = robot.collision_model, _COLLISION_COLOR
        else:
            self.geom_model, self.geom_color = _stick_figure(model, robot.frame_id, stick_r), None
        self.geom_model = _with_computed_normals(self.geom_model)

        # ... and the robot's geometry (its bounding boxes) on up to 60 frames.
        sample = self.q[:: max(1, len(self.q) // 60)]
        pts = np.vstack([pts, _geometry_points(model, self.geom_model, sample)])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        self.center = (lo + hi) / 2
        self.radius = max(float(np.linalg.norm(hi - lo)) / 2, 0.2)
        R = self.radius

        # Surface.
        self.p0, self.n, self.t1, self.t2 = _plane_basis(result.plane)
        self.surface = result.plane

        # Arrows: sizes relative to the scene, scale N -> m.
        self.shaft_r = 0.01 * R
        self.head_r = 0.025 * R
        self.head_len = 0.065 * R
        fmax = max(
            float(np.nanmax(np.linalg.norm(v, axis=1), initial=0.0)) for v in forces.values()
        )
        if force_scale is None:
            force_scale = _nice(0.3 * R / fmax) if fmax > 0 else _nice(0.1 * R)
        force_scale = float(force_scale)
        if not (force_scale > 0 and math.isfinite(force_scale)):
            raise ConfigurationError(f"force_scale must be a positive number, got {force_scale!r}")
        self.force_scale = force_scale

        # Camera: on the free side of the surface, seeing the arm from the side.
        z = np.array([0.0, 0.0, 1.0])
        side = np.cross(z, self.n)
        if np.linalg.norm(side) < 0.3:  # horizontal surface (table): look from -y
            side = np.array([0.0, -1.0, 0.0])
        side /= np.linalg.norm(side)
        if camera is None:
            view = math.cos(math.radians(30)) * side + math.sin(math.radians(30)) * self.n
            view = view + 0.4 * z
            view /= np.linalg.norm(view)
            self.cam_target = self.center
            self.cam_eye = self.center + 1.6 * R * view
        else:
            eye, target = camera
            self.cam_eye = np.asarray(eye, dtype=float).reshape(3)
            self.cam_target = np.asarray(target, dtype=float).reshape(3)
        # Side-by-side arrow offsets: across the arrows and across the line of sight.
        across = np.cross(self.n, self.cam_eye - self.cam_target)
        if np.linalg.norm(across) < 1e-9:
            across = self.t1
        across /= np.linalg.norm(across)
        spacing = 2.4 * self.head_r
        self.offsets = {"f_d": spacing * across, "f": 0.0 * across, "f_hat": -spacing * across}

        self.viz = None

        self.title = str(getattr(result, "name", "") or robot.name)
        self.subtitle = (
            f"{getattr(result, 'controller', '?')} / {getattr(result, 'estimator', '?')} "
            f"on {robot.name}"
        )
        if not getattr(result, "has_true_force", True):  # a robot: the motion it measured
            self.subtitle += " (measured motion; f is the estimate)"

    # .................................................................. build
    def build(self, vis) -> None:
        """Create every object in ``vis`` and place it at the first frame."""
        _meshcat()
        import meshcat.geometry as mg
        import meshcat.transformations as tf

        from .lean_imports import meshcat_visualizer_class

        viz = meshcat_visualizer_class()(self.robot.model, None, self.geom_model)
        with _quiet():
            viz.initViewer(viewer=vis)
            viz.loadViewerModel(rootNodeName=_ROBOT_NODE, visual_color=self.geom_color)
        self.viz = viz
        root = vis[_EXTRA_NODE]

        # Background (uniform) and camera.
        vis["/Background"].set_property("top_color", _BACKGROUND)
        vis["/Background"].set_property("bottom_color", _BACKGROUND)
        # The viewer's orbit controls always look at the world origin (three.js
        # lookAt takes world coordinates, whatever the camera group's transform):
        # shift the scene (and the floor grid and axes) so that the camera's
        # target is the origin, and place the camera relative to it.
        shift = tf.translation_matrix(-self.cam_target)
        for node in ("/meshcat", "/Grid", "/Axes"):
            vis[node].set_transform(shift)
        off = self.cam_eye - self.cam_target  # Meshcat's camera lives in a y-up frame
        vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(off[0]), float(off[2]), float(-off[1])]
        )

        # Surface: a curved one as itself; a plane as a thin translucent box, outer
        # face on the plane, covering the traces.
        R = self.radius
        from .surfaces.drawing import meshcat_object

        drawn = meshcat_object(self.surface, np.vstack([self.p, self.p_ref]), 0.2 * R)
        rel = np.vstack([self.p, self.p_ref]) - self.p0
        rel = rel[np.all(np.isfinite(rel), axis=1)]
        c1, c2 = rel @ self.t1, rel @ self.t2
        margin, least = 0.2 * R, 0.8 * R
        lo1, hi1 = c1.min() - margin, c1.max() + margin
        lo2, hi2 = c2.min() - margin, c2.max() + margin
        grow1, grow2 = max(0.0, least - (hi1 - lo1)) / 2, max(0.0, least - (hi2 - lo2)) / 2
        lo1, hi1, lo2, hi2 = lo1 - grow1, hi1 + grow1, lo2 - grow2, hi2 + grow2
        thick = 0.02 * R
        centre = (
            self.p0 + self.t1 * (lo1 + hi1) / 2 + self.t2 * (lo2 + hi2) / 2 - self.n * thick / 2
        )
        geom, T = (
            (mg.Box([hi1 - lo1, hi2 - lo2, thick]),
             _homogeneous(np.column_stack([self.t1, self.t2, self.n]), centre))
            if drawn is None else drawn
        )  # fmt: skip
        root["surface"].set_object(
            geom,
            mg.MeshPhongMaterial(
                color=_SURFACE_COLOR, opacity=_SURFACE_OPACITY, transparent=True, depthWrite=False
            ),
        )
        root["surface"].set_transform(T)

        # Traces of the contact point.
        for key, pts in (("p_ref", self.p_ref), ("p", self.p)):
            step = max(1, int(math.ceil(len(pts) / 4000)))
            sel = pts[::step]
            if len(pts) and not np.array_equal(sel[-1], pts[-1]):
                sel = np.vstack([sel, pts[-1]])
            sel = sel[np.all(np.isfinite(sel), axis=1)]
            if len(sel) >= 2:
                root["traces"][key].set_object(
                    mg.Line(
                        mg.PointsGeometry(sel.T.astype(np.float32)),
                        mg.LineBasicMaterial(color=TRACE_COLORS[key]),
                    )
                )

        # Arrows: a group per force (origin at the tail, y along the force) with a
        # unit shaft scaled along y and a cone head.
        for key, color in FORCE_COLORS.items():
            node = root["forces"][key]
            node["shaft/body"].set_object(
                mg.Cylinder(1.0, self.shaft_r), mg.MeshPhongMaterial(color=color)
            )
            node["shaft/body"].set_transform(tf.translation_matrix([0.0, 0.5, 0.0]))
            node["head/body"].set_object(
                mg.Cylinder(self.head_len, radiusTop=0.0, radiusBottom=self.head_r),
                mg.MeshPhongMaterial(color=color),
            )
            node["head/body"].set_transform(tf.translation_matrix([0.0, self.head_len / 2, 0.0]))

        self.apply(vis, 0)

    # .................................................................. frames
    def apply(self, node, k: int) -> None:
        """Place the robot and the arrows of frame ``k`` through ``node``.

        ``node`` is the root :class:`meshcat.Visualizer` (live) or an
        ``AnimationFrameVisualizer`` (recording).
        """
        from meshcat.animation import AnimationFrameVisualizer

        animated = isinstance(node, AnimationFrameVisualizer)
        viz = self.viz
        live_viewer = viz.viewer
        viz.viewer = node
        try:
            viz.display(self.q[k])
        finally:
            viz.viewer = live_viewer
        root = node[_EXTRA_NODE]["forces"]
        p = self.p_frames[k]
        for key in FORCE_COLORS:
            f = self.forces[key][k]
            mag = float(np.linalg.norm(f)) if np.all(np.isfinite(f)) else 0.0
            d = f / mag if mag > 1e-12 else -self.n
            length = mag * self.force_scale
            head_s = max(min(1.0, length / self.head_len), 1e-6)
            shaft = max(length - head_s * self.head_len, 1e-6)
            tip = p + self.offsets[key]
            group = _homogeneous(_rotation_y_to(d), tip - length * d)
            arrow = root[key]
            arrow.set_transform(group)
            _place(arrow["shaft"], np.eye(4), [1.0, shaft, 1.0], animated)
            _place(arrow["head"], _homogeneous(None, [0.0, shaft, 0.0]), [head_s] * 3, animated)


def _place(node, T: np.ndarray, scale, animated: bool) -> None:
    """Set a node's transform with a scale (an animation records scale apart)."""
    if animated:
        node.set_transform(T)
        node.set_property("scale", "vector3", [float(s) for s in scale])
    else:
        node.set_transform(T @ np.diag([*scale, 1.0]))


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


def _meshcat():
    """Import meshcat without its import-time DeprecationWarning (pyzmq's ioloop)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.animation
        import meshcat.geometry
        import meshcat.transformations
    return meshcat


@contextlib.contextmanager
def _quiet():
    """Silence the prints of meshcat / Pinocchio's visualizer (library code prints nothing)."""
    with contextlib.redirect_stdout(io.StringIO()):
        yield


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
            to what it shows) instead of an in-process :class:`OfflineWindow`.

    Returns:
        The HTML text (its size in bytes is ``len(html.encode())``). It loads
        nothing from the network.
    """
    meshcat = _meshcat()
    from meshcat.animation import Animation

    scene = _Scene(result, fps, force_scale, geometry, camera)
    vis = meshcat.Visualizer(window=OfflineWindow()) if viewer is None else viewer
    scene.build(vis)
    anim = Animation(default_framerate=scene.fps)
    # scene.apply(anim.at_frame(vis, k), k) for every k, in array passes
    from .animation_tracks import record_frames

    record_frames(anim, vis, scene, _EXTRA_NODE, tuple(FORCE_COLORS))
    _prune_constant_tracks(anim)
    vis.set_animation(anim, play=play, repetitions=1)
    html = vis.static_html()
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
    meshcat = _meshcat()
    speed = float(speed)
    if not (speed > 0 and math.isfinite(speed)):
        raise ConfigurationError(f"speed must be a positive number, got {speed!r}")
    scene = _Scene(result, fps, force_scale, geometry, camera)
    if viewer is None:
        with _quiet():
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
