"""Old import path of :mod:`ttcaf_pin.estimation.tracking` (kept working)."""

import sys

from .estimation import tracking as _module

sys.modules[__name__] = _module
