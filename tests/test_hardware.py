"""The hardware sub-package without a robot: tool offset, torque-rate clamp, keys, exit 4."""

from __future__ import annotations

import numpy as np
import pytest

from ttcaf_pin.exceptions import ScenarioError
from ttcaf_pin.hardware import BACKENDS, RobotStopped, TorqueRateLimiter, with_tool_offset
from ttcaf_pin.robot import load_robot
from ttcaf_pin.scenario import Scenario

BASE = {
    "duration": 1.0,
    "robot": {"model": "panda"},
    "surface": {"point": [0.5, 0.0, 0.3], "normal": [0.0, 0.0, 1.0]},
    "environment": {"model": "spring", "stiffness": 5000.0},
    "task": {"start": [0.5, -0.05, 0.3], "end": [0.5, 0.05, 0.3], "period": 1.0,
             "force": {"offset": 5.0}},
}  # fmt: skip


def test_tool_offset_moves_the_contact_point_along_the_frame_axes():
    robot = load_robot("panda")
    off = np.array([0.01, -0.02, 0.1])
    tool = with_tool_offset(robot, off)
    q = robot.posture
    M = robot.frame_pose(q)
    assert tool.frame == f"{robot.frame}_tool"
    np.testing.assert_allclose(tool.frame_pose(q).translation, M.translation + M.rotation @ off,
                               atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(tool.frame_pose(q).rotation, M.rotation, atol=1e-12)
    assert with_tool_offset(robot, [0, 0, 0]) is robot


def test_torque_rate_limiter_clamps_each_step_and_counts():
    lim = TorqueRateLimiter(1000.0, 1e-3, np.zeros(2))
    out = lim(np.array([5.0, -0.5]))
    np.testing.assert_allclose(out, [1.0, -0.5])
    out = lim(np.array([5.0, -0.5]))
    np.testing.assert_allclose(out, [2.0, -0.5])
    assert lim.clamped == 2
    np.testing.assert_allclose(lim(np.array([2.5, 0.0])), [2.5, 0.0])
    assert lim.clamped == 2


def test_hardware_keys_validate_and_robot_model_may_be_left_out():
    d = {**BASE, "robot": {"frame": "link8", "tool_offset": [0, 0, 0.1]},
         "hardware": {"backend": "franka", "force_limit": 20.0}}  # fmt: skip
    sc = Scenario.from_dict(d)
    assert sc.hardware["force_limit"] == 20.0
    assert Scenario.from_dict(sc.to_dict()).to_dict() == sc.to_dict()
    with pytest.raises(ScenarioError, match="robot.model"):
        Scenario.from_dict({**BASE, "robot": {"frame": "link8"}})
    with pytest.raises(ScenarioError, match="hardware.force_limi"):
        Scenario.from_dict({**BASE, "hardware": {"force_limi": 1.0}})
    with pytest.raises(ScenarioError, match="hardware.force_limit"):
        Scenario.from_dict({**BASE, "hardware": {"force_limit": -1.0}})


def test_tool_offset_and_armature_reach_the_built_robot():
    d = {**BASE, "robot": {"model": "panda", "tool_offset": [0, 0, 0.05], "armature": [0.1]}}
    b = Scenario.from_dict(d).build()
    assert b["robot"].frame.endswith("_tool")
    np.testing.assert_allclose(b["robot"].model.armature, 0.1)


def test_robot_stopped_is_exit_4_naming_the_reason(capsys):
    from ttcaf_pin.cli import guarded

    def stop():
        raise RobotStopped("force limit: estimated contact force 31 N", 1.5)

    assert guarded(stop) == 4
    err = capsys.readouterr().err
    assert err.startswith("error: robot stopped at t = 1.500 s: force limit")


def test_franka_backend_is_registered():
    assert "franka" in BACKENDS
