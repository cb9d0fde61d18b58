"""The frames of a recorded Meshcat animation, in array passes (issue 25).

:func:`~ttcaf_pin.io.recording.record_animation` used to record frame ``k`` by
handing the scene a ``meshcat.animation.AnimationFrameVisualizer``: every
``set_transform`` computed a quaternion (an eigen-decomposition per matrix,
``meshcat.transformations.quaternion_from_matrix``) and inserted the key into
a list by bisection, and the force arrows were placed one frame at a time. The
same tracks now come from :func:`record_frames`:

- the robot is still placed frame by frame by Pinocchio's visualizer
  (``display(q)``, whatever geometry it has), through a :class:`_Capture`
  that only keeps each node's 4 x 4 matrix;
- the arrows' transforms and scales are computed for all frames at once;
- every quaternion comes from one batched ``numpy.linalg.eigh`` of the same
  symmetric 4 x 4 matrices meshcat builds, so the values are meshcat's.

The clips, tracks and their order are those of the frame-by-frame recording
(``tests/test_animation_tracks.py`` compares the two).
"""

from __future__ import annotations

import numpy as np

__all__ = ["record_frames", "quaternions_from_matrices", "rotations_y_to"]


def quaternions_from_matrices(R: np.ndarray) -> np.ndarray:
    """``meshcat.transformations.quaternion_from_matrix`` of each ``R[i]`` (its
    upper-left 3 x 3 block), as ``(N, 4)`` rows ``(w, x, y, z)`` with ``w >= 0``."""
    R = np.asarray(R, dtype=float)
    m00, m01, m02 = R[:, 0, 0], R[:, 0, 1], R[:, 0, 2]
    m10, m11, m12 = R[:, 1, 0], R[:, 1, 1], R[:, 1, 2]
    m20, m21, m22 = R[:, 2, 0], R[:, 2, 1], R[:, 2, 2]
    K = np.zeros((R.shape[0], 4, 4))
    K[:, 0, 0] = m00 - m11 - m22
    K[:, 1, 0], K[:, 1, 1] = m01 + m10, m11 - m00 - m22
    K[:, 2, 0], K[:, 2, 1], K[:, 2, 2] = m02 + m20, m12 + m21, m22 - m00 - m11
    K[:, 3, 0], K[:, 3, 1], K[:, 3, 2] = m21 - m12, m02 - m20, m10 - m01
    K[:, 3, 3] = m00 + m11 + m22
    K /= 3.0
    w, V = np.linalg.eigh(K)  # lower triangle, as meshcat's call
    best = np.argmax(w, axis=1)
    q = V[np.arange(R.shape[0]), :, best][:, [3, 0, 1, 2]]
    q[q[:, 0] < 0.0] *= -1.0
    return q


def rotations_y_to(d: np.ndarray) -> np.ndarray:
    """:func:`~ttcaf_pin.io.scene_geometry.rotation_y_to` of each unit row of ``d``:
    ``(N, 3, 3)`` rotations whose y column is ``d[i]`` (the smallest rotation from y;
    Eigen's ``AngleAxis::toRotationMatrix`` formula)."""
    d = np.asarray(d, dtype=float)
    n = d.shape[0]
    out = np.tile(np.eye(3), (n, 1, 1))
    c = d[:, 1]
    out[c < -1.0 + 1e-12] = np.diag([1.0, -1.0, -1.0])
    gen = (c <= 1.0 - 1e-12) & (c >= -1.0 + 1e-12)
    if gen.any():
        dg = d[gen]
        axis = np.cross(np.array([0.0, 1.0, 0.0]), dg)
        axis /= np.linalg.norm(axis, axis=1)[:, None]
        ang = np.arccos(np.clip(c[gen], -1.0, 1.0))
        s, co = np.sin(ang), np.cos(ang)
        sa = s[:, None] * axis
        ca = (1.0 - co)[:, None] * axis
        R = np.empty((dg.shape[0], 3, 3))
        t = ca[:, 0] * axis[:, 1]
        R[:, 0, 1], R[:, 1, 0] = t - sa[:, 2], t + sa[:, 2]
        t = ca[:, 0] * axis[:, 2]
        R[:, 0, 2], R[:, 2, 0] = t + sa[:, 1], t - sa[:, 1]
        t = ca[:, 1] * axis[:, 2]
        R[:, 1, 2], R[:, 2, 1] = t - sa[:, 0], t + sa[:, 0]
        diag = ca * axis + co[:, None]
        R[:, 0, 0], R[:, 1, 1], R[:, 2, 2] = diag[:, 0], diag[:, 1], diag[:, 2]
        out[gen] = R
    return out


