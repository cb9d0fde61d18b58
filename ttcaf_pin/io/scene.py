"""The animation's scene, computed once from a result: robot geometry, surface, force
arrows (N -> m by ``force_scale``, m/N), contact-point traces (m), camera; and each
frame's update (:meth:`Scene.apply`). :mod:`ttcaf_pin.io.recording` plays it."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigurationError
from .meshcat_offline import import_meshcat, quiet
from .scene_geometry import (
    geometry_points,
    homogeneous,
    nice_number,
    plane_basis,
    rotation_y_to,
    stick_figure,
    with_computed_normals,
)

__all__ = ["Scene", "FORCE_COLORS", "TRACE_COLORS", "EXTRA_NODE", "place", "result_array"]

#: Arrow colours (0xRRGGBB) by log name: desired, true, estimated force.
FORCE_COLORS: dict[str, int] = {"f_d": 0x2CA02C, "f": 0xD62728, "f_hat": 0x1F77B4}
#: Trace colours (0xRRGGBB): reference and actual contact point.
TRACE_COLORS: dict[str, int] = {"p_ref": 0x2CA02C, "p": 0xD62728}
#: The Meshcat node (under ``/meshcat``) holding the surface, traces and arrows.
EXTRA_NODE = "ttcaf"
_SURFACE_COLOR = 0xA8B0BC
_SURFACE_OPACITY = 0.35
_BACKGROUND = [0.97, 0.97, 0.97]
_COLLISION_COLOR = [0.62, 0.66, 0.72, 1.0]
_ROBOT_NODE = "robot"


def result_array(result, name: str, n: int, width: int) -> np.ndarray:
    """``result.<name>`` as an ``(n, width)`` float array (a 1-D one when ``width`` is 1)."""
    a = np.asarray(getattr(result, name), dtype=float)
    if a.ndim == 1 and width == 1:
        a = a.reshape(-1, 1)
    if a.shape != (n, width):
        raise ConfigurationError(f"result.{name} has shape {a.shape}, expected ({n}, {width})")
    return a


class Scene:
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
        q = result_array(result, "q", n, robot.nq)
        self.p = result_array(result, "p", n, 3)
        self.p_ref = result_array(result, "p_ref", n, 3)
        forces = {k: result_array(result, k, n, 3) for k in FORCE_COLORS}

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
            self.geom_model, self.geom_color = stick_figure(model, robot.frame_id, stick_r), None
        self.geom_model = with_computed_normals(self.geom_model)

        # ... and the robot's geometry (its bounding boxes) on up to 60 frames.
        sample = self.q[:: max(1, len(self.q) // 60)]
        pts = np.vstack([pts, geometry_points(model, self.geom_model, sample)])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        self.center = (lo + hi) / 2
        self.radius = max(float(np.linalg.norm(hi - lo)) / 2, 0.2)
        R = self.radius

        # Surface.
        self.p0, self.n, self.t1, self.t2 = plane_basis(result.plane)
        self.surface = result.plane

        # Arrows: sizes relative to the scene, scale N -> m.
        self.shaft_r = 0.01 * R
        self.head_r = 0.025 * R
        self.head_len = 0.065 * R
        fmax = max(
            float(np.nanmax(np.linalg.norm(v, axis=1), initial=0.0)) for v in forces.values()
        )
        if force_scale is None:
            force_scale = nice_number(0.3 * R / fmax) if fmax > 0 else nice_number(0.1 * R)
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
        import_meshcat()
        import meshcat.geometry as mg
        import meshcat.transformations as tf

        from ..lean_imports import meshcat_visualizer_class

        viz = meshcat_visualizer_class()(self.robot.model, None, self.geom_model)
        with quiet():
            viz.initViewer(viewer=vis)
            viz.loadViewerModel(rootNodeName=_ROBOT_NODE, visual_color=self.geom_color)
        self.viz = viz
        root = vis[EXTRA_NODE]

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
        from .surface_drawing import meshcat_object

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
             homogeneous(np.column_stack([self.t1, self.t2, self.n]), centre))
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
        root = node[EXTRA_NODE]["forces"]
        p = self.p_frames[k]
        for key in FORCE_COLORS:
            f = self.forces[key][k]
            mag = float(np.linalg.norm(f)) if np.all(np.isfinite(f)) else 0.0
            d = f / mag if mag > 1e-12 else -self.n
            length = mag * self.force_scale
            head_s = max(min(1.0, length / self.head_len), 1e-6)
            shaft = max(length - head_s * self.head_len, 1e-6)
            tip = p + self.offsets[key]
            group = homogeneous(rotation_y_to(d), tip - length * d)
            arrow = root[key]
            arrow.set_transform(group)
            place(arrow["shaft"], np.eye(4), [1.0, shaft, 1.0], animated)
            place(arrow["head"], homogeneous(None, [0.0, shaft, 0.0]), [head_s] * 3, animated)


def place(node, T: np.ndarray, scale, animated: bool) -> None:
    """Set a node's transform with a scale (an animation records scale apart)."""
    if animated:
        node.set_transform(T)
        node.set_property("scale", "vector3", [float(s) for s in scale])
    else:
        node.set_transform(T @ np.diag([*scale, 1.0]))
