"""MuJoCo as the plant: a second, independent engine behind :func:`~ttcaf_pin.sim.loop.simulate`.

``[simulation] engine = "mujoco"`` replaces the library's own plant (Pinocchio
``aba`` plus the ideal contact law) by MuJoCo. The controller still sees only
what a real robot gives: ``q`` and ``v`` (optionally noisy), the force MuJoCo
measures for the sensor rows, and the torque it applied (saturated at the URDF
efforts) for the momentum observer.

**The model.** The MJCF is compiled from a :class:`pinocchio.Model` (the
robot's by default; a perturbed copy reaches MuJoCo the same way), not from the
URDF file: one body per Pinocchio joint at ``model.jointPlacements``, the
joint's axis and type from its motion subspace (hinge, slide; a continuous
joint becomes an unlimited hinge, its ``(cos, sin)`` pair mapped to one angle),
the link inertia from ``model.inertias`` (joints locked by the reduced model
are already merged into it), the armature from ``model.armature``, gravity
from ``model.gravity``. No meshes are needed: only dynamics matter, and the
robot's links carry no collision geometry at all. Bodies without mass or
rotational inertia (point masses) get a lower bound of 1e-8 kg and
1e-10 kg m^2 (MuJoCo refuses weightless moving bodies). Joint limits, damping
and friction are not modelled, as in the library's own plant. At load, the
joint-space inertia ``M``, the gravity torque and the contact frame's pose of
both engines are compared at the robot's reference posture, at ``q0`` and at
a seeded random configuration; a mismatch over 1e-6 (relative) is a
:class:`~ttcaf_pin.exceptions.ConfigurationError`.

**The contact.** The scenario's plane is a MuJoCo plane geom, the contact
frame carries a small sphere (radius :data:`TOOL_RADIUS`) and the plane is
shifted by that radius, so MuJoCo's penetration is the library's
``delta = (p0 - p) . n``. Only this one pair can collide.
``[simulation] mujoco_contact`` chooses the law:

- ``"calibrated"`` (default): MuJoCo's soft contact made to reproduce the
  scenario's contact law. With ``solimp = (d, d, ...)`` (constant impedance
  ``d``) and the direct ``solref = (-k_s, -b_s)``, MuJoCo's static contact
  stiffness is ``K = k_s / ((1 - d) A)`` and its damping
  ``B = b_s / ((1 - d) A)``, where ``A`` is MuJoCo's approximation of the
  contact's inverse mass (``body_invweight0`` of the tool's body, fixed at
  compile time); a moving contact adds an inertia of ``d / ((1 - d) A)`` to
  the tool (1e-3 of its effective mass with ``d = 1e-3``). ``K`` and ``B``
  are the law's slopes ``d f_n / d delta`` and ``d f_n / d delta_dot``:
  constants for ``spring`` and ``kelvin-voigt`` (MuJoCo's contact is then the
  law). A nonlinear law (``hunt-crossley``, a user's class) is re-linearised
  at every control sample at the current penetration ``delta_k`` (at least
  :data:`TRACK_FLOOR` times the penetration of the mean desired force): its
  tangent there, with the plane moved into the surface by
  ``delta0 = delta_k - f_n(delta_k) / K`` so that MuJoCo's force equals the
  law's at the sample (``solref`` and the plane's position changed in place). Friction
  (``environment.friction > 0``) becomes a condim-3 contact with that
  Coulomb coefficient; the viscous part and the regularisation velocity have
  no MuJoCo counterpart.
- ``"native"``: MuJoCo's own contact with ``mujoco_solref``,
  ``mujoco_solimp``, ``mujoco_friction``, ``mujoco_condim`` from the scenario
  (each defaults to MuJoCo's default: ``solref = (0.02, 1)``,
  ``solimp = (0.9, 0.95, 0.001, 0.5, 2)``, condim 3, friction 1).
- ``"law"``: MuJoCo's contact switched off; the scenario's own contact law
  (any :class:`~ttcaf_pin.contact.ContactModel`, Hunt-Crossley and friction
  included) is evaluated at every integrator stage from MuJoCo's state and
  applied as the joint torque ``-J^T f`` (a passive-force callback). MuJoCo
  then only integrates the rigid arm.

The logged force ``f`` is the force the robot applies to the environment,
world axes (the library's convention), read from MuJoCo's constraint solver
(``mj_contactForce``) at each control sample with the torque being held.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..contact import ContactModel, HuntCrossley, KelvinVoigt, Plane, Spring
from ..exceptions import ConfigurationError
from ..robot import Robot
from .mujoco_surfaces import SurfaceGeom, check_surface, surface_geom
from .plant_base import BasePlant

__all__ = [
    "MujocoPlant",
    "MUJOCO_CONTACTS",
    "CALIBRATED_IMPEDANCE",
    "TOOL_RADIUS",
    "LOAD_TOLERANCE",
    "require_mujoco",
    "mjcf_from_model",
    "calibrate_contact",
]

#: Choices of ``[simulation] mujoco_contact``.
MUJOCO_CONTACTS = ("calibrated", "native", "law")
#: Constant impedance ``d`` of the calibrated contact (MuJoCo's minimum is 1e-4).
CALIBRATED_IMPEDANCE = 1e-3
#: MuJoCo ``impratio`` of the calibrated frictional contact (elliptic cone).
IMPRATIO = 1000.0
#: A nonlinear law is re-linearised at ``max(delta, TRACK_FLOOR delta*)`` (fraction
#: of the operating penetration ``delta*``), so that first contact is not infinitely soft.
TRACK_FLOOR = 0.05
#: Radius (m) of the contact sphere at the contact frame.
TOOL_RADIUS = 1e-3
#: Relative tolerance of the load check (M, gravity torque, contact frame pose).
LOAD_TOLERANCE = 1e-6

_MUJOCO_INTEGRATORS = {"rk4": "RK4", "semi-implicit-euler": "Euler"}


def require_mujoco():
    """Import MuJoCo, or raise a :class:`ConfigurationError` naming the extra to install."""
    try:
        import mujoco
    except ImportError:
        raise ConfigurationError(
            'simulation.engine = "mujoco" needs MuJoCo: pip install "ttcaf-pin[mujoco]"'
        ) from None
    return mujoco


# ------------------------------------------------------------------ the MJCF
def _fmt(x) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(x))


def _quat(R) -> np.ndarray:
    q = pin.Quaternion(np.asarray(R, dtype=float))
    q.normalize()
    return np.array([q.w, q.x, q.y, q.z])


def _joint_axis(model: pin.Model, data: pin.Data, j: int) -> tuple[str, np.ndarray]:
    """``("hinge" | "slide", axis)`` of 1-dof joint ``j`` from its motion subspace."""
    S = np.asarray(data.joints[j].S, dtype=float).reshape(6, -1)
    lin, ang = S[:3, 0], S[3:, 0]
    nl, na = np.linalg.norm(lin), np.linalg.norm(ang)
    if na > 1e-12 and nl < 1e-12 * na:
        return "hinge", ang / na
    if nl > 1e-12 and na < 1e-12 * nl:
        return "slide", lin / nl
    raise ConfigurationError(
        f"joint {model.names[j]!r} ({model.joints[j].shortname()}) is neither a pure "
        "rotation nor a pure translation: MuJoCo engine supports revolute, continuous "
        "and prismatic joints"
    )


def mjcf_from_model(
    model: pin.Model,
    frame_id: int,
    plane: Plane,
    *,
    pair: dict | None,
    plane_shift: float = 0.0,
    timestep: float = 1e-3,
    integrator: str = "rk4",
    cone: str = "pyramidal",
    impratio: float = 1.0,
    name: str = "ttcaf_pin",
) -> str:
    """MJCF text of ``model`` with a tool sphere at ``frame_id`` and the plane.

    Args:
        model: The Pinocchio model (revolute, continuous, prismatic joints).
        frame_id: The contact frame (on a moving joint).
        plane: The surface; its MuJoCo plane lies ``TOOL_RADIUS + plane_shift``
            (m) below ``plane.point`` along the normal.
        pair: Attributes of the one contact ``<pair>`` (``condim``, ``solref``,
            ``solimp``, ``friction`` as strings), or ``None``: no contact.
        timestep: MuJoCo step (s). integrator: a library integrator name.
        cone: MuJoCo's friction cone, ``"pyramidal"`` or ``"elliptic"``.
        impratio: MuJoCo's ratio of normal to frictional regularisation.
    """
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    children: dict[int, list[int]] = {}
    for j in range(1, model.njoints):
        if model.nvs[j] != 1:
            raise ConfigurationError(
                f"joint {model.names[j]!r} ({model.joints[j].shortname()}) has "
                f"{model.nvs[j]} degrees of freedom: the MuJoCo engine supports 1-dof "
                "revolute, continuous and prismatic joints"
            )
        children.setdefault(int(model.parents[j]), []).append(j)
    frame = model.frames[frame_id]
    parent = int(frame.parentJoint)
    if parent == 0:
        raise ConfigurationError(f"contact frame {frame.name!r} does not move with any joint")

    lines: list[str] = []

    def body(j: int, indent: str) -> None:
        M = model.jointPlacements[j]
        Y = model.inertias[j]
        kind, axis = _joint_axis(model, data, j)
        I = np.asarray(Y.inertia, dtype=float)
        pose = f'pos="{_fmt(M.translation)}" quat="{_fmt(_quat(M.rotation))}"'
        lines.append(f'{indent}<body name="b{j}" {pose}>')
        arm = float(model.armature[model.idx_vs[j]])
        lines.append(
            f'{indent}  <joint name="j{j}" type="{kind}" axis="{_fmt(axis)}" limited="false" '
            f'armature="{arm!r}" damping="0" frictionloss="0"/>'
        )
        lines.append(
            f'{indent}  <inertial pos="{_fmt(Y.lever)}" mass="{max(float(Y.mass), 0.0)!r}" '
            f'fullinertia="{_fmt([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}"/>'
        )
        if j == parent:
            P = frame.placement
            lines.append(
                f'{indent}  <site name="contact" pos="{_fmt(P.translation)}" '
                f'quat="{_fmt(_quat(P.rotation))}" size="{TOOL_RADIUS!r}"/>'
            )
            lines.append(
                f'{indent}  <geom name="tool" type="sphere" size="{TOOL_RADIUS!r}" '
                f'pos="{_fmt(P.translation)}" contype="0" conaffinity="0" mass="0"/>'
            )
        for c in children.get(j, []):
            body(c, indent + "  ")
        lines.append(f"{indent}</body>")

    for c in children.get(0, []):
        body(c, "    ")
    asset, geom = surface_geom(plane, TOOL_RADIUS, plane_shift)
    g = np.asarray(model.gravity.linear, dtype=float)
    contact = ""
    if pair is not None:
        attrs = " ".join(f'{k}="{v}"' for k, v in pair.items())
        contact = f'  <contact>\n    <pair geom1="surface" geom2="tool" {attrs}/>\n  </contact>\n'
    return (
        f'<mujoco model="{name}">\n'
        '  <compiler angle="radian" autolimits="true" boundmass="1e-8" boundinertia="1e-10"/>\n'
        f'  <option timestep="{timestep!r}" gravity="{_fmt(g)}" '
        f'integrator="{_MUJOCO_INTEGRATORS[integrator]}" cone="{cone}" impratio="{impratio!r}"/>\n'
        + (f"  <asset>\n    {asset}\n  </asset>\n" if asset else "")
        + "  <worldbody>\n"
        + f"    {geom}\n"
        + "\n".join(lines)
        + "\n  </worldbody>\n"
        + contact
        + "</mujoco>\n"
    )


# -------------------------------------------------------------- calibration
def calibrate_contact(contact: ContactModel, f_op: float, A: float, d: float) -> dict:
    """MuJoCo ``solref``/``solimp`` and plane shift that reproduce ``contact`` near ``f_op``.

    Args:
        contact: The scenario's contact law.
        f_op: Operating normal force (N), the mean desired force.
        A: MuJoCo's inverse-mass approximation of the contact (1/kg).
        d: Constant impedance (``solimp = (d, d, ...)``), 1e-4 <= d < 1.

    Returns:
        ``{"solref", "solimp", "shift" (m), "stiffness" (N/m), "damping" (N s/m),
        "delta_op" (m), "f_op" (N), "A" (1/kg), "added_mass" (kg)}``.
    """
    if not (A > 0 and math.isfinite(A)):
        raise ConfigurationError(f"MuJoCo's contact inverse mass must be > 0, got {A!r}")
    delta = contact.penetration_for(f_op) if f_op > 0 else 0.0
    K = float(contact.stiffness(delta))
    B = max(float(contact.damping(delta)), 0.0)
    shift = 0.0
    if f_op > 0 and K > 0:
        shift = delta - f_op / K
        if abs(shift) <= 1e-12 * max(delta, 1e-300):
            shift = 0.0
        elif shift < 0.0:  # a softening law: a secant instead (no force before touching)
            K, shift = f_op / delta, 0.0
    if not K > 0:
        raise ConfigurationError(
            f"{contact!r} has no stiffness at f = {f_op:g} N: it cannot be calibrated; "
            'use simulation.mujoco_contact = "law"'
        )
    scale = (1.0 - d) * A
    return {
        "solref": [-K * scale, -B * scale],
        "solimp": [d, d, 0.001, 0.5, 2.0],
        "shift": shift,
        "stiffness": K,
        "damping": B,
        "delta_op": delta,
        "f_op": f_op,
        "A": A,
        "added_mass": d / scale,
    }


# ------------------------------------------------------------------- plant
class MujocoPlant(BasePlant):
    """The arm and its contact simulated by MuJoCo (see the module doc).

    Args:
        robot: The arm the controller uses (names, joint maps).
        plane: The true surface. contact: The true contact law.
        model: The Pinocchio model MuJoCo is compiled from (default
            ``robot.model``; a perturbed copy makes a robot-model error).
        mode: One of :data:`MUJOCO_CONTACTS`.
        f_op: Operating normal force (N) of the calibration.
        native: ``{"solref", "solimp", "friction", "condim"}`` for ``"native"``
            (missing keys: MuJoCo's defaults).
        integrator: ``"rk4"`` or ``"semi-implicit-euler"`` (MuJoCo's RK4, Euler).
        check_configurations: Extra Pinocchio configurations of the load check.

    Attributes: ``m``, ``d`` (MuJoCo ``MjModel``, ``MjData``), ``xml`` (the
    compiled MJCF), ``site_id`` (the contact frame's MuJoCo site).

    Raises:
        ConfigurationError: MuJoCo missing, an unsupported joint, or the engines
            disagree on M, gravity torque or the contact frame's pose.
    """

    engine = "mujoco"

    def __init__(
        self,
        robot: Robot,
        plane: Plane,
        contact: ContactModel,
        model: pin.Model | None = None,
        *,
        mode: str = "calibrated",
        f_op: float = 1.0,
        native: dict | None = None,
        integrator: str = "rk4",
        check_configurations=(),
    ):
        mj = require_mujoco()
        self._mj = mj
        if mode not in MUJOCO_CONTACTS:
            raise ConfigurationError(
                f"unknown mujoco_contact {mode!r}; valid: {', '.join(MUJOCO_CONTACTS)}"
            )
        self.robot = robot
        self.model = robot.model if model is None else model
        self.fid = robot.frame_id
        self.plane = plane
        self.contact = contact
        self.mode = mode
        check_surface(plane, TOOL_RADIUS)
        self._info: dict = {"engine": "mujoco", "mujoco_contact": mode, "mujoco": mj.__version__}
        pair, shift = None, 0.0
        if mode == "native":
            pair = {}
            for k, v in (native or {}).items():
                if v is not None:
                    pair[k] = _fmt(v) if k != "condim" else str(int(v))
            self._info["native"] = {k: v for k, v in (native or {}).items() if v is not None}
        elif mode == "calibrated":
            pair = {}  # filled once A is known (it needs a compiled model)
        xml = mjcf_from_model(self.model, self.fid, plane, pair=None, integrator=integrator)
        m = self._compile(xml)
        self._map_joints(m)
        if mode == "calibrated":
            bid = int(m.site_bodyid[m.site("contact").id])
            A = float(m.body_invweight0[bid, 0])
            cal = calibrate_contact(contact, f_op, A, CALIBRATED_IMPEDANCE)
            fr = contact.friction
            pair = {"condim": "1", "solref": _fmt(cal["solref"]), "solimp": _fmt(cal["solimp"])}
            if fr is not None and fr.mu > 0:
                # Coulomb's cone with the law's slope at zero sliding speed: the
                # tangential rows get aref = -c_t v_t, i.e. a force min(c_t |v_t|, mu f_n)
                c_t = fr.damping(f_op)
                scale = (1.0 - CALIBRATED_IMPEDANCE) * cal["A"] / IMPRATIO
                pair["condim"] = "3"
                pair["friction"] = _fmt([fr.mu, fr.mu, 0.0, 0.0, 0.0])
                pair["solreffriction"] = _fmt([-c_t * scale, -c_t * scale])
                cal["friction_damping"] = c_t
            shift = cal["shift"]
            self._info["calibration"] = cal
        if pair is not None:
            xml = mjcf_from_model(
                self.model,
                self.fid,
                plane,
                pair=pair,
                plane_shift=shift,
                integrator=integrator,
                cone="elliptic" if mode == "calibrated" else "pyramidal",
                impratio=IMPRATIO if mode == "calibrated" else 1.0,
            )
            m = self._compile(xml)
            self._map_joints(m)
        self.xml = xml
        self.m = m
        self.d = d = mj.MjData(m)
        self.site_id = m.site("contact").id
        self._gid = m.geom("tool").id
        self._jacp = np.zeros((3, m.nv))
        self._f6 = np.zeros(6)
        self._p = np.zeros(3)
        self._tau = np.zeros(m.nv)
        self._track = mode == "calibrated" and type(contact) not in (Spring, KelvinVoigt)
        self._geom = SurfaceGeom(m, plane, TOOL_RADIUS)
        self._place = self._track or self._geom.moves  # the geom re-placed per sample
        # the per-sample path's lookups done once: MuJoCo's functions, views into d's
        # arrays (the same memory, as d.qpos etc. give each time), the Jacobian's order
        self._fwd, self._kin, self._jac = mj.mj_forward, mj.mj_kinematics, mj.mj_jacSite
        self._mj_step, self._cforce = mj.mj_step, mj.mj_contactForce
        self._qpos, self._qvel, self._qfrc = d.qpos, d.qvel, d.qfrc_applied
        self._xpos = d.site_xpos[self.site_id]
        self._opt = m.opt
        self._jorder = None if self._identity else np.argsort(self._iv)
        self._shift = shift
        if self._track:  # a nonlinear law: re-linearised at every control sample
            self._scale = (1.0 - CALIBRATED_IMPEDANCE) * self._info["calibration"]["A"]
            self._delta_min = TRACK_FLOOR * self._info["calibration"]["delta_op"]
            self._info["calibration"]["tracked_from_delta"] = self._delta_min
        self.verify(check_configurations)
        if mode == "law":
            self._cb = self._passive

    # ------------------------------------------------------------- building
    def _compile(self, xml: str):
        try:
            return self._mj.MjModel.from_xml_string(xml)
        except ValueError as exc:
            raise ConfigurationError(f"MuJoCo could not compile the arm: {exc}") from None

    def _map_joints(self, m) -> None:
        """Index maps Pinocchio ``q``/``v`` <-> MuJoCo ``qpos``/``qvel`` (by joint name)."""
        pm = self.model
        iq, iv, cont, qadr, dadr = [], [], [], [], []
        for j in range(1, pm.njoints):
            jid = m.joint(f"j{j}").id
            iq.append(int(pm.idx_qs[j]))
            iv.append(int(pm.idx_vs[j]))
            cont.append(pm.nqs[j] == 2)
            qadr.append(int(m.jnt_qposadr[jid]))
            dadr.append(int(m.jnt_dofadr[jid]))
        self._iq, self._iv = np.array(iq), np.array(iv)
        self._cont = np.array(cont, dtype=bool)
        self._qadr, self._dadr = np.array(qadr), np.array(dadr)
        n = pm.nv
        self._identity = (
            not self._cont.any()
            and np.array_equal(self._iq, np.arange(n))
            and np.array_equal(self._qadr, np.arange(n))
            and np.array_equal(self._dadr, np.arange(n))
            and np.array_equal(self._iv, np.arange(n))
        )
        self._nq = pm.nq

    def _set_state(self, q, v, d=None) -> None:
        d = self.d if d is None else d
        if self._identity:
            d.qpos[:] = q
            d.qvel[:] = v
            return
        for iq, iv, c, qa, da in zip(self._iq, self._iv, self._cont, self._qadr, self._dadr):
            d.qpos[qa] = math.atan2(q[iq + 1], q[iq]) if c else q[iq]
            d.qvel[da] = v[iv]

    def _get_state(self):
        d = self.d
        if self._identity:
            return d.qpos.copy(), d.qvel.copy()
        q = np.zeros(self._nq)
        v = np.zeros(self.model.nv)
        for iq, iv, c, qa, da in zip(self._iq, self._iv, self._cont, self._qadr, self._dadr):
            if c:
                q[iq], q[iq + 1] = math.cos(d.qpos[qa]), math.sin(d.qpos[qa])
            else:
                q[iq] = d.qpos[qa]
            v[iv] = d.qvel[da]
        return q, v

    def _to_mj_dofs(self, x):
        if self._identity:
            return x
        out = np.zeros(self.m.nv)
        out[self._dadr] = x[self._iv]
        return out

    def _from_mj_dofs(self, x):
        if self._identity:
            return x
        out = np.zeros(self.model.nv)
        out[self._iv] = x[self._dadr]
        return out

    def verify(self, configurations=()) -> None:
        """Compare MuJoCo with the Pinocchio model at the reference posture, at each
        of ``configurations`` (Pinocchio ``q``) and at a seeded random one.

        Raises:
            ConfigurationError: ``M``, the gravity torque or the contact frame's
                pose differ by more than :data:`LOAD_TOLERANCE` (relative).
        """
        mj, m = self._mj, self.m
        d = mj.MjData(m)
        pm = self.model
        pd = pm.createData()
        rng = np.random.default_rng(12345)
        qs = [self.robot.posture, *[np.asarray(q, dtype=float) for q in configurations]]
        qs.append(self.robot.q_from_angles(rng.uniform(-1.5, 1.5, pm.nv)))
        reach = sum(np.linalg.norm(pm.jointPlacements[j].translation) for j in range(pm.njoints))
        reach += np.linalg.norm(pm.frames[self.fid].placement.translation)
        reach = max(reach, 1e-3)
        Mm = np.zeros((m.nv, m.nv))
        for q in qs:
            self._set_state(q, np.zeros(pm.nv), d)
            mj.mj_forward(m, d)
            _full_inertia(mj, m, d, Mm)
            M_mj = self._perm_matrix(Mm)
            g_mj = self._from_mj_dofs(d.qfrc_bias.copy())
            M_pin = pin.crba(pm, pd, q)
            M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
            g_pin = pin.computeGeneralizedGravity(pm, pd, q)
            pin.framesForwardKinematics(pm, pd, q)
            oMf = pd.oMf[self.fid]
            p_mj = d.site_xpos[self.site_id]
            R_mj = d.site_xmat[self.site_id].reshape(3, 3)
            scale_M = float(np.abs(M_pin).max())
            scale_g = max(float(np.abs(g_pin).max()), 1e-9 * scale_M)
            errs = {
                "joint-space inertia M": float(np.abs(M_mj - M_pin).max()) / scale_M,
                "gravity torque": float(np.abs(g_mj - g_pin).max()) / scale_g,
                "contact frame position": float(np.linalg.norm(p_mj - oMf.translation)) / reach,
                "contact frame rotation": float(np.abs(R_mj - oMf.rotation).max()),
            }
            bad = {k: e for k, e in errs.items() if not e <= LOAD_TOLERANCE}
            if bad:
                what = ", ".join(f"{k} (relative error {e:.3g})" for k, e in bad.items())
                raise ConfigurationError(
                    f"MuJoCo and Pinocchio disagree on {what} at q = {np.round(q, 6).tolist()} "
                    f"(tolerance {LOAD_TOLERANCE:g}): the arm cannot be mapped to MuJoCo"
                )
        self._info["load_check_configurations"] = len(qs)

    def _perm_matrix(self, Mm):
        if self._identity:
            return Mm.copy()
        n = self.model.nv
        out = np.zeros((n, n))
        out[np.ix_(self._iv, self._iv)] = Mm[np.ix_(self._dadr, self._dadr)]
        return out

    # ------------------------------------------------------------ interface
    @property
    def point(self) -> np.ndarray:
        """Contact point (m, world) at the last :meth:`contact_force`."""
        return self._p

    def native_support(self) -> str | None:
        """``None`` when the compiled loop can step this plant (no Python per sample: a
        built-in surface's geom, a linear or Hunt-Crossley calibrated law; ``supports``
        checks the ``law`` contact's law)."""
        if self._geom.native_spec() is None:
            why = "a surface of its own"
        elif self._track and type(self.contact) is not HuntCrossley:
            why = f'mujoco_contact = "calibrated" {self.contact.name}'
        else:
            return None
        return f'engine "mujoco" with {why} (Python per sample)'

    def native_spec(self) -> dict:
        """The compiled plant's input: the loaded library's path (or None), addresses, ids."""
        libs = sorted(Path(self._mj.__file__).parent.glob("libmujoco.so.*"))
        jmap = {k: getattr(self, "_" + k).tolist() for k in ("iq", "iv", "qadr", "dadr", "cont")}
        c, track = self.contact, None
        if self._track:  # a Hunt-Crossley law (native_support), re-linearised per sample
            track = {"k": c.k, "c15": 1.5 * c.c, "exponent": c.n, "delta_min": self._delta_min}
            track["scale"] = self._scale
        return {
            "law": self.mode == "law",  # the compiled law (the contact's native form)
            "track": track,
            "shift": float(self._shift),
            "joint_map": None if self._identity else jmap,
            "place": self._geom.native_spec(),
            "library": str(libs[0]) if len(libs) == 1 else None,
            "model": int(self.m._address),
            "data": int(self.d._address),
            "site": int(self.site_id),
            "tool_geom": int(self._gid),
        }

    def info(self) -> dict:
        return self._info

    def _relinearise(self, delta: float) -> float:
        """Tangent of the law at ``max(delta, floor)``: solref in place; returns the shift."""
        c = self.contact
        dl = max(delta, self._delta_min)
        F = c.normal_force(dl, 0.0)
        K = c.stiffness(dl)
        shift = dl - F / K if K > 0 else 0.0
        if shift < 0.0 or not K > 0:  # softening: secant, no force before touching
            K, shift = F / dl, 0.0
        B = max(c.damping(dl), 0.0)
        m = self.m
        m.pair_solref[0, 0] = -K * self._scale
        m.pair_solref[0, 1] = -B * self._scale
        return shift

    def contact_force(self, q, v):
        """``(f, delta, delta_dot, J)`` at ``(q, v)`` under the torque being held.

        ``f`` (N, world) is the force the robot applies to the environment:
        MuJoCo's constraint force (``mj_contactForce``) for ``calibrated`` and
        ``native``, the contact law for ``law``.
        """
        m, d = self.m, self.d
        if self._identity:
            self._qpos[:] = q
            self._qvel[:] = v
        else:
            self._set_state(q, v)
        p = self._xpos  # (a view: MuJoCo's value after each call below)
        if self._place:
            self._kin(m, d)
            if self._track:
                self._shift = self._relinearise(self.plane.penetration(p))
            self._geom.place(m, p, self._shift)
        self._fwd(m, d)
        self._p[:] = p
        jacp = self._jacp
        self._jac(m, d, jacp, None, self.site_id)
        J = jacp if self._identity else jacp[:, self._dadr][:, self._jorder]
        pdot = jacp @ self._qvel
        delta, nx, ny, nz = self.plane.local(*p.tolist())
        ddot = -float(pdot @ np.array((nx, ny, nz)))  # along the local normal
        if self.mode == "law":
            f, delta, ddot = self.contact.force(self.plane, p, pdot)
            return f, delta, ddot, J.copy()
        f = np.zeros(3)
        ncon = d.ncon
        if ncon:
            con, gid, f6 = d.contact, self._gid, self._f6
            geoms, frames = con.geom, con.frame
            for i in range(ncon):
                g1, g2 = geoms[i].tolist()
                if g1 != gid and g2 != gid:
                    continue
                self._cforce(m, d, i, f6)
                world = frames[i].reshape(3, 3).T @ f6[:3]  # on geom2, from geom1
                if g2 == gid:
                    f -= world
                else:
                    f += world
        return f, delta, ddot, J.copy()

    def _passive(self, m, d) -> None:
        """MuJoCo passive-force callback of ``"law"``: ``qfrc_passive -= J^T f``."""
        jacp = self._jacp
        self._jac(m, d, jacp, None, self.site_id)
        p = d.site_xpos[self.site_id]
        f, delta, _ = self.contact.force(self.plane, p, jacp @ d.qvel)
        if delta > 0.0:
            d.qfrc_passive[:] -= f @ jacp

    def step(self, q, v, tau, h: float, integrator: str):
        return self.advance(q, v, tau, h, 1, integrator)

    def advance(self, q, v, tau, h: float, n: int, integrator: str):
        """``n`` MuJoCo steps of ``h`` seconds under constant ``tau`` (applied joint torque)."""
        m, d = self.m, self.d
        opt = self._opt
        if opt.timestep != h:
            opt.timestep = h
        if self._identity:
            self._qpos[:] = q
            self._qvel[:] = v
            self._qfrc[:] = tau
        else:
            self._set_state(q, v)
            self._qfrc[:] = self._to_mj_dofs(tau)
        if self.mode == "law":
            mj = self._mj
            prev = mj.get_mjcb_passive()
            mj.set_mjcb_passive(self._cb)
            try:
                self._mj_step(m, d, n)
            finally:
                mj.set_mjcb_passive(prev)
        else:
            self._mj_step(m, d, n)
        if self._identity:
            return self._qpos.copy(), self._qvel.copy()
        return self._get_state()

    def effective_mass(self, q) -> float:
        """Mass (kg) the contact sees along the normal, from MuJoCo's ``M`` and Jacobian."""
        mj, m, d = self._mj, self.m, self.d
        self._set_state(q, np.zeros(self.model.nv))
        mj.mj_forward(m, d)
        mj.mj_jacSite(m, d, self._jacp, None, self.site_id)
        jn = self.plane.normal @ self._jacp
        x = np.zeros(m.nv)
        mj.mj_solveM(m, d, x.reshape(1, -1), jn.reshape(1, -1))
        w = float(jn @ x)
        return 1.0 / w if w > 0 else math.inf


def _full_inertia(mj, m, d, out) -> None:
    """Dense ``M`` into ``out`` (``mj_fullM`` changed signature in MuJoCo 3.4)."""
    try:
        mj.mj_fullM(m, d, out)
    except TypeError:  # MuJoCo < 3.4: mj_fullM(m, dst, qM)
        mj.mj_fullM(m, out, d.qM)
