"""The simulated robot is not the URDF: perturbed inertias, an unknown payload, joint friction.

A :class:`PlantError` describes how the *plant* (the simulated arm) differs
from the model the controller is given:

* ``link_mass_scale``: ``{link name: factor}``. The link's mass **and** its
  rotational inertia about its own centre of mass are multiplied by the
  factor; the centre of mass stays where the URDF puts it (a uniformly denser
  link). The link's inertia is read from the URDF's ``<inertial>`` and added,
  times ``factor - 1``, to the inertia of the Pinocchio joint that carries it
  (Pinocchio merges links joined by fixed joints into one body).
* ``payload``: a rigid body of ``mass`` (kg) with its centre of mass at ``com``
  (m, in the contact frame) and an optional rotational ``inertia`` about that
  centre (kg m^2, contact-frame axes; 3 diagonal values or a 3x3 matrix;
  default a point mass), fixed to the contact frame's parent body.
* ``joint_friction``: per-joint torque opposing the motion,

      tau_f(v) = coulomb tanh(v / v_eps) + viscous v        (N m, or N for prism.)

  ``coulomb`` (N m) and ``viscous`` (N m s/rad) are one value for every joint or
  one per degree of freedom. The Coulomb part is regularised over the velocity
  scale ``v_eps`` (rad/s, default :data:`FRICTION_V_EPS` = 0.01 rad/s: the full
  Coulomb torque above about 2 v_eps, a stiff but smooth viscous law of slope
  ``coulomb / v_eps`` below it). The plant's integrator step is chosen so that
  this slope stays resolved (see :meth:`JointFriction.max_rate`).

The plant equation becomes ``M' a + h' = tau - J^T f - tau_f(v)`` with ``M'``,
``h'`` of the perturbed model. :func:`perturbed_model` returns a new
``pin.Model`` (the robot's model is never modified): any engine that can be
built from a ``pin.Model`` simulates the same perturbed arm.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigurationError, URDFError

__all__ = [
    "PlantError",
    "Payload",
    "JointFriction",
    "FRICTION_V_EPS",
    "perturbed_model",
    "link_inertias",
    "payload_inertia",
]

#: Default velocity scale (rad/s or m/s) of the regularised Coulomb friction.
FRICTION_V_EPS = 0.01


def _per_joint(x, nv: int, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.size == 1:
        a = np.full(nv, float(a[0]))
    if a.size != nv:
        raise ConfigurationError(f"{what} needs 1 or {nv} values (one per joint), got {a.size}")
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ConfigurationError(f"{what} must be finite and >= 0, got {a.tolist()}")
    return a


@dataclass
class Payload:
    """A rigid body fixed to the contact frame.

    Attributes:
        mass: kg (> 0).
        com: Centre of mass in the contact frame (m).
        inertia: Rotational inertia about the centre of mass, contact-frame
            axes (kg m^2); ``None`` for a point mass.
    """

    mass: float
    com: tuple = (0.0, 0.0, 0.0)
    inertia: object = None

    def __post_init__(self):
        if not (math.isfinite(self.mass) and self.mass > 0):
            raise ConfigurationError(f"payload mass must be > 0 kg, got {self.mass!r}")
        c = np.asarray(self.com, dtype=float).reshape(-1)
        if c.size != 3 or not np.all(np.isfinite(c)):
            raise ConfigurationError(f"payload com must be 3 finite numbers, got {self.com!r}")
        self.com = tuple(float(x) for x in c)
        if self.inertia is not None:
            a = np.asarray(self.inertia, dtype=float)
            if a.size == 3:
                a = np.diag(a.reshape(-1))
            if a.shape != (3, 3) or not np.all(np.isfinite(a)):
                raise ConfigurationError(
                    "payload inertia must be 3 diagonal values or a 3x3 matrix (kg m^2)"
                )
            a = 0.5 * (a + a.T)
            if np.min(np.linalg.eigvalsh(a)) < 0:
                raise ConfigurationError("payload inertia must be positive semi-definite")
            self.inertia = a

    def spatial(self) -> pin.Inertia:
        """The payload as a ``pin.Inertia`` in the contact frame."""
        Ic = np.zeros((3, 3)) if self.inertia is None else np.asarray(self.inertia)
        return pin.Inertia(float(self.mass), np.array(self.com), Ic)


class JointFriction:
    """Regularised Coulomb + viscous joint friction ``coulomb tanh(v/v_eps) + viscous v``.

    Args:
        coulomb: N m (or N), one value or one per joint, >= 0.
        viscous: N m s/rad (or N s/m), one value or one per joint, >= 0.
        nv: Number of degrees of freedom.
        v_eps: Velocity scale of the Coulomb regularisation (rad/s), > 0.

    :meth:`torque` is the torque friction takes away from the joints (it
    opposes ``v``); the plant subtracts it from the applied torque.
    """

    def __init__(self, coulomb=0.0, viscous=0.0, nv: int = 1, v_eps: float = FRICTION_V_EPS):
        self.coulomb = _per_joint(coulomb, nv, "joint_friction.coulomb")
        self.viscous = _per_joint(viscous, nv, "joint_friction.viscous")
        if not (math.isfinite(v_eps) and v_eps > 0):
            raise ConfigurationError(f"joint_friction.v_eps must be > 0 rad/s, got {v_eps!r}")
        self.v_eps = float(v_eps)
        self.nv = nv
        self._inv_eps = 1.0 / self.v_eps
        self._has_coulomb = bool(np.any(self.coulomb > 0))
        self._tmp = np.zeros(nv)

    def torque(self, v: np.ndarray) -> np.ndarray:
        """Friction torque (nv) at joint velocity ``v``: a fresh array."""
        out = self.viscous * v
        if self._has_coulomb:
            np.multiply(v, self._inv_eps, out=self._tmp)
            np.tanh(self._tmp, out=self._tmp)
            self._tmp *= self.coulomb
            out += self._tmp
        return out

    def slope(self) -> np.ndarray:
        """Largest ``d tau_f / d v`` per joint (at ``v = 0``), N m s/rad."""
        return self.coulomb / self.v_eps + self.viscous

    def max_rate(self, Minv: np.ndarray) -> float:
        """Fastest friction decay rate (1/s) of ``v' = -M^-1 tau_f(v)`` near rest.

        The largest eigenvalue of ``M^-1 D`` with ``D = diag(slope)``: the plant
        step ``h`` must keep ``h * rate`` small for RK4 to be accurate (and
        below 2.78 to be stable).
        """
        d = np.sqrt(self.slope())
        S = d[:, None] * Minv * d[None, :]  # D^1/2 M^-1 D^1/2, same eigenvalues
        return float(np.max(np.linalg.eigvalsh(0.5 * (S + S.T))))

    def native_spec(self) -> dict:
        """What the compiled loop's copy of :meth:`torque` reads: ``viscous``, ``coulomb``
        (nv) and ``inv_eps`` (``1 / v_eps``)."""
        return {"viscous": self.viscous, "coulomb": self.coulomb, "inv_eps": self._inv_eps}

    def params(self) -> dict:
        return {
            "coulomb": self.coulomb.tolist(),
            "viscous": self.viscous.tolist(),
            "v_eps": self.v_eps,
        }

    def __bool__(self) -> bool:
        return bool(np.any(self.coulomb > 0) or np.any(self.viscous > 0))


@dataclass
class PlantError:
    """How the simulated arm differs from the URDF (the controller never sees it).

    Attributes:
        link_mass_scale: ``{link name: factor > 0}``.
        payload: :class:`Payload` at the contact frame, or ``None``.
        coulomb, viscous: Joint friction (one value or one per joint).
        v_eps: Coulomb regularisation velocity (rad/s).
    """

    link_mass_scale: dict = field(default_factory=dict)
    payload: Payload | None = None
    coulomb: object = 0.0
    viscous: object = 0.0
    v_eps: float = FRICTION_V_EPS

    def __post_init__(self):
        for name, s in self.link_mass_scale.items():
            if (
                isinstance(s, bool)
                or not isinstance(s, int | float)
                or not (math.isfinite(s) and s > 0)
            ):
                raise ConfigurationError(f"link_mass_scale.{name} must be > 0, got {s!r}")

    def friction(self, nv: int) -> JointFriction | None:
        """The :class:`JointFriction` for ``nv`` joints, or ``None`` when there is none."""
        fr = JointFriction(self.coulomb, self.viscous, nv, self.v_eps)
        return fr if fr else None

    def model(self, robot) -> pin.Model:
        """The perturbed copy of ``robot.model`` (see :func:`perturbed_model`)."""
        return perturbed_model(
            robot.model,
            robot.frame_id,
            link_mass_scale=self.link_mass_scale,
            payload=self.payload,
            urdf_path=robot.urdf_path,
        )

    def params(self) -> dict:
        out = {}
        if self.link_mass_scale:
            out["link_mass_scale"] = dict(self.link_mass_scale)
        if self.payload is not None:
            p = self.payload
            out["payload"] = {"mass": p.mass, "com": list(p.com)}
            if p.inertia is not None:
                out["payload"]["inertia"] = np.asarray(p.inertia).tolist()
        out["joint_friction"] = {
            "coulomb": np.asarray(self.coulomb, dtype=float).tolist(),
            "viscous": np.asarray(self.viscous, dtype=float).tolist(),
            "v_eps": self.v_eps,
        }
        return out


def link_inertias(urdf_path) -> dict[str, pin.Inertia]:
    """``{link name: pin.Inertia in the link frame}`` from a URDF's ``<inertial>`` tags.

    Links without ``<inertial>`` are absent. ``origin rpy`` rotates the
    inertia tensor into the link frame (URDF convention ``R = Rz(y) Ry(p) Rx(r)``).
    """
    path = Path(urdf_path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise URDFError(f"cannot read link inertias from {path}: {exc}") from None
    out = {}
    for link in root.iter("link"):
        inert = link.find("inertial")
        if inert is None:
            continue
        m_el = inert.find("mass")
        mass = float(m_el.get("value", "0")) if m_el is not None else 0.0
        org = inert.find("origin")
        xyz = np.zeros(3)
        rpy = np.zeros(3)
        if org is not None:
            xyz = np.array([float(x) for x in org.get("xyz", "0 0 0").split()])
            rpy = np.array([float(x) for x in org.get("rpy", "0 0 0").split()])
        i_el = inert.find("inertia")
        Ic = np.zeros((3, 3))
        if i_el is not None:
            g = {k: float(i_el.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
            Ic = np.array(
                [
                    [g["ixx"], g["ixy"], g["ixz"]],
                    [g["ixy"], g["iyy"], g["iyz"]],
                    [g["ixz"], g["iyz"], g["izz"]],
                ]
            )
        R = pin.rpy.rpyToMatrix(*rpy)
        out[link.get("name")] = pin.Inertia(mass, xyz, R @ Ic @ R.T)
    return out


def payload_inertia(model: pin.Model, frame_id: int, payload: Payload) -> tuple[int, pin.Inertia]:
    """``(joint id, inertia in that joint's frame)`` of a payload fixed to a frame."""
    fr = model.frames[frame_id]
    return fr.parentJoint, fr.placement.act(payload.spatial())


def perturbed_model(
    model: pin.Model,
    frame_id: int,
    *,
    link_mass_scale: dict | None = None,
    payload: Payload | None = None,
    urdf_path=None,
) -> pin.Model:
    """A copy of ``model`` with scaled link inertias and a payload at ``frame_id``.

    Args:
        model: The URDF model (not modified).
        frame_id: The contact frame (where the payload is fixed).
        link_mass_scale: ``{link name: factor}``; a link is a BODY frame of the
            model; its own inertia comes from the URDF at ``urdf_path``.
        payload: Added to the contact frame's parent joint.
        urdf_path: The URDF the model was built from (needed for
            ``link_mass_scale``).

    Raises:
        ConfigurationError: An unknown link name (the message lists the
            valid ones), or a link without mass.
    """
    out = pin.Model(model)
    scales = dict(link_mass_scale or {})
    if scales:
        bodies = {f.name: f for f in model.frames if f.type == pin.FrameType.BODY}
        if urdf_path is None:
            raise ConfigurationError("link_mass_scale needs the robot's URDF file")
        inert = link_inertias(urdf_path)
        massive = sorted(n for n in bodies if n in inert and inert[n].mass > 0)
        for name, s in scales.items():
            if name not in bodies or name not in inert or inert[name].mass <= 0:
                raise ConfigurationError(
                    f"link_mass_scale: no link {name!r} with mass in this robot; "
                    f"valid: {', '.join(massive)}"
                )
            fr = bodies[name]
            dI = fr.placement.act(inert[name])
            # I_joint += (s - 1) I_link: linear in the dynamic parameters
            out.inertias[fr.parentJoint] = pin.Inertia.FromDynamicParameters(
                out.inertias[fr.parentJoint].toDynamicParameters()
                + (float(s) - 1.0) * dI.toDynamicParameters()
            )
    if payload is not None:
        j, dI = payload_inertia(model, frame_id, payload)
        out.inertias[j] = out.inertias[j] + dI
    return out
