"""Old import path of :mod:`ttcaf_pin.estimation.corrected` (kept working)."""

import sys

from .estimation import corrected as _module

sys.modules[__name__] = _module
