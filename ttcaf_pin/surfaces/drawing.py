"""Old import path of :mod:`ttcaf_pin.io.surface_drawing` (kept working)."""

import sys

from ..io import surface_drawing as _module

sys.modules[__name__] = _module
