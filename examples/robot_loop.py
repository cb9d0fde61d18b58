"""Use the controller from your own 1 kHz loop (here the "robot" is the simulator's plant).

Everything a real loop needs is the sampled interface: ``reset`` once, then
``step(t, q, v)`` every period, which returns the joint torques; ``ctrl.last``
records the sample (force estimate ``f_hat``, errors, reference). The joint
reference is streamed (solved sample by sample, so a loop of any length starts
at once), and a watchdog holds the gravity torque on a bad sample. Nothing
here goes through ``simulate``: replace the two lines marked ROBOT with your
robot's driver.

    python examples/robot_loop.py [--duration 3]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ttcaf_pin.contact import Plane, Spring
from ttcaf_pin.controllers import make_controller
from ttcaf_pin.reference import (
    CosinePath,
    ForceProfile,
    StreamingTrajectory,
    TaskReference,
    inverse_kinematics,
)
from ttcaf_pin.robot import load_robot
from ttcaf_pin.simulation import Plant
from ttcaf_pin.watchdog import Watchdog


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=3.0, help="s")
    args = ap.parse_args(argv)

    robot = load_robot("ur5")
    # A table 20 cm below the tool's start, pressed from above (outward normal +z).
    plane = Plane([0.45, 0.1, 0.2], [0.0, 0.0, 1.0])
    belief = Spring(5000.0)  # what we believe about the table: 5 N is 1 mm
    path = CosinePath([0.45, 0.1, 0.2], [0.45, -0.1, 0.2], period=2.0 * args.duration)
    task = TaskReference(plane, path, ForceProfile(5.0, 2.0, 0.5), belief)

    # Start on the surface with the tool pointing down (the UR5 posture's orientation).
    R0 = robot.frame_pose(robot.posture).rotation
    q0 = inverse_kinematics(robot, path.position(0.0), R0, robot.posture)
    rate = 1000.0
    traj = StreamingTrajectory(robot, task, args.duration, rate, q0)  # nothing planned ahead
    ctrl = Watchdog(make_controller("ttcaf", robot, task, traj, estimator="momentum"))

    plant = Plant(robot, plane, Spring(5000.0))  # ROBOT: your arm
    q, v = q0.copy(), np.zeros(robot.nv)
    ctrl.reset(0.0, q, v)
    dt = 1.0 / rate
    errors = []
    for k in range(int(args.duration * rate)):
        t = k * dt
        tau = ctrl.step(t, q, v)  # joint torques for the next period
        q, v = plant.step(q, v, tau, dt, "rk4")  # ROBOT: send tau, read q and v
        f_true = plant.contact_force(q, v)[0]
        if t >= args.duration / 2:
            errors.append(task.force.value(t + dt) - float(-f_true @ plane.normal))
    peak = 100.0 * np.max(np.abs(errors)) / task.force.max
    print(f"UR5 table, ttcaf + momentum, own loop: peak force error {peak:.2f} % "
          f"(last f_hat = {np.round(ctrl.last.f_hat, 3).tolist()} N; "
          f"{ctrl.holds} samples held by the watchdog)")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
