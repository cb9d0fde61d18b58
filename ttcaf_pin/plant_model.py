"""Old import path of :mod:`ttcaf_pin.sim.plant_model` (kept working)."""

import sys

from .sim import plant_model as _module

sys.modules[__name__] = _module
