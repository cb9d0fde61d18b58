"""Old import path of :mod:`ttcaf_pin.task.approach` (kept working)."""

import sys

from .task import approach as _module

sys.modules[__name__] = _module
