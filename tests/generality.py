"""Contact cases generated from each arm's own kinematics (the generality grid of issue 12).

For an arm, its reference posture, kept a tenth of each joint's range inside
its limits (the SO-100's sits on two of them; revolute angles first wrapped by
2 pi into the limits), puts the contact frame at ``p0``; three planes through
``p0`` are generated from the horizontal direction ``u`` from the base (first
joint) to ``p0``:

* ``wall``: outward normal ``-u`` (facing the robot), path vertical;
* ``table``: normal ``+z``, path horizontal, across ``u``;
* ``tilted``: normal ``(-u + z) / sqrt(2)`` (45 degrees), path up the slope;
* ``oblique`` (arms of 6 or more joints): normal tilted 35 degrees from vertical
  towards an azimuth 40 degrees off ``-u`` (the tool turns about two axes, which
  none of the other three planes asks), path up the slope. Issue 26: a held-out
  xarm7 plane tilted another way than the grid's failed where the grid passed.

Every run holds the default tool orientation (``orientation = "normal"``: the
arm's tool axis along the normal), so the plane must be in reach *with that
orientation*: the path is checked as a run finds it (the start configuration
from the same IK seeds, then IK along the path, inside the joint limits with a
2 % margin). Where the arm cannot follow it through ``p0`` the plane is moved
towards the base by 10, 20, 30 or 40 % of the horizontal reach, then away from
it by 10, 20 or 30 %, the first that is in reach (the Kinova cannot point its
tool down at its ``p0``, 0.74 m out: its table is moved 30 % in; the Panda
cannot point its hand out horizontally at its ``p0``, 0.31 m out, nor nearer:
its wall is moved out); ``ValueError`` when none is. A path direction the
arm cannot move along (the planar arm across its plane) is replaced by the
plane's other tangent, and the opposite sense (or the other tangent) is taken
when it keeps at least twice the distance to a singularity (the Kinova's wrist
aligns going up its wall). The path length is a fifth of the horizontal reach
``|p0 - base|`` (capped at 0.2 m), centred on the plane point; the desired
force is ``f_max (0.7 + 0.3 sin(pi t))`` with ``f_max`` a tenth of what the
weakest joint can push along the normal in the middle of the path (capped at
10 N); each contact law is sized from ``f_max`` (5 mm of penetration at
``f_max``) and from the arm's effective mass along the normal (the
Kelvin-Voigt damping is 0.3 of critical). The cases are deterministic:
nothing is random. Where the posture was moved, it seeds the inverse
kinematics (``robot.seed``).

Shared by ``tests/test_generality.py`` and ``benchmarks/generality_table.py``.
"""

from __future__ import annotations

import math

import numpy as np

ARMS = ("planar-2link", "ur3", "ur5", "ur10", "panda", "kinova", "xarm7", "z1", "so100")
PLANES = ("wall", "table", "tilted", "oblique")
#: The planes every arm gets; ``oblique`` needs a full orientation (6 or more joints).
PLANES_ANY_ARM = ("wall", "table", "tilted")
OBLIQUE_TILT, OBLIQUE_AZIMUTH = math.radians(35.0), math.radians(40.0)
CONTACTS = ("spring", "kelvin-voigt", "hunt-crossley")
ESTIMATORS = ("fuzzy", "momentum")
DURATION = 10.0
DEPTH = 5e-3  # m of penetration at the largest desired force


def _unit(x):
    x = np.asarray(x, dtype=float)
    return x / np.linalg.norm(x)


#: Share of each joint's range the reference posture keeps from its limits.
LIMIT_MARGIN = 0.1
#: Shifts of the plane towards the base (share of the horizontal reach; negative: away
#: from it) tried in turn when the arm cannot follow the path through ``p0`` with the
#: tool along the normal.
SHIFTS = (0.0, 0.1, 0.2, 0.3, 0.4, -0.1, -0.2, -0.3)


def posture_in_limits(robot):
    """The reference posture as angles, kept :data:`LIMIT_MARGIN` of each joint's range
    inside its limits (revolute angles first wrapped by 2 pi into them); ``(angles,
    changed)``. The SO-100's reference posture sits on two of its limits."""
    a = robot.angles_from_q(robot.posture)
    out = a.copy()
    for j in range(robot.nv):
        lo, hi = robot.lower[j], robot.upper[j]
        if not (lo - 1e-9 <= out[j] <= hi + 1e-9):
            for k in range(-3, 4):
                if lo <= a[j] + 2 * math.pi * k <= hi:
                    out[j] = a[j] + 2 * math.pi * k
                    break
        if math.isfinite(lo) and math.isfinite(hi):
            m = LIMIT_MARGIN * (hi - lo)
            out[j] = min(max(out[j], lo + m), hi - m)
    return out, bool(np.any(out != a))


