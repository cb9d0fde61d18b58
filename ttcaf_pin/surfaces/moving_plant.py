"""Old import path of :mod:`ttcaf_pin.sim.moving_plant` (kept working)."""

import sys

from ..sim import moving_plant as _module

sys.modules[__name__] = _module
