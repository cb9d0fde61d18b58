"""Old import path of :mod:`ttcaf_pin.sim.check_contact` (kept working)."""

import sys

from .sim import check_contact as _module

sys.modules[__name__] = _module