def arm_geometry(robot) -> dict:
    """``p0`` (contact point at the posture), the base point and the horizontal ``u``."""
    import pinocchio as pin

    q = robot.q_from_angles(posture_in_limits(robot)[0])
    p0 = robot.frame_position(q)
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    base = data.oMi[1].translation.copy()
    d = p0 - base
    d[2] = 0.0
    if np.linalg.norm(d) < 1e-6:
        d = np.array([1.0, 0.0, 0.0])
    return {"p0": p0, "base": base, "u": _unit(d), "reach": float(np.linalg.norm(p0 - base))}


def plane_of(kind: str, u) -> tuple[np.ndarray, list[np.ndarray]]:
    """Outward normal and the preferred path directions (first choice first)."""
    z = np.array([0.0, 0.0, 1.0])
    across = _unit(np.cross(z, u))
    if kind == "wall":
        n = -u
        return n, [z, across]
    if kind == "table":
        return z, [across, u]
    if kind == "tilted":
        n = _unit(-u + z)
        up = _unit(np.cross(across, n))
        return n, [up, across]
    if kind == "oblique":
        side = math.cos(OBLIQUE_AZIMUTH) * (-u) + math.sin(OBLIQUE_AZIMUTH) * across
        n = _unit(math.cos(OBLIQUE_TILT) * z + math.sin(OBLIQUE_TILT) * side)
        up = _unit(np.cross(np.cross(n, z), n)) if abs(n[2]) < 1.0 else across
        return n, [up, _unit(np.cross(n, up))]
    raise ValueError(kind)


def planes_for(robot) -> tuple[str, ...]:
    """The planes of the grid this arm gets (:data:`PLANES`; ``oblique`` for 6+ joints)."""
    return PLANES if robot.nv >= 6 else PLANES_ANY_ARM


