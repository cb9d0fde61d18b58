"""Old import path of :mod:`ttcaf_pin.scenario.compare` (kept working)."""

import sys

from .scenario import compare as _module

sys.modules[__name__] = _module
