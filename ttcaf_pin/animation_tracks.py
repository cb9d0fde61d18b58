"""Old import path of :mod:`ttcaf_pin.io.animation_tracks` (kept working)."""

import sys

from .io import animation_tracks as _module

sys.modules[__name__] = _module
