"""An offline MuJoCo scene for franka-sim: the arm of a URDF plus a table or a wall.

franka-sim (a server that speaks Franka's network protocol on MuJoCo) loads the
MJCF that ``$FR3_MJCF`` names instead of downloading one. This script writes
that MJCF from the URDF the server serves (``GetRobotModel``), through the
library's own compiler (:func:`ttcaf_pin.mujoco_plant.mjcf_from_model`): one
body per joint with the URDF's inertias, a small tool sphere at the contact
point (the frame plus ``tool_offset``) and a box whose top face is the surface.
Only the tool and the box can collide (one MuJoCo contact pair). Bodies and
joints carry the URDF's names, so franka-sim finds ``joint1..7`` and ``link7``.

The contact is the surface's own, never the controller's belief. With
``--stiffness K`` (N/m) and ``--contact-damping B`` (N s/m) MuJoCo's soft
contact is calibrated to that linear law (the library's
:func:`~ttcaf_pin.mujoco_plant.calibrate_contact`: constant impedance, direct
``solref``, the tool body's inverse mass ``A`` of the compiled scene), so the
table has a stiffness one can state: a rubber pad on a table is a few kN/m to
a few tens of kN/m. Without ``--stiffness`` the pair takes ``--solref`` as
MuJoCo's native soft contact, whose static stiffness is about
``d / (1 - d) / (A dmax^2 tc^2)`` (with MuJoCo's default ``solimp`` some tens
of kN/m at the FR3's flange, and nonlinear within the first millimetre).

    python tools/franka_sim_scene.py FR3.urdf --frame fr3_link8 \\
        --tool-offset 0 0 0.1 --point 0.5 0 0.2 --normal 0 0 1 \\
        --stiffness 10000 --contact-damping 100 --out scene.xml
"""

from __future__ import annotations

import argparse
import re
import sys

import numpy as np

__all__ = ["scene_xml", "main"]

#: Half thickness of the box under the surface (m) and its half width.
BOX_HALF = (0.3, 0.3, 0.02)


def scene_xml(
    urdf: str,
    frame: str,
    point,
    normal,
    *,
    tool_offset=(0.0, 0.0, 0.0),
    solref=(0.01, 1.0),
    friction: float = 0.1,
    damping: float = 0.0,
    armature: float = 0.1,
    stiffness: float | None = None,
    contact_damping: float = 0.0,
) -> str:
    """MJCF text of the arm of ``urdf`` and a box whose top face is the plane (point, normal).

    ``solref`` is MuJoCo's contact ``(time constant s, damping ratio)``,
    ``friction`` the Coulomb coefficient of the tool on the box, ``damping``
    a viscous joint damping (N m s/rad) and ``armature`` a rotor inertia
    (kg m^2, on every joint) that the URDF does not have. franka-sim's idle
    position servo (kd 200 N m s/rad, explicit at 1 ms) needs the joints'
    inertia above about 0.1 kg m^2, as the real arm's rotors give: without an
    armature its wrist oscillates. ``stiffness`` (N/m) and ``contact_damping``
    (N s/m), when given, replace ``solref`` by MuJoCo's contact calibrated to
    that Kelvin-Voigt law (the module doc); friction is then MuJoCo's elliptic
    cone with the library's calibrated tangential slope.
    """
    from ttcaf_pin.contact import Plane
    from ttcaf_pin.hardware.tool import with_tool_offset
    from ttcaf_pin.mujoco_plant import mjcf_from_model
    from ttcaf_pin.robot import load_robot

    robot = with_tool_offset(load_robot(urdf, frame, locked_joints=[]), tool_offset)
    model = robot.model
    n = np.asarray(normal, dtype=float)
    plane = Plane(np.asarray(point, dtype=float), n / np.linalg.norm(n))
    mu = float(friction)
    pair = {
        "condim": "3" if mu > 0 else "1",
        "friction": f"{max(mu, 1e-6)!r} {max(mu, 1e-6)!r} 0.005 0.0001 0.0001",
        "solref": f"{solref[0]!r} {solref[1]!r}",
    }
    opts = {}
    if stiffness is not None:
        pair, opts = _calibrated_pair(model, robot.frame_id, plane, stiffness,
                                      contact_damping, mu, armature)  # fmt: skip
    xml = mjcf_from_model(model, robot.frame_id, plane, pair=pair, name=robot.name, **opts)
    # the URDF's names (franka-sim looks for joint1..7 and link7)
    for j in range(1, model.njoints):
        body = next(
            (f.name for f in model.frames if f.type == pin_body() and f.parentJoint == j),
            model.names[j],
        )
        xml = xml.replace(f'<body name="b{j}" ', f'<body name="{body}" ')
        xml = xml.replace(f'<joint name="j{j}" ', f'<joint name="{model.names[j]}" ')
    xml = re.sub(r'armature="[^"]*"', f'armature="{float(armature)!r}"', xml)
    if damping > 0:
        xml = xml.replace('damping="0"', f'damping="{float(damping)!r}"')
    # the plane becomes the top face of a box (a table or a wall), drawn and collided
    p_top = re.search(r'<geom name="surface" type="plane" size="0 0 1" pos="([^"]+)"', xml)
    top = np.array([float(v) for v in p_top.group(1).split()])
    centre = top - BOX_HALF[2] * plane.normal
    xml = xml.replace(
        p_top.group(0),
        f'<geom name="surface" type="box" size="{" ".join(map(repr, BOX_HALF))}" '
        f'pos="{" ".join(repr(float(v)) for v in centre)}" rgba="0.6 0.45 0.3 1"',
    )
    return xml


