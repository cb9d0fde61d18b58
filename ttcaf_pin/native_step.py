"""Old import path of :mod:`ttcaf_pin.control.native_step` (kept working)."""

import sys

from .control import native_step as _module

sys.modules[__name__] = _module
