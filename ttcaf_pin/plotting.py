"""Old import path of :mod:`ttcaf_pin.io.plotting` (kept working)."""

import sys

from .io import plotting as _module

sys.modules[__name__] = _module
