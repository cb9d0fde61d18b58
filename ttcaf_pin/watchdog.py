"""Old import path of :mod:`ttcaf_pin.control.watchdog` (kept working)."""

import sys

from .control import watchdog as _module

sys.modules[__name__] = _module
