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


class _Scripted:
    """A backend that plays a list of samples and records the commands it gets."""

    name = "scripted"

    def __init__(self, samples):
        from ttcaf_pin.hardware.backend import Conventions

        self.conventions = Conventions(gravity_compensated=False, torque_rate_limit=1000.0,
                                       measured_torque=False, period=1e-3)  # fmt: skip
        self.samples = list(samples)
        self.writes = []

    def read(self):
        if not self.samples:
            raise RuntimeError("end of the script")
        return self.samples.pop(0)

    def write(self, tau):
        self.writes.append(np.array(tau))


class _Recorder:
    """A controller stub: records its steps, answers a fixed torque."""

    def __init__(self, nv):
        from types import SimpleNamespace

        self.steps = []
        z = np.zeros(nv)
        self.last = SimpleNamespace(f_hat=np.zeros(3), q_d=None, v_d=z, e=z, edot=z,
                                    delta_c=0.0, saturated=False)  # fmt: skip
        self.nv = nv

    def reset(self, t, q, v):
        self.last.q_d = q

    def step(self, t, q, v, dt, tau_measured=None):
        self.steps.append((t, dt))
        return np.full(self.nv, 0.1)


def test_a_repeated_moving_state_is_stale_and_does_not_advance_the_controller():
    """franka-sim's stream repeats the last state while its physics stalls: no new
    information and no time elapsed for the arm, so the controller must not step."""
    from ttcaf_pin.hardware.backend import RobotSample
    from ttcaf_pin.hardware.run import HARDWARE_DEFAULTS, _Loop
    from ttcaf_pin.hardware.safety import TorqueRateLimiter

    robot = load_robot("panda")
    q0 = robot.angles_from_q(robot.posture)
    v = np.full(robot.nv, 0.01)

    def sample(k, j):  # the robot's clock at k ms, the physics' state j
        return RobotSample(k * 1e-3, q0 + 1e-5 * j, v)

    # states 0..3 fresh, state 3 repeated for 4 samples (a stall), then 4, 5
    script = [sample(0, 0), sample(1, 1), sample(2, 2), sample(3, 3)]
    script += [sample(k, 3) for k in (4, 5, 6, 7)] + [sample(8, 4), sample(9, 5)]
    be = _Scripted(script)
    hw = {**HARDWARE_DEFAULTS, "timeout": 0.5, "command_delay": 0}
    loop = _Loop(be, robot, hw, 64)
    loop.limiter = TorqueRateLimiter(loop.rate_limit, loop.period, np.zeros(robot.nv))
    ctrl = _Recorder(robot.nv)
    s = be.read()
    with pytest.raises(RobotStopped, match="end of the script"):
        loop.task(ctrl, s, duration=1.0)
    # six fresh states: six steps, each one period (the stall is not time for the arm)
    assert [round(t * 1e3) for t, _ in ctrl.steps] == [0, 1, 2, 3, 4, 5]
    assert loop.stale == 4 and loop.missed == 0
    assert len(be.writes) == 10  # every sample is answered, the stale ones with the held torque
    np.testing.assert_allclose(be.writes[4], be.writes[3])


def test_a_repeated_state_at_rest_is_not_stale():
    from ttcaf_pin.hardware.backend import RobotSample
    from ttcaf_pin.hardware.run import _stale

    q, z = np.zeros(7), np.zeros(7)
    assert not _stale(RobotSample(1e-3, q, z), RobotSample(0.0, q, z))
    assert _stale(RobotSample(1e-3, q, z + 0.1), RobotSample(0.0, q, z + 0.1))
    assert not _stale(RobotSample(1e-3, q + 1e-9, z + 0.1), RobotSample(0.0, q, z + 0.1))


def test_shipped_fr3_example_with_a_missing_urdf_is_one_error_line_before_connecting(
    tmp_path, monkeypatch, capsys
):
    """The example names the FR3's URDF next to it (the user puts it there): without the
    file the run stops on one line naming robot.urdf and the file, before the robot is
    contacted (exit 2, not a connection error)."""
    import shutil
    from pathlib import Path

    from ttcaf_pin.cli import main

    def connect(self):
        raise AssertionError("connected to the robot before checking robot.urdf")

    monkeypatch.setattr(BACKENDS["franka"], "connect", connect)
    toml = tmp_path / "fr3_table.toml"
    shutil.copy(Path(__file__).resolve().parents[1] / "examples" / "fr3_table.toml", toml)
    assert main(["run", str(toml), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: key 'robot.urdf' in "), err
    assert str(toml) in err[0] and str(tmp_path / "fr3.urdf") in err[0]
    assert "not found" in err[0]
