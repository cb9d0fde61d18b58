"""The robots this library knows and :func:`load_robot`: bundled URDFs,
example-robot-data arms (their contact frames, tool axes, postures) and URDF files."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..exceptions import ConfigurationError, FrameNotFound, RobotNotFound, URDFError
from .model import Robot, frame_id
from .urdf import build_from_urdf

__all__ = [
    "load_robot",
    "available_robots",
    "erd_names",
    "bundled_urdf_dir",
    "BUNDLED_ROBOTS",
    "ERD_ROBOTS",
    "TOOL_AXES",
    "ERD_POSTURES",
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


def bundled_urdf_dir() -> Path:
    """Folder holding the bundled URDF files (installed or in a source checkout)."""
    here = Path(__file__).resolve().parent.parent  # the ttcaf_pin package folder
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
        model, vis, col, missing = build_from_urdf(urdf_path, pdirs)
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
            model, vis, col, missing = build_from_urdf(urdf_path, pdirs)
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
        model, vis, col, missing = build_from_urdf(urdf_path, pdirs)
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
                from ..exceptions import UnknownName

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
