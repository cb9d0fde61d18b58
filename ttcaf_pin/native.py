"""Old import path of :mod:`ttcaf_pin.sim.native` (kept working)."""

import sys

from .sim import native as _module

sys.modules[__name__] = _module
