"""Old import path of :mod:`ttcaf_pin.scenario.preflight` (kept working)."""

import sys

from .scenario import preflight as _module

sys.modules[__name__] = _module
