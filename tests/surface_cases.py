"""Curved-surface contact cases generated from each arm's own reach (issue 23).

From the arm's ``table`` geometry of :mod:`generality` (the contact point ``p0``
in reach with the tool along ``+z``, a path of length ``L`` through it along
``t``, the desired force sized from the arm's weakest joint, the contact law
sized for 5 mm at the largest force):

* ``sphere``: radius ``R = 0.25 |p0 - base|`` (the reach), top at ``p0``;
* ``cylinder``: the same radius, axis along ``t`` through ``p0 - R z``;
* ``mesh``: a closed triangle mesh of that sphere (icosphere, 5120 faces,
  written to a temporary STL), contact ``smooth``;

and on each a ``circle`` (center ``p0``, radius ``L / 4``, axis ``z``, one and
a half turns per run) or ``waypoints`` (``start``, ``p0 + 0.3 L (z x t)``,
``end``; speed ``1.5 L / duration``, blend ``L / 10``). Sensorless (momentum
observer), every other setting at its default.
"""

from __future__ import annotations

import os
import tempfile

import numpy as np
from generality import case as plane_case

SHAPES = ("sphere", "cylinder", "mesh")
PATHS = ("circle", "waypoints")
ARMS = ("ur5", "panda", "xarm7")


def case(arm: str, shape: str, path: str, duration: float, robot=None) -> dict:
    """The scenario dict of one cell."""
    from generality import arm_geometry

    from ttcaf_pin.robot import load_robot

    robot = robot or load_robot(arm)
    d = plane_case(arm, "table", "hunt-crossley", "momentum", robot=robot)
    p0 = np.array(d["surface"]["point"])
    z = np.array(d["surface"]["normal"])
    start, end = np.array(d["task"]["start"]), np.array(d["task"]["end"])
    L = float(np.linalg.norm(end - start))
    t = (end - start) / L
    R = 0.25 * arm_geometry(robot)["reach"]
    if shape == "sphere":
        surf = {"shape": "sphere", "center": (p0 - R * z).tolist(), "radius": R}
    elif shape == "cylinder":
        surf = {"shape": "cylinder", "point": (p0 - R * z).tolist(), "axis": t.tolist(),
                "radius": R}  # fmt: skip
    else:
        import trimesh

        tm = trimesh.creation.icosphere(subdivisions=4, radius=R)
        tm.apply_translation(p0 - R * z)
        f = os.path.join(tempfile.gettempdir(), f"ttcaf-surface-{arm}-{os.getpid()}.stl")
        tm.export(f)
        surf = {"shape": "mesh", "file": f, "smooth": True}
    force = d["task"]["force"]
    if path == "circle":
        task = {"path": "circle", "center": p0.tolist(), "radius": L / 4, "axis": z.tolist(),
                "period": duration / 1.5, "force": force}  # fmt: skip
    else:
        pts = [start, p0 + 0.3 * L * np.cross(z, t), end]
        task = {"path": "waypoints", "points": [[float(x) for x in p] for p in pts],
                "speed": 1.5 * L / duration, "blend": L / 10, "force": force}  # fmt: skip
    d.update(name=f"{arm}-{shape}-{path}", duration=duration, surface=surf, task=task)
    return d