#: Operating force (N) of the contact calibration (a linear law: any force gives the same).
F_OP = 8.0


def _calibrated_pair(model, frame_id, plane, stiffness, damping, mu, armature):
    """The ``<pair>`` attributes and MJCF options of a calibrated Kelvin-Voigt contact."""
    import mujoco

    from ttcaf_pin.contact import Friction, KelvinVoigt
    from ttcaf_pin.mujoco_plant import (
        CALIBRATED_IMPEDANCE,
        IMPRATIO,
        calibrate_contact,
        mjcf_from_model,
    )

    fr = Friction(mu) if mu > 0 else None
    law = KelvinVoigt(float(stiffness), float(damping), friction=fr)
    xml = mjcf_from_model(model, frame_id, plane, pair=None)
    xml = re.sub(r'armature="[^"]*"', f'armature="{float(armature)!r}"', xml)
    m = mujoco.MjModel.from_xml_string(xml)
    A = float(m.body_invweight0[int(m.site_bodyid[m.site("contact").id]), 0])
    cal = calibrate_contact(law, F_OP, A, CALIBRATED_IMPEDANCE)
    fmt = lambda v: " ".join(repr(float(x)) for x in v)  # noqa: E731
    pair = {"condim": "1", "solref": fmt(cal["solref"]), "solimp": fmt(cal["solimp"])}
    opts = {}
    if fr is not None:
        c_t = fr.damping(F_OP)
        scale = (1.0 - CALIBRATED_IMPEDANCE) * A / IMPRATIO
        pair |= {"condim": "3", "friction": fmt([mu, mu, 0.0, 0.0, 0.0]),
                 "solreffriction": fmt([-c_t * scale, -c_t * scale])}  # fmt: skip
        opts = {"cone": "elliptic", "impratio": IMPRATIO}
    return pair, opts


def pin_body():
    import pinocchio as pin

    return pin.FrameType.BODY


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("urdf")
    ap.add_argument("--frame", required=True)
    ap.add_argument("--tool-offset", type=float, nargs=3, default=[0.0, 0.0, 0.0])
    ap.add_argument("--point", type=float, nargs=3, required=True)
    ap.add_argument("--normal", type=float, nargs=3, required=True)
    ap.add_argument("--solref", type=float, nargs=2, default=[0.01, 1.0])
    ap.add_argument("--friction", type=float, default=0.1)
    ap.add_argument("--damping", type=float, default=0.0)
    ap.add_argument("--armature", type=float, default=0.1)
    ap.add_argument("--stiffness", type=float, default=None, help="contact stiffness, N/m")
    ap.add_argument("--contact-damping", type=float, default=0.0, help="N s/m")
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    xml = scene_xml(
        a.urdf, a.frame, a.point, a.normal, tool_offset=a.tool_offset, solref=a.solref,
        friction=a.friction, damping=a.damping, armature=a.armature,
        stiffness=a.stiffness, contact_damping=a.contact_damping,
    )  # fmt: skip
    with open(a.out, "w") as fh:
        fh.write(xml)
    return 0


if __name__ == "__main__":
    sys.exit(main())
