"""Old import path of :mod:`ttcaf_pin.io.path_figure` (kept working)."""

import sys

from ..io import path_figure as _module

sys.modules[__name__] = _module
