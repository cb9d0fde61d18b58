"""Old import path of :mod:`ttcaf_pin.io.approach_figure` (kept working)."""

import sys

from .io import approach_figure as _module

sys.modules[__name__] = _module
