"""Old import path of :mod:`ttcaf_pin.sim.mujoco_plant` (kept working)."""

import sys

from .sim import mujoco_plant as _module

sys.modules[__name__] = _module
