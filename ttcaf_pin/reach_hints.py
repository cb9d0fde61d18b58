"""Old import path of :mod:`ttcaf_pin.task.reach_hints` (kept working)."""

import sys

from .task import reach_hints as _module

sys.modules[__name__] = _module
