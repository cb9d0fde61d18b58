"""Load a URDF arm into Pinocchio and evaluate, per state, what a controller needs.

A :class:`Robot` wraps one Pinocchio model (reduced to the joints that move the
contact frame), its visual and collision models (for display) and one
preallocated :class:`RobotTerms` that :meth:`Robot.compute` fills in place:
``M``, ``h``, ``Mdot = C + C^T``, the linear contact Jacobian ``J``
(``LOCAL_WORLD_ALIGNED``), ``Jdot_v``, the contact point ``p``, its rotation
``R`` and velocity ``pdot``. That call is the hot path of every controller.

Joint positions seen by users are *angles*: one number per degree of freedom,
continuous joints included (Pinocchio stores those as ``(cos, sin)``, so its
``nq`` differs from ``nv``). :meth:`Robot.q_from_angles` and
:meth:`Robot.angles_from_q` convert; internally everything is Pinocchio's ``q``.
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .exceptions import ConfigurationError, FrameNotFound, RobotNotFound, URDFError

__all__ = [
    "Robot",
    "RobotTerms",
    "load_robot",
    "available_robots",
    "erd_names",
    "bundled_urdf_dir",
    "inspect_urdf",
    "BUNDLED_ROBOTS",
    "ERD_ROBOTS",
    "TOOL_AXES",
    "frame_id",
]


@dataclass(frozen=True)
class _Bundled:
    urdf: str
    frame: str
    gravity: tuple[float, float, float]
    posture: tuple[float, ...]
    description: str


#: Robots shipped with this package (``urdf/``), by name.
BUNDLED_ROBOTS: dict[str, _Bundled] = {
    "planar-2link": _Bundled(
        urdf="planar_2link.urdf",
        frame="tip",
        gravity=(0.0, 0.0, -9.8),
        # Seed of the inverse kinematics: elbow bent on the q2 > 0 side.
        posture=(0.0, 1.5),
        description="the TTCAF paper's 2-link planar arm (point masses, x-z plane)",
    ),
}

#: example-robot-data arms this library knows a default contact frame for.
#: Any other example-robot-data name loads too, with ``frame`` given explicitly.
ERD_ROBOTS: dict[str, str] = {
    "ur3": "tool0",
    "ur5": "tool0",
    "ur10": "tool0",
    "panda": "panda_hand_tcp",
    "kinova": "j2s6s200_end_effector",
    "xarm7": "link_eef",
    "z1": "gripperStator",
    "so100": "Fixed_Jaw_tip",  # added by this library (see _EXTRA_FRAMES)
}

#: The contact frame's approach axis (contact-frame coordinates) per known arm:
#: the tool direction that ``orientation = "normal"`` points into the surface.
#: UR ``tool0``, ``panda_hand_tcp``, ``link_eef`` and the added SO-100 jaw tip
#: point along their z; Kinova's ``j2s6s200_end_effector`` and the Z1's
#: ``gripperStator`` sit on their wrist's x axis. Any other frame: see
#: :meth:`Robot.tool_axis`.
TOOL_AXES: dict[str, tuple[float, float, float]] = {
    "ur3": (0.0, 0.0, 1.0),
    "ur5": (0.0, 0.0, 1.0),
    "ur10": (0.0, 0.0, 1.0),
    "panda": (0.0, 0.0, 1.0),
    "kinova": (1.0, 0.0, 0.0),
    "xarm7": (0.0, 0.0, 1.0),
    "z1": (1.0, 0.0, 0.0),
    "so100": (0.0, 0.0, 1.0),
}

#: Contact frames that example-robot-data 5.0.0 lacks, added at load time:
#: robot -> (frame name, parent body frame, rotation about x (rad), offset (m)).
#: The SO-100's fixed jaw ends 0.106 m along -y of its ``gripper`` body (tip of
#: ``Fixed_Jaw.stl``); the added frame's z points along the jaw.
_EXTRA_FRAMES: dict[str, tuple[str, str, float, tuple[float, float, float]]] = {
    "so100": ("Fixed_Jaw_tip", "gripper", 0.5 * np.pi, (0.0104, -0.1064, 0.0)),
}


#: Seeds for the inverse kinematics where example-robot-data's reference
#: posture is singular (the UR arms' all-zero posture is stretched out).
ERD_POSTURES: dict[str, tuple[float, ...]] = {
    "ur3": (0.0, -1.2, 1.5, -1.87, -1.57, 0.0),
    "ur5": (0.0, -1.2, 1.5, -1.87, -1.57, 0.0),
    "ur10": (0.0, -1.2, 1.5, -1.87, -1.57, 0.0),
}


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


def bundled_urdf_dir() -> Path:
    """Folder holding the bundled URDF files (installed or in a source checkout)."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "urdf", here.parent / "urdf"):
        if (candidate / "planar_2link.urdf").is_file():
            return candidate
    raise URDFError(f"bundled URDF folder not found next to {here}")  # broken install


