"""Unknown-surface cases generated from each arm's own reach (``[belief] shape = "unknown"``).

Each arm's ``table`` plane of the generality grid (:mod:`generality`: in reach with the
tool along ``+z``, path horizontal, force and Kelvin-Voigt contact sized from the arm)
gives the path and the task; the truth is that plane tilted ``TILT`` degrees and moved
``offset`` m along ``+z`` from the path start (above: the tool meets it before the
guessed plane; below: past it), with Coulomb friction ``mu``. The controller is told
none of it: the guess is the horizontal plane through the path start. Tilts:

* ``along``: about the horizontal axis across the stroke: the truth rises along the
  path (what the example does);
* ``across``: about the stroke itself: the truth slopes sideways, the path stays level
  on it;
* ``oblique``: about the axis halfway between the two (azimuth 45 degrees).

Shared by ``tests/test_unknown_surface_grid.py`` and the figures of docs/surfaces.md.
"""

from __future__ import annotations

import math

import numpy as np
from generality import case as table_case

#: Every arm `ttcaf-pin robots` lists with a tool, but the planar 2-link (a 2-D arm: a tilt
#: across its plane is out of its reach) and the UR3 (this install loads the UR5 model
#: for it: the same cells twice).
ARMS = ("ur5", "panda", "xarm7", "ur10", "kinova", "z1", "so100")
TILTS = ("along", "across", "oblique")
TILT = 7.0  # degrees
OFFSETS = (3e-3, -5e-3)  # m along +z from the path start: above, below
FRICTIONS = (0.0, 0.3)
DURATION = 8.0  # s; metrics over the second half


def truth_normal(tilt: str, u, deg: float = TILT) -> np.ndarray:
    """The truth's outward normal: ``+z`` tilted ``deg`` degrees (``tilt``, module doc)
    for a stroke along the horizontal unit ``u``."""
    z = np.array([0.0, 0.0, 1.0])
    w = np.cross(z, u)  # across the stroke
    side = {"along": -u, "across": w, "oblique": (w - u) / math.sqrt(2.0)}[tilt]
    a = math.radians(deg)
    return math.cos(a) * z + math.sin(a) * side


def case(arm: str, tilt: str, offset: float, mu: float, duration: float = DURATION) -> dict:
    """The scenario dict of one cell."""
    d = table_case(arm, "table", "kelvin-voigt", "momentum")
    start, end = np.array(d["task"]["start"]), np.array(d["task"]["end"])
    u = end - start
    u[2] = 0.0
    u /= np.linalg.norm(u)
    n = truth_normal(tilt, u)
    d["name"] = f"{arm}-unknown-{tilt}-{offset * 1e3:+.0f}mm-mu{mu:g}"
    d["duration"] = duration
    d["task"]["period"] = duration
    d["surface"] = {
        "point": (start + offset * np.array([0.0, 0.0, 1.0])).tolist(),
        "normal": n.tolist(),
    }
    if mu:
        d["environment"]["friction"] = mu
    d["belief"] = {"shape": "unknown"}
    return d


def grid(arms=ARMS):
    """Every (arm, tilt, offset, mu) cell, in a fixed order."""
    for arm in arms:
        for tilt in TILTS:
            for off in OFFSETS:
                for mu in FRICTIONS:
                    yield arm, tilt, off, mu


def run(d: dict) -> dict:
    """Metrics of one case (``diverged`` set on a divergence, ``None`` otherwise)."""
    from ttcaf_pin.exceptions import SimulationDiverged
    from ttcaf_pin.scenario import Scenario

    try:
        m = dict(Scenario.from_dict(d).run().metrics)
    except SimulationDiverged as exc:
        return {"name": d["name"], "diverged": exc.time, "force_error_peak_pct": math.inf}
    m["diverged"] = None
    return m
