"""Old import path of :mod:`ttcaf_pin.task.build` (kept working)."""

import sys

from ..task import build as _module

sys.modules[__name__] = _module