def available_robots() -> dict[str, str]:
    """Names that :func:`load_robot` accepts, with a one-line description."""
    out = {name: b.description for name, b in BUNDLED_ROBOTS.items()}
    for name, frame in ERD_ROBOTS.items():
        out[name] = f"example-robot-data arm, contact frame {frame!r}"
    return out


def erd_names() -> list[str]:
    """Every model name example-robot-data can load (empty when it is not installed)."""
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - a dependency, but be clear if broken
        return []
    return sorted(ROBOTS)


def inspect_urdf(path: str | os.PathLike) -> dict:
    """Tolerant parse of a URDF for inspection, with ``yourdfpy``.

    Returns ``{"name", "links": [...], "joints": [{"name", "type", "parent",
    "child", "lower", "upper", "effort", "velocity"}, ...]}``. Meshes are not
    loaded. A missing or malformed file raises :class:`URDFError` naming it.
    """
    path = Path(path)
    if not path.is_file():
        raise URDFError(f"URDF file not found: {path}")
    import yourdfpy

    try:
        urdf = yourdfpy.URDF.load(
            str(path), build_scene_graph=False, load_meshes=False, load_collision_meshes=False
        )
    except Exception as exc:  # yourdfpy raises lxml / ValueError / KeyError
        raise URDFError(f"malformed URDF {path}: {exc}") from None
    joints = []
    for j in urdf.robot.joints:
        lim = j.limit
        joints.append(
            {
                "name": j.name,
                "type": j.type,
                "parent": j.parent,
                "child": j.child,
                "lower": None if lim is None else lim.lower,
                "upper": None if lim is None else lim.upper,
                "effort": None if lim is None else lim.effort,
                "velocity": None if lim is None else lim.velocity,
            }
        )
    return {
        "name": urdf.robot.name,
        "links": [lk.name for lk in urdf.robot.links],
        "joints": joints,
    }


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


# --------------------------------------------------------------------- loading
def _resolve(spec: str | os.PathLike):
    """Return ``("bundled"|"erd"|"file", name_or_path)``."""
    s = os.fspath(spec)
    if s in BUNDLED_ROBOTS:
        return "bundled", s
    if s.endswith(".urdf") or os.sep in s or Path(s).is_file():
        p = Path(s)
        if not p.is_file():
            raise URDFError(f"URDF file not found: {p}")
        return "file", p
    names = erd_names()
    if s in names:
        return "erd", s
    # The arms this library knows first, so that the (truncated) list shows them.
    known = list(BUNDLED_ROBOTS) + [n for n in ERD_ROBOTS if n in names]
    raise RobotNotFound(s, known + [n for n in names if n not in known])


_CAPTURE_LOCK = threading.Lock()


@contextlib.contextmanager
def _stderr_fd_captured():
    """Collect what C++ code writes to file descriptor 2 (urdfdom prints its
    parse errors there), so that a malformed URDF gives one error line."""
    out = {"text": ""}
    # fd 2 is process-wide: one capture at a time, and what was written there
    # is written back when the block succeeds (other threads' output is delayed,
    # never lost).
    with _CAPTURE_LOCK:
        try:
            saved = os.dup(2)
        except OSError:  # no fd 2: nothing to capture
            yield out
            return
        failed = False
        with tempfile.TemporaryFile() as tmp:
            os.dup2(tmp.fileno(), 2)
            try:
                yield out
            except BaseException:
                failed = True
                raise
            finally:
                os.dup2(saved, 2)
                os.close(saved)
                tmp.seek(0)
                raw = tmp.read()
                out["text"] = raw.decode("utf-8", errors="replace")
                if raw and not failed:
                    os.write(2, raw)


