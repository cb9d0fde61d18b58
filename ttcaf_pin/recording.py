"""Old import path of :mod:`ttcaf_pin.io.recording` (kept working), split in
:mod:`ttcaf_pin.io.recording`, :mod:`~ttcaf_pin.io.scene`, :mod:`~ttcaf_pin.io.scene_geometry`
and :mod:`~ttcaf_pin.io.meshcat_offline`: every public name, and the old private names
the tests import."""

from .io.meshcat_offline import OfflineWindow
from .io.recording import record_animation, show_live
from .io.scene import EXTRA_NODE, FORCE_COLORS, TRACE_COLORS, Scene
from .io.scene_geometry import geometry_points, rotation_y_to

__all__ = ["record_animation", "show_live", "OfflineWindow", "FORCE_COLORS", "TRACE_COLORS"]

# the old private names (tests/test_animation*.py)
_Scene = Scene
_EXTRA_NODE = EXTRA_NODE
_rotation_y_to = rotation_y_to
_geometry_points = geometry_points
