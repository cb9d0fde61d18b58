"""A contact point without a URDF frame: ``[robot] tool_offset``.

A tool (a probe, a pen, a polishing pad) is usually bolted to the flange with
no frame of its own in the URDF. :func:`with_tool_offset` adds one: a frame
``<frame>_tool`` fixed ``offset`` (m, in the axes of ``frame``) from ``frame``,
and returns the arm with that frame as its contact frame. The tool axis (the
approach direction in the frame's own axes) is unchanged.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..exceptions import ConfigurationError
from ..robot import Robot

__all__ = ["with_tool_offset"]


def with_tool_offset(robot: Robot, offset) -> Robot:
    """``robot`` with its contact frame moved by ``offset`` (m, 3 values, frame axes).

    A zero offset returns ``robot`` itself. The new frame is named
    ``<frame>_tool`` and sits on the same joint as ``frame``.
    """
    off = np.asarray(offset, dtype=float).reshape(-1)
    if off.size != 3 or not np.all(np.isfinite(off)):
        raise ConfigurationError(f"tool_offset must be 3 finite numbers (m), got {offset!r}")
    if not np.any(off):
        return robot
    model = robot.model.copy()
    parent = model.frames[robot.frame_id]
    name = f"{robot.frame}_tool"
    placement = parent.placement * pin.SE3(np.eye(3), off)
    model.addFrame(
        pin.Frame(name, parent.parentJoint, robot.frame_id, placement, pin.FrameType.OP_FRAME)
    )
    tool = Robot(
        model,
        robot.visual_model,
        robot.collision_model,
        name,
        robot.name,
        posture=robot.posture,
        urdf_path=robot.urdf_path,
        package_dirs=robot.package_dirs,
        locked_joints=robot.locked_joints,
        tool_axis=robot.tool_axis,
    )
    tool.missing_meshes = list(robot.missing_meshes)
    return tool