def _urdf_xml(path: Path):
    """The parsed XML root of a URDF, or None when it does not parse (reported later)."""
    import xml.etree.ElementTree as ET

    try:
        return ET.parse(path).getroot()
    except (ET.ParseError, OSError, ValueError):
        return None


def _check_tree(path: Path, root) -> None:
    """A URDF's joints must form a tree: raise :class:`URDFError` at a loop."""
    parents: dict[str, str] = {}
    child_of: dict[str, str] = {}
    for j in root.iter("joint"):
        par, chi = j.find("parent"), j.find("child")
        if par is None or chi is None:
            continue  # malformed: urdfdom says what is missing
        p, c, name = par.get("link"), chi.get("link"), j.get("name", "?")
        if c in parents:
            raise URDFError(
                f"joint loop at link {c!r} of {path}: it is the child of both joint "
                f"{child_of[c]!r} and joint {name!r}; a URDF must be a tree (each link the "
                "child of at most one joint)"
            )
        parents[c], child_of[c] = p, name
    for start in parents:  # a cycle without a second parent: a -> b -> a
        seen, link = {start}, start
        while link in parents:
            link = parents[link]
            if link in seen:
                raise URDFError(
                    f"joint loop at link {link!r} of {path}: its chain of parent joints "
                    f"comes back to it (joint {child_of[link]!r}); a URDF must be a tree"
                )
            seen.add(link)


