"""The simulator: plants (engines), the closed loop, its result and the pre-run check.

Layers, lowest first: :mod:`~ttcaf_pin.sim.integrators` (stability of the
integrators), :mod:`~ttcaf_pin.sim.plant_model` (the simulated arm when it is
not the URDF); :mod:`~ttcaf_pin.sim.plant_base` (the one plant base every
engine implements); the engines :mod:`~ttcaf_pin.sim.plant`,
:mod:`~ttcaf_pin.sim.moving_plant`, :mod:`~ttcaf_pin.sim.mujoco_plant` (with
:mod:`~ttcaf_pin.sim.mujoco_surfaces`); :mod:`~ttcaf_pin.sim.config`,
:mod:`~ttcaf_pin.sim.engine` (the plant a configuration names),
:mod:`~ttcaf_pin.sim.step_plan`, :mod:`~ttcaf_pin.sim.metrics`,
:mod:`~ttcaf_pin.sim.result`, :mod:`~ttcaf_pin.sim.run_warnings`; the loop
:mod:`~ttcaf_pin.sim.loop` (:func:`~ttcaf_pin.sim.loop.simulate`) on top. The
pre-run check (:mod:`~ttcaf_pin.sim.check`, with
:mod:`~ttcaf_pin.sim.check_contact` and :mod:`~ttcaf_pin.sim.check_phases`)
uses the plant and the step planner, not the loop.

The package imports none of its modules here (the contact law imports
:mod:`~ttcaf_pin.sim.integrators` without loading the simulator): import them
by name.
"""

__all__: list[str] = []
