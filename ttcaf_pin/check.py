"""Old import path of :mod:`ttcaf_pin.sim.check` (kept working)."""

import sys

from .sim import check as _module

sys.modules[__name__] = _module
