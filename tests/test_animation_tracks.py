"""The animation's frames in array passes (issue 25) against the frame-by-frame recording.

Oracle: ``_Scene.apply(anim.at_frame(vis, k), k)`` for every frame (meshcat's own
``AnimationFrameVisualizer``: a quaternion per matrix, keys inserted one by one).
:func:`~ttcaf_pin.animation_tracks.record_frames` must give the same clips, in the
same order, with the same tracks, frames and values (1e-12), on the paper's arm
(primitives), a stick figure (a URDF without visuals), forces that vanish or are
not finite, and the arrow pointing straight along or against y.
"""

from __future__ import annotations

import numpy as np
import pytest
from viz_helpers import synthetic_result

from ttcaf_pin.animation_tracks import quaternions_from_matrices, rotations_y_to
from ttcaf_pin.recording import _EXTRA_NODE, FORCE_COLORS, OfflineWindow, _rotation_y_to, _Scene


def _both(result):
    import meshcat
    from meshcat.animation import Animation

    from ttcaf_pin.animation_tracks import record_frames

    out = []
    for bulk in (False, True):
        scene = _Scene(result, 30.0, None, "visual", None)
        vis = meshcat.Visualizer(window=OfflineWindow())
        scene.build(vis)
        anim = Animation(default_framerate=scene.fps)
        if bulk:
            record_frames(anim, vis, scene, _EXTRA_NODE, tuple(FORCE_COLORS))
        else:
            for k in range(len(scene.frame_times)):
                scene.apply(anim.at_frame(vis, k), k)
        out.append(anim)
    return out


def _assert_same(ref, new):
    assert [p.lower() for p in new.clips] == [p.lower() for p in ref.clips]
    worst = 0.0
    for path, clip in ref.clips.items():
        other = new.clips[path]
        assert list(other.tracks) == list(clip.tracks), path.lower()
        for name, tr in clip.tracks.items():
            o = other.tracks[name]
            assert o.jstype == tr.jstype and o.frames == tr.frames
            a, b = np.asarray(tr.values, dtype=float), np.asarray(o.values, dtype=float)
            assert a.shape == b.shape
            worst = max(worst, float(np.abs(a - b).max()))
    print(f"\n[animation tracks] {len(ref.clips)} clips, max |diff| {worst:.3g}")
    assert worst <= 1e-12


def test_bulk_frames_equal_frame_by_frame_paper_arm():
    run = synthetic_result(duration=2.0)
    n = run.t.size
    run.f_hat = run.f_hat.copy()
    run.f_hat[n // 3 : n // 2] = 0.0  # a vanishing estimate: the arrow falls back to -n
    run.f_hat[n // 2 + 5] = np.nan  # a non-finite sample
    ref, new = _both(run)
    _assert_same(ref, new)


def test_bulk_frames_equal_frame_by_frame_stick_figure():
    run = synthetic_result(duration=1.0)
    run.robot.visual_model = None
    run.robot.collision_model = None
    _assert_same(*_both(run))


def test_rotations_and_quaternions_equal_the_per_matrix_ones():
    import meshcat.transformations as tf

    rng = np.random.default_rng(3)
    d = rng.standard_normal((200, 3))
    d = np.vstack([d, [[0, 1, 0], [0, -1, 0], [0, -1 + 1e-13, 0], [1, 0, 0]]])
    d /= np.linalg.norm(d, axis=1)[:, None]
    R = rotations_y_to(d)
    ref = np.array([_rotation_y_to(x) for x in d])
    np.testing.assert_allclose(R, ref, rtol=0, atol=1e-15)
    q = quaternions_from_matrices(R)
    qref = np.array([tf.quaternion_from_matrix(np.pad(x, (0, 1))) for x in ref])
    np.testing.assert_allclose(q, qref, rtol=0, atol=1e-15)


@pytest.mark.parametrize("d", [[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]])
def test_arrow_along_y(d):
    np.testing.assert_array_equal(rotations_y_to(np.array([d]))[0], _rotation_y_to(np.array(d)))


def test_lean_visualizer_import_leaves_pinocchio_visualize_importable():
    """In a fresh interpreter: the Meshcat visualizer class without trimesh, and a later
    ordinary ``import pinocchio.visualize`` complete (its submodules as attributes)."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from ttcaf_pin.lean_imports import meshcat_visualizer_class\n"
        "M = meshcat_visualizer_class()\n"
        "assert M.__name__ == 'MeshcatVisualizer' and meshcat_visualizer_class() is M\n"
        "assert 'trimesh' not in sys.modules\n"
        "assert not [k for k in sys.modules if k.startswith('pinocchio.visualize')]\n"
        "import pinocchio.visualize as pv\n"
        "assert pv.meshcat_visualizer.MeshcatVisualizer is pv.MeshcatVisualizer\n"
        "assert pv.base_visualizer.BaseVisualizer is pv.BaseVisualizer\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
