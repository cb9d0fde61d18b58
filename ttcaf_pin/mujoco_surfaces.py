"""Old import path of :mod:`ttcaf_pin.sim.mujoco_surfaces` (kept working)."""

import sys

from .sim import mujoco_surfaces as _module

sys.modules[__name__] = _module
