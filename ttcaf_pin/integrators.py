"""Old import path of :mod:`ttcaf_pin.sim.integrators` (kept working)."""

import sys

from .sim import integrators as _module

sys.modules[__name__] = _module