def _path_margin(robot, seed, normal, start, end) -> tuple[float, np.ndarray | None]:
    """How far a straight path stays from singularities, with the tool as a run holds it.

    The start configuration is found as a run finds it (several IK seeds from
    ``seed``, the default ``orientation = "normal"``), then the path is followed
    by IK continuation at nine points: the smallest singular value of the task
    Jacobian (6-D for arms of 6 or more joints) over them, 0 when a point is not
    reached or a joint comes within 2 % of its range of a limit; and the
    configuration at the path's middle (``None`` when not reached)."""
    import pinocchio as pin

    from ttcaf_pin.exceptions import UnreachablePath
    from ttcaf_pin.reference import inverse_kinematics, start_configuration

    try:
        q, R = start_configuration(robot, start, "normal", normal, seed)
    except UnreachablePath:
        return 0.0, None
    span = np.where(np.isfinite(robot.upper - robot.lower), robot.upper - robot.lower, np.inf)
    out, q_mid = math.inf, None
    for i, s in enumerate(np.linspace(0.0, 1.0, 9)):
        try:
            q = inverse_kinematics(robot, start + s * (end - start), R, q)
        except UnreachablePath:
            return 0.0, None
        if not robot.within_limits(robot.angles_from_q(q)):
            return 0.0, None
        a = robot.angles_from_q(q)
        if np.any(np.minimum(a - robot.lower, robot.upper - a) < 0.02 * span):
            return 0.0, None
        J = pin.computeFrameJacobian(
            robot.model, robot.data, q, robot.frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        J = J if robot.nv >= 6 else J[:3]
        out = min(out, float(np.linalg.svd(J, compute_uv=False)[-1]))
        if i == 4:
            q_mid = q.copy()
    return out, q_mid


_GEOMETRY: dict = {}


def plane_in_reach(robot, arm: str, plane: str) -> dict:
    """The plane point, normal, path and the configuration at the path's middle.

    Through ``p0`` when the arm can follow the path there with its tool along the
    normal; else the plane is moved along ``u`` by the first of :data:`SHIFTS`
    (a share of the horizontal reach) where it can (the Kinova cannot point down
    at ``p0``, 0.74 m out). Raises ``ValueError`` when no shift is in reach.
    """
    key = (arm, plane)
    if key in _GEOMETRY:
        return _GEOMETRY[key]
    g = arm_geometry(robot)
    n, dirs = plane_of(plane, g["u"])
    angles, _ = posture_in_limits(robot)
    q_ref = robot.q_from_angles(angles)
    J = robot.frame_jacobian(q_ref)
    Jp = np.linalg.pinv(J, rcond=1e-8)

    def movable(t):
        return float(np.linalg.norm(J @ (Jp @ t)))

    length = min(0.2, 0.2 * g["reach"])
    cands = [d for d in dirs if movable(d) > 0.99] or dirs[:1]
    cands = [s * d for d in cands for s in (1.0, -1.0)]
    horiz = g["reach"] if plane != "table" else float(np.linalg.norm((g["p0"] - g["base"])[:2]))
    for shift in SHIFTS:
        p0 = g["p0"] - shift * horiz * g["u"]
        # Away from singularities (wrist ones included): the first direction
        # unless another keeps twice its margin.
        res = [
            _path_margin(robot, q_ref, n, p0 - 0.5 * length * d, p0 + 0.5 * length * d)
            for d in cands
        ]
        margins = [m for m, _ in res]
        best = int(np.argmax(margins))
        if margins[best] <= 0.0:
            continue
        i = 0 if margins[0] >= 0.5 * margins[best] else best
        t = cands[i]
        out = {
            "point": p0,
            "normal": n,
            "start": p0 - 0.5 * length * t,
            "end": p0 + 0.5 * length * t,
            "q_mid": res[i][1],
            "seed": angles if posture_in_limits(robot)[1] else None,
            "shift": shift,
        }
        _GEOMETRY[key] = out
        return out
    raise ValueError(
        f"{arm}: no {plane} plane in reach with the tool along the normal "
        f"(shifts {SHIFTS} of the reach towards the base tried)"
    )


def case(arm: str, plane: str, contact: str, estimator: str, robot=None) -> dict:
    """The scenario dict (TOML layout) of one grid cell."""
    from ttcaf_pin.robot import load_robot

    robot = robot or load_robot(arm)
    geo = plane_in_reach(robot, arm, plane)
    n, q_c = geo["normal"], geo["q_mid"]
    J = robot.frame_jacobian(q_c)
    # the force the weakest joint allows along the normal, in the middle of the path
    lever = np.abs(J.T @ n)
    eff = robot.effort_limit
    ok = (lever > 1e-6) & np.isfinite(eff)
    f_cap = float(np.min(eff[ok] / lever[ok])) if ok.any() else 100.0
    f_max = min(10.0, 0.1 * f_cap)
    f_max = float(f"{f_max:.2g}")
    Minv = np.linalg.inv(robot.compute(q_c, np.zeros(robot.nv)).M)
    m_eff = 1.0 / float(n @ J @ Minv @ J.T @ n)
    env: dict = {"model": contact}
    k_lin = f_max / DEPTH
    if contact == "spring":
        env["stiffness"] = float(f"{k_lin:.3g}")
    elif contact == "kelvin-voigt":
        env["stiffness"] = float(f"{k_lin:.3g}")
        env["damping"] = float(f"{0.6 * math.sqrt(k_lin * m_eff):.3g}")
    else:
        env["stiffness"] = float(f"{f_max / DEPTH**1.5:.3g}")
        env["damping"] = 0.3
        env["exponent"] = 1.5
    rob: dict = {"model": arm}
    if geo["seed"] is not None:  # the IK seed the posture moved inside the limits
        rob["seed"] = [float(x) for x in geo["seed"]]
    return {
        "name": f"{arm}-{plane}-{contact}-{estimator}",
        "duration": DURATION,
        "robot": rob,
        "surface": {"point": [float(x) for x in geo["point"]], "normal": [float(x) for x in n]},
        "environment": env,
        "task": {
            "start": [float(x) for x in geo["start"]],
            "end": [float(x) for x in geo["end"]],
            "period": DURATION,
            "force": {"offset": 0.7 * f_max, "amplitude": 0.3 * f_max, "frequency": 0.5},
        },
        "controller": {"type": "ttcaf"},
        "estimator": {"type": estimator},
    }


#: Arms with fewer than 6 joints (no ``oblique`` plane for them).
FEW_JOINTS = ("planar-2link", "so100")


def grid(arms=ARMS):
    """Every (arm, plane, contact, estimator) cell, in a fixed order."""
    for arm in arms:
        for plane in PLANES_ANY_ARM if arm in FEW_JOINTS else PLANES:
            for contact in CONTACTS:
                for est in ESTIMATORS:
                    yield arm, plane, contact, est


def representative(arms=ARMS):
    """One cell per (arm, estimator): plane and contact rotate with the arm's index,
    so that across the arms every plane meets every contact law with both estimators."""
    for i, arm in enumerate(arms):
        for j, est in enumerate(ESTIMATORS):
            yield arm, PLANES[(i + j) % 3], CONTACTS[(i + 2 * j) % 3], est


def run_case(d: dict, duration: float | None = None, measurement: str = "realistic") -> dict:
    """Run one scenario dict; returns its metrics (``diverged`` set on a divergence).

    ``measurement``: ``[simulation] measurement`` (default ``"realistic"``: what a real
    robot's sensors give, issue 27)."""
    from ttcaf_pin.exceptions import SimulationDiverged
    from ttcaf_pin.scenario import Scenario

    d = dict(d)
    if duration is not None:
        d["duration"] = duration
    d["simulation"] = {**d.get("simulation", {}), "measurement": measurement}
    sc = Scenario.from_dict(d)
    try:
        res = sc.run()
    except SimulationDiverged as exc:
        return {"name": d["name"], "diverged": exc.time, "force_error_peak_pct": math.inf}
    m = dict(res.metrics)
    m["diverged"] = None
    return m