def _missing_meshes(path: Path, root, package_dirs: list[str]) -> list[str]:
    """Mesh files named by the URDF (visual and collision) that cannot be found."""
    env = [d for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
    dirs = [Path(d) for d in list(package_dirs) + env]
    missing = []
    for mesh in root.iter("mesh"):
        fn = (mesh.get("filename") or "").strip()
        if not fn or fn in missing:
            continue
        if fn.startswith("package://"):
            rest = fn[len("package://") :]
            cands = [d / rest for d in dirs] + [path.parent / rest.split("/", 1)[-1]]
        elif fn.startswith("file://"):
            cands = [Path(fn[len("file://") :])]
        else:
            cands = [Path(fn) if Path(fn).is_absolute() else path.parent / fn]
        if not any(c.is_file() for c in cands):
            missing.append(fn)
    return missing


def _build_from_urdf(path: Path, package_dirs: list[str]):
    root = _urdf_xml(path)
    if root is not None:
        _check_tree(path, root)
    try:
        with _stderr_fd_captured() as cpp:
            model = pin.buildModelFromUrdf(str(path))
    except Exception as exc:
        # urdfdom's first "Error:" line says what is broken; else ask yourdfpy.
        for line in cpp["text"].splitlines():
            if line.strip().startswith("Error:"):
                raise URDFError(f"malformed URDF {path}: {line.strip()[6:].strip()}") from None
        detail = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        try:
            inspect_urdf(path)
        except URDFError as uerr:
            raise URDFError(str(uerr)) from None
        raise URDFError(f"malformed URDF {path}: {detail}") from None
    if cpp["text"]:  # warnings of a successful parse: pass them on
        os.write(2, cpp["text"].encode("utf-8"))
    missing = _missing_meshes(path, root, package_dirs) if root is not None else []
    geoms = []
    for kind in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
        try:
            geoms.append(pin.buildGeomFromUrdf(model, str(path), kind, package_dirs=package_dirs))
        except Exception:
            # Missing meshes only cost the display; dynamics do not need them.
            geoms.append(None)
    return model, geoms[0], geoms[1], missing


def _add_extra_frames(model: pin.Model, robot_name: str) -> None:
    extra = _EXTRA_FRAMES.get(robot_name)
    if extra is None or model.existFrame(extra[0]):
        return
    name, parent, rx, offset = extra
    pf = frame_id(model, parent)
    placement = model.frames[pf].placement * pin.SE3(pin.utils.rotate("x", rx), np.array(offset))
    model.addFrame(
        pin.Frame(name, model.frames[pf].parentJoint, pf, placement, pin.FrameType.OP_FRAME)
    )


def _reduce_posture(full: pin.Model, reduced: pin.Model, q_full: np.ndarray) -> np.ndarray:
    """The part of a full-model configuration that the reduced model keeps."""
    parts = []
    for j in range(1, reduced.njoints):
        jf = full.getJointId(reduced.names[j])
        parts.append(q_full[full.idx_qs[jf] : full.idx_qs[jf] + full.nqs[jf]])
    return np.concatenate(parts) if parts else np.zeros(0)


def _default_locked(model: pin.Model, frame_id: int) -> list[int]:
    """Joints that do not move the contact frame (gripper fingers, ...)."""
    parent = model.frames[frame_id].parentJoint
    support = set(model.supports[parent])
    return [j for j in range(1, model.njoints) if j not in support and model.nvs[j] > 0]


def load_robot(
    spec: str | os.PathLike,
    frame: str | None = None,
    *,
    package_dirs: list[str | os.PathLike] | None = None,
    locked_joints: list[str] | None = None,
    gravity: ArrayLike | None = None,
    tool_axis: ArrayLike | None = None,
) -> Robot:
    """Load an arm by bundled name, example-robot-data name, or URDF path.

    Args:
        spec: ``"planar-2link"``, an example-robot-data name (``"ur5"``,
            ``"panda"``, ``"kinova"``, ...) or a path to a ``.urdf`` file.
        frame: Contact frame name; default: the robot's known tool frame, or
            the last frame of the model for a URDF path.
        package_dirs: Folders that contain the packages of ``package://`` mesh
            URIs (the *parent* of the package folder).
        locked_joints: Joint names to lock at their neutral value. Default:
            every joint that does not move the contact frame. ``[]`` keeps all.
        gravity: World gravity (m/s^2, 3 values); default ``(0, 0, -9.81)``,
            ``(0, 0, -9.8)`` for the bundled paper arm.
        tool_axis: Approach axis of the contact frame, in its own coordinates
            (3 values); default :data:`TOOL_AXES` for a known arm's default
            frame, else derived (:attr:`Robot.tool_axis`).

    Raises:
        RobotNotFound: ``spec`` is no known robot and no existing file.
        URDFError: The file is missing or malformed.
        FrameNotFound: ``frame`` is not a frame of the model (lists the valid ones).
    """
    kind, what = _resolve(spec)
    pdirs = [os.fspath(p) for p in (package_dirs or [])]
    missing: list[str] = []
    posture = None
    default_gravity = (0.0, 0.0, -9.81)
    urdf_path: Path | None = None
    if kind == "bundled":
        b = BUNDLED_ROBOTS[what]
        urdf_path = bundled_urdf_dir() / b.urdf
        model, vis, col, missing = _build_from_urdf(urdf_path, pdirs)
        frame = frame or b.frame
        default_gravity = b.gravity
        posture = np.array(b.posture)
        name = what
    elif kind == "erd":
        import example_robot_data as erd
        from example_robot_data.robots_loader import ROBOTS

        loader = ROBOTS[what]
        rel = loader.path + "/" + loader.urdf_subpath + "/" + loader.urdf_filename
        urdf_path = Path(erd.getModelPath(rel)) / rel
        pdirs = pdirs or [str(Path(erd.getModelPath(rel)).parent.parent)]
        if getattr(loader, "free_flyer", False):
            # A desk arm that example-robot-data mounts on a free flyer (SO-100):
            # this library's arms are fixed to the world, so build it fixed.
            model, vis, col, missing = _build_from_urdf(urdf_path, pdirs)
            posture = pin.neutral(model)
        else:
            wrapper = erd.load(what)
            model, vis, col = wrapper.model, wrapper.visual_model, wrapper.collision_model
            posture = np.asarray(ERD_POSTURES.get(what, wrapper.q0), dtype=float).copy()
        _add_extra_frames(model, what)
        frame = frame or ERD_ROBOTS.get(what) or model.frames[len(model.frames) - 1].name
        if tool_axis is None and frame == ERD_ROBOTS.get(what) and what in TOOL_AXES:
            tool_axis = TOOL_AXES[what]
        name = what
    else:
        urdf_path = Path(what)
        model, vis, col, missing = _build_from_urdf(urdf_path, pdirs)
        frame = frame or model.frames[len(model.frames) - 1].name
        name = urdf_path.stem

    if not model.existFrame(frame):
        raise FrameNotFound(frame, [f.name for f in model.frames][1:], name)
    fid = frame_id(model, frame)
    chain = [j for j in model.supports[model.frames[fid].parentJoint] if j > 0]
    if not any(model.nvs[j] > 0 for j in chain):
        raise URDFError(
            f"no movable joint between the root and frame {frame!r} of {name}: "
            + (
                f"its chain ({', '.join(model.names[j] for j in chain)}) has none"
                if chain
                else "every joint above it is fixed"
            )  # fmt: skip
            + "; pick a frame that the arm's joints move (ttcaf-pin frames lists them)"
        )

    if locked_joints is None:
        lock_ids = _default_locked(model, fid)
    else:
        lock_ids = []
        valid = [model.names[j] for j in range(1, model.njoints)]
        for jn in locked_joints:
            if not model.existJointName(jn):
                from .exceptions import UnknownName

                raise UnknownName("joint", jn, valid)
            lock_ids.append(model.getJointId(jn))
    locked_names = [model.names[j] for j in lock_ids]
    if all(j in lock_ids for j in chain if model.nvs[j] > 0):
        raise ConfigurationError(
            f"no movable joint between the root and frame {frame!r} of {name} once "
            f"{', '.join(locked_names)} are locked"
        )
    if posture is None or posture.size != model.nq:
        posture = pin.neutral(model)
    if lock_ids:
        # Locked joints sit at their neutral value (robot.locked_joints), whatever the load
        # route: example-robot-data's q0 opens the panda's fingers by 1 mm.
        q_lock = posture.copy()
        neutral = pin.neutral(model)
        for j in lock_ids:
            sl = slice(model.idx_qs[j], model.idx_qs[j] + model.nqs[j])
            q_lock[sl] = neutral[sl]
        # Pinocchio cannot lock a joint that shares its name with a body frame
        # (the SO-100's jaw joint "gripper" on the fixed-jaw body "gripper"):
        # such a body frame becomes "<name>_link".
        for j in lock_ids:
            for f in model.frames:
                if f.name == model.names[j] and f.type != pin.FrameType.JOINT:
                    f.name = f"{f.name}_link"
                    if frame == model.names[j]:
                        frame = f.name
        geoms = [g for g in (vis, col) if g is not None]
        full = model
        if geoms:
            model, geoms_red = pin.buildReducedModel(full, geoms, lock_ids, q_lock)
        else:
            model, geoms_red = pin.buildReducedModel(full, lock_ids, q_lock), []
        it = iter(geoms_red)
        vis = next(it) if vis is not None else None
        col = next(it) if col is not None else None
        posture = _reduce_posture(full, model, posture)
        fid = frame_id(model, frame)

    g = default_gravity if gravity is None else gravity
    g = np.asarray(g, dtype=float).reshape(-1)
    if g.size != 3 or not np.all(np.isfinite(g)):
        raise ConfigurationError(f"gravity must be 3 finite numbers, got {gravity!r}")
    model.gravity = pin.Motion(np.concatenate([g, np.zeros(3)]))
    robot = Robot(
        model,
        vis,
        col,
        frame,
        name,
        posture=posture,
        urdf_path=urdf_path,
        package_dirs=pdirs,
        locked_joints=locked_names,
        tool_axis=tool_axis,
    )
    robot.missing_meshes = missing
    return robot
