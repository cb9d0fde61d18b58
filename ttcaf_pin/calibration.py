"""Old import path of :mod:`ttcaf_pin.scenario.calibration` (kept working)."""

import sys

from .scenario import calibration as _module

sys.modules[__name__] = _module