class _Capture:
    """Stands in for the viewer while Pinocchio's visualizer displays one frame:
    keeps the matrix each node is given (``store[path][k]``)."""

    __slots__ = ("path", "store", "frame")

    def __init__(self, path, store: dict, frame: list):
        self.path, self.store, self.frame = path, store, frame

    def __getitem__(self, name: str) -> _Capture:
        return _Capture(self.path.append(name), self.store, self.frame)

    def set_transform(self, matrix) -> None:
        self.store.setdefault(self.path, {})[self.frame[0]] = np.asarray(matrix, dtype=float)

    def set_property(self, *args) -> None:  # pragma: no cover - display() sets transforms only
        raise NotImplementedError("the robot's display set a property: record frame by frame")


def _clip(anim, path):
    from meshcat.animation import AnimationClip

    if path not in anim.clips:
        anim.clips[path] = AnimationClip(fps=anim.default_framerate)
    return anim.clips[path]


def _track(anim, path, name: str, jstype: str, values: np.ndarray) -> None:
    from meshcat.animation import AnimationTrack

    frames = list(range(values.shape[0]))
    _clip(anim, path).tracks[name] = AnimationTrack(name, jstype, frames, values.tolist())


def _transforms(anim, path, T: np.ndarray) -> None:
    """What ``set_transform(T[k])`` at every frame ``k`` records: position and quaternion."""
    _track(anim, path, "position", "vector3", T[:, :3, 3])
    q = quaternions_from_matrices(T[:, :3, :3])
    _track(anim, path, "quaternion", "quaternion", q[:, [1, 2, 3, 0]])


def record_frames(anim, vis, scene, extra_node: str, force_keys) -> None:
    """Record every frame of ``scene`` (a :class:`~ttcaf_pin.io.scene.Scene` after ``build``) into
    the ``meshcat.animation.Animation`` ``anim``: the tracks
    ``scene.apply(anim.at_frame(vis, k), k)`` records for each ``k``.

    ``extra_node``: the scene's node of the arrows (``vis[extra_node]["forces"][key]``),
    ``force_keys``: the arrows, in the order they are placed.
    """
    n_frames = len(scene.frame_times)
    viz = scene.viz
    store: dict = {}
    frame = [0]
    live = viz.viewer
    viz.viewer = _Capture(vis.path, store, frame)
    try:
        for k in range(n_frames):
            frame[0] = k
            viz.display(scene.q[k])
    finally:
        viz.viewer = live
    for path, mats in store.items():
        if len(mats) != n_frames:  # pragma: no cover - a node placed on some frames only
            raise RuntimeError(f"{path.lower()} was placed on {len(mats)} of {n_frames} frames")
        _transforms(anim, path, np.array([mats[k] for k in range(n_frames)]))

    root = vis.path.append(extra_node).append("forces")
    p = scene.p_frames
    for key in force_keys:
        f = np.asarray(scene.forces[key], dtype=float)
        ok = np.all(np.isfinite(f), axis=1)  # a non-finite force: a zero-length arrow
        mag = np.linalg.norm(np.where(ok[:, None], f, 0.0), axis=1)
        big = mag > 1e-12
        d = np.where(big[:, None], f / np.where(big, mag, 1.0)[:, None], -scene.n)
        length = mag * scene.force_scale
        head_s = np.maximum(np.minimum(1.0, length / scene.head_len), 1e-6)
        shaft = np.maximum(length - head_s * scene.head_len, 1e-6)
        tip = p + scene.offsets[key]
        group = np.tile(np.eye(4), (n_frames, 1, 1))
        group[:, :3, :3] = rotations_y_to(d)
        group[:, :3, 3] = tip - length[:, None] * d
        arrow = root.append(key)
        _transforms(anim, arrow, group)
        ones = np.ones(n_frames)
        eye = np.tile(np.eye(4), (n_frames, 1, 1))
        _transforms(anim, arrow.append("shaft"), eye)
        _track(anim, arrow.append("shaft"), "scale", "vector3", np.c_[ones, shaft, ones])
        head = eye.copy()
        head[:, 1, 3] = shaft
        _transforms(anim, arrow.append("head"), head)
        _track(anim, arrow.append("head"), "scale", "vector3", np.c_[head_s, head_s, head_s])
