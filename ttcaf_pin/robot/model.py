"""The dynamics facade :class:`Robot`: one Pinocchio arm, evaluated per state into
:class:`RobotTerms` (SI units: kg m^2, N m, m, m/s, rad)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..exceptions import ConfigurationError, FrameNotFound

__all__ = ["Robot", "RobotTerms", "frame_id"]


def frame_id(model: pin.Model, name: str) -> int:
    """Index of the frame called ``name``; when several frames share the name
    (a fixed joint and the body it carries, as in the Z1's ``gripperStator``),
    the body / operational frame is chosen. Raises ``KeyError`` when absent."""
    ids = [i for i, f in enumerate(model.frames) if f.name == name]
    if not ids:
        raise KeyError(name)
    if len(ids) > 1:
        pref = (pin.FrameType.OP_FRAME, pin.FrameType.BODY)
        ids = [i for i in ids if model.frames[i].type in pref] or ids
    return ids[0]


@dataclass
class RobotTerms:
    """Everything a controller needs at one state, in preallocated arrays.

    Attributes:
        M: Joint-space inertia matrix (nv x nv), kg m^2.
        h: Nonlinear effects ``C v + g`` (nv), N m.
        Mdot: Time derivative of ``M``, ``C + C^T`` (nv x nv).
        J: Linear Jacobian of the contact point, world axes (3 x nv), m/rad.
        Jdot_v: ``Jdot v``, the contact point's acceleration at zero joint
            acceleration (3), m/s^2; filled only by ``Robot.compute(q, v, jdot_v=True)``.
        p: Contact point position in world (3), m.
        R: Contact frame orientation in world (3 x 3).
        pdot: Contact point velocity in world (3), m/s.
        J6: Full 6 x nv frame Jacobian (linear; angular), LOCAL_WORLD_ALIGNED.
        q: The configuration of the last :meth:`Robot.compute` (the caller's
            array, not a copy), for terms that need it (regressors).
    """

    M: np.ndarray
    h: np.ndarray
    Mdot: np.ndarray
    J: np.ndarray
    Jdot_v: np.ndarray
    p: np.ndarray
    R: np.ndarray
    pdot: np.ndarray
    J6: np.ndarray = field(repr=False)
    q: np.ndarray | None = field(default=None, repr=False)

    @classmethod
    def empty(cls, nv: int) -> RobotTerms:
        J6 = np.zeros((6, nv))
        return cls(
            M=np.zeros((nv, nv)),
            h=np.zeros(nv),
            Mdot=np.zeros((nv, nv)),
            J=J6[:3],  # a view: filling J6 fills J
            Jdot_v=np.zeros(3),
            p=np.zeros(3),
            R=np.eye(3),
            pdot=np.zeros(3),
            J6=J6,
        )


class Robot:
    """A Pinocchio arm with one contact frame.

    Build it with :func:`load_robot`. Attributes: ``model``, ``data``,
    ``visual_model``, ``collision_model`` (may be ``None``), ``frame`` (contact
    frame name), ``frame_id``, ``name``, ``nq``, ``nv``, ``joint_names``,
    ``effort_limit`` (N m or N, per dof; ``inf`` where the URDF gives none),
    ``lower``/``upper`` (angle limits per dof, ``+-inf`` for continuous joints),
    ``posture`` (a reference configuration, Pinocchio ``q``, inside the joint
    limits: see :meth:`_posture_within_limits`; ``posture_adjusted`` names the
    joints that were moved into them), ``revolute`` (per dof), ``urdf_path``,
    ``package_dirs``, ``locked_joints``, :attr:`tool_axis`.
    """

    def __init__(
        self,
        model: pin.Model,
        visual_model: pin.GeometryModel | None,
        collision_model: pin.GeometryModel | None,
        frame: str,
        name: str,
        posture: np.ndarray | None = None,
        urdf_path: Path | None = None,
        package_dirs: list[str] | None = None,
        locked_joints: list[str] | None = None,
        tool_axis=None,
    ):
        self.model = model
        self.data = model.createData()
        self.visual_model = visual_model
        self.collision_model = collision_model
        self.name = name
        self.urdf_path = urdf_path
        self.package_dirs = list(package_dirs or [])
        self.locked_joints = list(locked_joints or [])
        self.missing_meshes: list[str] = []  # mesh files the URDF names that were not found
        if not model.existFrame(frame):
            raise FrameNotFound(frame, [f.name for f in model.frames][1:], name)
        self.frame = frame
        self.frame_id = frame_id(model, frame)
        self.nq = model.nq
        self.nv = model.nv
        self.joint_names = [model.names[j] for j in range(1, model.njoints) if model.nvs[j] > 0]
        self._setup_joint_maps()
        self.posture = (
            pin.neutral(model) if posture is None else np.asarray(posture, dtype=float).copy()
        )
        self.posture, self.posture_adjusted = self._posture_within_limits(self.posture)
        self._tool_axis = None if tool_axis is None else _unit(tool_axis, "tool_axis")
        self._bind_terms()

    def _bind_terms(self) -> None:
        """Allocate :attr:`terms`; ``M``, ``p``, ``R`` are views into ``data``.

        Pinocchio writes ``data.M``, ``data.C``, ``data.g`` and ``data.oMf`` in place,
        so the views always show the last :meth:`compute` without a copy.
        """
        d = self.data
        pin.computeAllTerms(self.model, d, self.posture, np.zeros(self.nv))
        pin.computeCoriolisMatrix(self.model, d, self.posture, np.zeros(self.nv))
        pin.computeGeneralizedGravity(self.model, d, self.posture)
        pin.updateFramePlacement(self.model, d, self.frame_id)
        t = RobotTerms.empty(self.nv)
        t.M = d.M
        oMf = d.oMf[self.frame_id]
        t.p = oMf.translation
        t.R = oMf.rotation
        self._C = d.C
        self._g = d.g
        self.terms = t

    def __setstate__(self, state: dict) -> None:
        """A copy or an unpickled robot binds its terms to its own ``data`` again.

        ``M``, ``p``, ``R`` and the Coriolis and gravity buffers are views into
        ``data`` (``J`` one of ``J6``); a copy gets a new ``data``, so without this
        its :meth:`compute` would fill buffers nothing reads (``h`` of a copied
        2-link was off by 0.09).
        """
        self.__dict__.update(state)
        d, t = self.data, self.terms
        oMf = d.oMf[self.frame_id]
        t.M, t.p, t.R = d.M, oMf.translation, oMf.rotation
        t.J = t.J6[:3]  # (a view: filling J6 fills J)
        self._C, self._g = d.C, d.g

    # ------------------------------------------------------------------ joints
    def _setup_joint_maps(self) -> None:
        m = self.model
        self._angle_idx: list[
            tuple[int, int, int]
        ] = []  # (idx_q, idx_v, kind) kind 0: same, 1: cos/sin
        lower = np.full(self.nv, -np.inf)
        upper = np.full(self.nv, np.inf)
        revolute = np.zeros(self.nv, dtype=bool)
        for j in range(1, m.njoints):
            nq, nv, iq, iv = m.nqs[j], m.nvs[j], m.idx_qs[j], m.idx_vs[j]
            if nv == 0:
                continue
            # JointModelRX/RY/RZ, RevoluteUnaligned, RUBX.. (continuous): "R" after the prefix
            revolute[iv : iv + nv] = m.joints[j].shortname().startswith("JointModelR")
            if nq == nv:
                for k in range(nv):
                    self._angle_idx.append((iq + k, iv + k, 0))
                    lower[iv + k] = m.lowerPositionLimit[iq + k]
                    upper[iv + k] = m.upperPositionLimit[iq + k]
            elif nq == 2 and nv == 1:  # continuous (unbounded revolute) joint
                self._angle_idx.append((iq, iv, 1))
            else:
                raise ConfigurationError(
                    f"joint {m.names[j]!r} ({m.joints[j].shortname()}) has nq={nq}, nv={nv}: "
                    "only revolute, prismatic and continuous joints are supported"
                )
        self._all_plain = all(k == 0 for _, _, k in self._angle_idx)
        self.revolute = revolute
        self.lower = lower
        self.upper = upper
        eff = np.asarray(m.effortLimit, dtype=float).copy()
        eff[~np.isfinite(eff) | (eff <= 0)] = np.inf
        self.effort_limit = eff

    @property
    def all_plain(self) -> bool:
        """True when every joint is revolute or prismatic with one coordinate
        (no continuous joints): ``q`` and ``v`` then have the same size and
        ``q1 - q0`` is the configuration difference."""
        return self._all_plain

    def q_from_angles(self, angles: ArrayLike) -> np.ndarray:
        """Pinocchio configuration (nq) from one angle/position per dof (nv)."""
        a = np.asarray(angles, dtype=float).reshape(-1)
        if a.size != self.nv:
            raise ConfigurationError(
                f"expected {self.nv} joint values for {self.name} ({', '.join(self.joint_names)}), "
                f"got {a.size}"
            )
        if self._all_plain:
            return a.copy()
        q = np.zeros(self.nq)
        for iq, iv, kind in self._angle_idx:
            if kind == 0:
                q[iq] = a[iv]
            else:
                q[iq], q[iq + 1] = np.cos(a[iv]), np.sin(a[iv])
        return q

    def angles_from_q(self, q: ArrayLike) -> np.ndarray:
        """One angle/position per dof (nv) from a Pinocchio configuration (nq)."""
        q = np.asarray(q, dtype=float)
        if self._all_plain:
            return q.copy()
        a = np.zeros(self.nv)
        for iq, iv, kind in self._angle_idx:
            a[iv] = q[iq] if kind == 0 else np.arctan2(q[iq + 1], q[iq])
        return a

    def angles_from_qs(self, qs: ArrayLike) -> np.ndarray:
        """:meth:`angles_from_q` of every row of ``qs`` (N x nq) as an N x nv array."""
        qs = np.asarray(qs, dtype=float)
        if self._all_plain:
            return qs.copy()
        return np.array([self.angles_from_q(x) for x in qs]).reshape(len(qs), self.nv)

    def wrap_angles(self, angles, reference=None) -> np.ndarray:
        """Revolute angles moved by whole turns into their limits (nv values).

        An angle already inside its limits is kept. One outside is shifted by
        the multiple of 2 pi that lands inside, the one nearest ``reference``
        (angles, default: the value itself) when several do; when none does
        (a range under one turn that the angle misses) it is left as it is.
        Prismatic and continuous joints are untouched.
        """
        a = np.asarray(angles, dtype=float).copy()
        ref = a if reference is None else np.asarray(reference, dtype=float)
        two_pi = 2.0 * np.pi
        for i in range(self.nv):
            lo, hi = self.lower[i], self.upper[i]
            if not self.revolute[i] or not (np.isfinite(lo) and np.isfinite(hi)):
                continue
            if lo - 1e-12 <= a[i] <= hi + 1e-12:
                continue
            k_lo = math.ceil((lo - a[i]) / two_pi - 1e-12)
            k_hi = math.floor((hi - a[i]) / two_pi + 1e-12)
            if k_lo > k_hi:
                continue
            ks = np.arange(k_lo, k_hi + 1)
            a[i] += two_pi * ks[np.argmin(np.abs(a[i] + two_pi * ks - ref[i]))]
        return a

    def within_limits(self, angles, margin: float = 0.0) -> bool:
        """Whether every angle/position (nv) is inside its limits (``margin`` inside)."""
        a = np.asarray(angles, dtype=float)
        return bool(
            np.all(a >= self.lower + margin - 1e-9) and np.all(a <= self.upper - margin + 1e-9)
        )

    def _posture_within_limits(self, q) -> tuple[np.ndarray, list[str]]:
        """The model's posture moved inside the joint limits, and the joints moved.

        Rule, per joint with finite limits: keep a value inside them; wrap a
        revolute angle by whole turns when that lands inside (Kinova's
        reference posture has joint 3 at -pi/2 for limits [0.33, 5.95]: it
        becomes 3 pi / 2); otherwise clip into the range, 5 % of the range
        away from the nearer limit.
        """
        a = self.angles_from_q(q)
        w = self.wrap_angles(a)
        lo, hi = self.lower, self.upper
        with np.errstate(over="ignore", invalid="ignore"):  # +-DBL_MAX limits: unbounded
            span = hi - lo
        span = np.where(np.isfinite(span), span, 0.0)
        inner_lo, inner_hi = lo + 0.05 * span, hi - 0.05 * span
        out = np.where((w < lo) | (w > hi), np.clip(w, inner_lo, inner_hi), w)
        moved = [self.joint_names[i] for i in range(self.nv) if abs(out[i] - a[i]) > 1e-12]
        if not moved:
            return np.asarray(q, dtype=float).copy(), []
        return self.q_from_angles(out), moved

    @property
    def tool_axis(self) -> np.ndarray:
        """Approach axis of the contact frame (unit, contact-frame coordinates).

        Given at load time (``TOOL_AXES`` for the known arms, a scenario's
        ``tool_axis``), else derived: the direction from the parent joint's
        origin to the frame's origin when the frame is offset from it (a tool
        point at the end of its link), else the parent joint's axis (a flange
        frame on the last joint), else z.
        """
        if self._tool_axis is None:
            self._tool_axis = _derived_tool_axis(self.model, self.frame_id)
        return self._tool_axis.copy()

    def difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """Tangent vector ``q1 - q0`` (nv), ``pin.difference``."""
        if self._all_plain:
            return q1 - q0
        return pin.difference(self.model, q0, q1)

    def integrate(self, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
        """Configuration ``q + dv`` (nq), ``pin.integrate``."""
        if self._all_plain:
            return q + dv
        return pin.integrate(self.model, q, dv)

    # --------------------------------------------------------------- hot path
    def compute(self, q: np.ndarray, v: np.ndarray, *, jdot_v: bool = False) -> RobotTerms:
        """Evaluate all per-state terms at ``(q, v)`` into :attr:`terms` and return it.

        ``crba`` (M), ``computeCoriolisMatrix`` (C, with the joint Jacobians and
        placements), ``computeGeneralizedGravity`` (g), then ``h = C v + g``,
        ``Mdot = C + C^T`` and the frame quantities read from those passes: the
        fewest Pinocchio calls the laws need (``computeAllTerms`` would add
        centroidal terms nothing reads). ``Jdot_v`` is filled only with
        ``jdot_v=True`` (one more kinematics pass; nothing per step reads it).
        The returned object is reused (``M``, ``p``, ``R`` are views of
        :attr:`data`; other Pinocchio calls on :attr:`data` overwrite them):
        copy what you keep.
        """
        m, d, t, fid = self.model, self.data, self.terms, self.frame_id
        pin.crba(m, d, q)  # (the binding fills both triangles)
        pin.computeCoriolisMatrix(m, d, q, v)
        pin.computeGeneralizedGravity(m, d, q)
        np.dot(self._C, v, out=t.h)
        t.h += self._g
        np.add(self._C, self._C.T, out=t.Mdot)
        pin.updateFramePlacement(m, d, fid)
        t.J6[:] = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
        if jdot_v:
            pin.forwardKinematics(m, d, q, v, np.zeros(self.nv))
            a = pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
            t.Jdot_v[:] = a.linear
        np.dot(t.J, v, out=t.pdot)
        t.q = q
        return t

    def contact_kinematics(
        self, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(p, pdot, J)`` of the contact point only (cheaper than :meth:`compute`).

        Nothing in the library calls it per step. Arrays are fresh copies
        for ``p``/``pdot``; ``J`` is the (3 x nv) linear Jacobian.
        """
        m, d, fid = self.model, self.data, self.frame_id
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacement(m, d, fid)
        J = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        return d.oMf[fid].translation.copy(), J @ v, J

    def forward_dynamics(
        self,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        f: np.ndarray | None = None,
        J: np.ndarray | None = None,
    ) -> np.ndarray:
        """Joint acceleration of ``M a + h = tau - J^T f`` (``aba``).

        ``f`` is the world force the contact point applies to the environment
        (convention (1'), docs/theory.md). ``J`` is the linear contact Jacobian at ``q``
        (computed if not given).
        """
        if f is not None:
            if J is None:
                J = self.frame_jacobian(q)
            tau = tau - J.T @ f
        return pin.aba(self.model, self.data, q, v, tau)

    def frame_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Linear contact Jacobian (3 x nv) at ``q``, world axes."""
        return pin.computeFrameJacobian(
            self.model, self.data, q, self.frame_id, pin.LOCAL_WORLD_ALIGNED
        )[:3]

    def frame_pose(self, q: np.ndarray) -> pin.SE3:
        """Placement of the contact frame in world at ``q`` (a copy)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return pin.SE3(self.data.oMf[self.frame_id])

    def frame_position(self, q: np.ndarray) -> np.ndarray:
        """Position of the contact point in world at ``q`` (m)."""
        return self.frame_pose(q).translation.copy()

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """Generalised gravity ``g(q)`` (nv)."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    @property
    def gravity(self) -> np.ndarray:
        """Gravity vector in world (m/s^2)."""
        return self.model.gravity.linear.copy()

    def __repr__(self) -> str:
        return (
            f"Robot({self.name!r}, frame={self.frame!r}, nq={self.nq}, nv={self.nv}, "
            f"joints={self.joint_names})"
        )


def _unit(x, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=float).reshape(-1)
    n = float(np.linalg.norm(a)) if a.size == 3 and np.all(np.isfinite(a)) else 0.0
    if n < 1e-12:
        raise ConfigurationError(f"{what} must be 3 finite numbers, not all zero; got {x!r}")
    return a / n


def _derived_tool_axis(model: pin.Model, fid: int) -> np.ndarray:
    frame = model.frames[fid]
    off = frame.placement.translation
    if float(np.linalg.norm(off)) > 1e-6:
        return frame.placement.rotation.T @ (off / np.linalg.norm(off))
    j = frame.parentJoint
    if j > 0 and model.nvs[j] == 1:
        # the motion subspace of a 1-dof joint: its axis in the joint frame
        # (angular part for a revolute, linear part for a prismatic joint)
        d = model.createData()
        pin.forwardKinematics(model, d, pin.neutral(model))
        S = np.asarray(d.joints[j].S, dtype=float).reshape(6, -1)[:, 0]
        axis = S[3:] if np.linalg.norm(S[3:]) > 1e-9 else S[:3]
        if np.linalg.norm(axis) > 1e-9:
            return frame.placement.rotation.T @ (axis / np.linalg.norm(axis))
    return np.array([0.0, 0.0, 1.0])
