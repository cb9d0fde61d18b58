"""Old import path of :mod:`ttcaf_pin.sim.check_phases` (kept working)."""

import sys

from .sim import check_phases as _module

sys.modules[__name__] = _module
