"""The torque the reference needs against the joints' effort limits (the pre-run check).

On the reference ``(q_d, v_d, a_d)`` with the contact force ``f`` the law applies
``tau_ref = M a_d + h + J^T f`` (the feedback terms vanish there). Where
``|tau_ref_j|`` exceeds joint ``j``'s effort limit the reference cannot be
followed: the law's torque is clipped whatever the gains. Two consequences for
:mod:`ttcaf_pin.sim.check`:

* a linearisation point there is linearised **unclipped** (the law's own loop,
  which is what the gains decide): clipped, the saturated joint has no feedback
  at all in the linearisation, its double integrator is neutral (two
  eigenvalues at 1) and the coupling splits them into a pair ``1 +- s``
  (measured on the 2 mm wavy plate: 1.0113 / 0.9889 on the Panda, 1.0073 on the
  UR5, 0.92 unclipped), an "instability" of a state the loop leaves within a
  sample or two, which no gain causes and halving one does not cure;
* the saturation is reported as what it is (:func:`reference_torque_need`,
  :func:`saturation_warning`): the joint, how many times its limit, when, and
  on a curved surface whose normal the tool follows, the tool's angular
  acceleration on the reference (``v^2`` times the rate of change of the
  curvature along the path: on short waves it is the wrist that cannot follow).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..control.terms import EffortLimit

__all__ = [
    "TorqueNeed",
    "reference_torque",
    "point_saturation",
    "unclipped",
    "reference_torque_need",
    "saturation_warning",
]


@dataclass
class TorqueNeed:
    """The largest torque the reference needs, relative to the effort limits.

    Attributes:
        ratio: ``max_j |tau_ref_j| / limit_j`` at its worst sample (0 with no finite limit).
        joint: Name of that joint.
        t: Time of that sample (s).
        fraction: Share of the samples looked at where some ``|tau_ref_j| > limit_j``.
        angular_acceleration: Largest angular acceleration of the contact frame on
            the reference (rad/s^2; ``nan`` when not computed).
    """

    ratio: float
    joint: str
    t: float
    fraction: float
    angular_acceleration: float = math.nan


def reference_torque(robot, plant, q, v, a, f: np.ndarray | None = None) -> np.ndarray:
    """``M a + h + J^T f`` (nv, N m): the law's torque on the reference ``(q, v, a)``,
    ``f`` the force the robot applies there (world, N; default the plant's contact force:
    ``plant`` may then be ``None``)."""
    if f is None:
        f, _, _, _ = plant.contact_force(q, v)
    terms = robot.compute(q, v)
    return terms.M @ a + terms.h + f @ terms.J


def point_saturation(robot, plant, q, v, a) -> str:
    """``"'joint' x ratio"`` when the torque of the reference ``(q, v, a)`` exceeds an
    effort limit (the largest ``|tau_ref_j| / limit_j``), else ``""``."""
    lim = np.asarray(robot.effort_limit, dtype=float)
    ratio = np.abs(reference_torque(robot, plant, q, v, a)) / lim
    j = int(np.argmax(ratio))
    return f"{robot.joint_names[j]!r} x {ratio[j]:.3g}" if ratio[j] > 1.0 else ""


def unclipped(ctrl, saturated: str):
    """``ctrl`` without its effort limit when the point saturates (``saturated`` not
    empty), to be linearised there: clipped, the saturated joint has no feedback (a
    neutral double integrator that the coupling splits into ``1 +- s``)."""
    if saturated:
        ctrl.effort_limit = EffortLimit(np.full(ctrl.robot.nv, math.inf))
    return ctrl


def reference_torque_need(robot, plant, traj, n_samples: int = 400, force_at=None) -> TorqueNeed:
    """The torque the planned joint trajectory ``traj`` needs (``n_samples`` samples
    of it, every sample when shorter) against ``robot.effort_limit``; ``force_at(k)``
    (optional) gives sample ``k``'s contact force (world, N) instead of ``plant``'s."""
    lim = np.asarray(robot.effort_limit, dtype=float)
    ok = np.isfinite(lim) & (lim > 0)
    n = len(traj)
    ks = range(0, n, max(1, n // n_samples))
    worst, worst_k, worst_j, over, count, alpha = 0.0, 0, 0, 0, 0, 0.0
    for k in ks:
        q, v, a = traj.q[k], traj.v[k], traj.a[k]
        if ok.any():
            f = None if force_at is None else force_at(k)
            r = np.abs(reference_torque(robot, plant, q, v, a, f))[ok] / lim[ok]
            j = int(np.argmax(r))
            over += int(r[j] > 1.0)
            if r[j] > worst:
                worst, worst_k, worst_j = float(r[j]), k, int(np.flatnonzero(ok)[j])
        count += 1
        pin.forwardKinematics(robot.model, robot.data, q, v, a)
        acc = pin.getFrameClassicalAcceleration(
            robot.model, robot.data, robot.frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        alpha = max(alpha, float(np.linalg.norm(acc.angular)))
    return TorqueNeed(
        ratio=worst,
        joint=robot.joint_names[worst_j] if ok.any() else "",
        t=worst_k * traj.dt,
        fraction=over / max(count, 1),
        angular_acceleration=alpha,
    )


def saturation_warning(need: TorqueNeed, task) -> str | None:
    """The check's warning for a reference beyond the effort limits, or ``None``."""
    if not need.ratio > 1.0:
        return None
    msg = (
        f"check: the reference needs {need.ratio:.3g} times joint {need.joint!r}'s effort "
        f"limit at t = {need.t:.2f} s (M qdd_d + h + J^T f on the reference; over the "
        f"limit at {100.0 * need.fraction:.2g} % of the path): the law's torque is clipped "
        "there whatever the gains, the arm leaves the reference and the force with it "
        "(the loop check linearises those points unclipped)"
    )
    if getattr(task, "follow_normal", None) is not None and getattr(task, "curved", False):
        msg += (
            f'; the tool turns with the surface\'s normal (task.orientation = "normal") at '
            f"up to {need.angular_acceleration:.3g} rad/s^2 (the path's speed squared times "
            "the change of the surface's curvature along it): set task.orientation = "
            '"keep" (or a fixed rotation), or slow the path'
        )
    else:
        msg += "; slow the path (task.period / task.speed)"
    return msg
