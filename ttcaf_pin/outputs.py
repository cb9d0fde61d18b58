"""Old import path of :mod:`ttcaf_pin.io.outputs` (kept working)."""

import sys

from .io import outputs as _module

sys.modules[__name__] = _module
