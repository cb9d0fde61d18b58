"""Latency of one ``Controller.step`` in a running loop: percentiles per arm.

A real 1 kHz loop cares about the worst step, not the median: this runs the
closed loop (controller + simulated plant, the plant untimed) for ``--steps``
samples per arm and estimator and times every ``step`` call on its own.
Prints one JSON object: per arm and estimator, ``p50_us``, ``p99_us``,
``p999_us``, ``max_us`` (microseconds), ``steps``, and how many steps exceeded
the control period.

    python benchmarks/bench_latency.py [--steps 3000] [--arms planar-2link ur5 panda]
        [--reference planned|streaming] [--watchdog]

``--clock cpu`` times each step with the thread's CPU clock instead of the wall
clock: on a shared machine it leaves out the time other processes held the
core (the wall clock's p99 is then the scheduler's time slice, not the step).

``--reference streaming`` solves the joint reference inside ``step``
(:class:`~ttcaf_pin.reference.StreamingTrajectory`): its inverse kinematics is
then part of every step's latency. ``--watchdog`` wraps the controller in a
:class:`~ttcaf_pin.watchdog.Watchdog`. The set-up time of the reference
(``reference_setup_s``: planning, or nothing when streaming) is reported too.

The first 200 steps are a warm-up and are not counted. Python's garbage
collector stays on (as in a user's loop); ``--no-gc`` turns it off to see
what it costs.
"""

from __future__ import annotations

import argparse
import gc
import json
import time

import numpy as np

from ttcaf_pin import (
    CosinePath,
    ForceProfile,
    Gains,
    Plane,
    Plant,
    Spring,
    TaskReference,
    Watchdog,
    joint_reference,
    load_robot,
    make_controller,
)

WARMUP = 200
DT = 1e-3


def _loop(name: str, estimator: str, steps: int, reference: str, watchdog: bool, clock) -> dict:
    robot = load_robot(name)
    q0 = robot.posture.copy()
    p0 = robot.frame_position(q0)
    n = -robot.frame_pose(q0).rotation[:, 2] if robot.nv >= 6 else np.array([-1.0, 0.0, 0.0])
    plane = Plane(p0 - 0.001 * n, n)  # the tool presses a wall by ~1 mm
    env = Spring(2000.0)
    t_dir = np.cross(n, [0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.cross(n, [1.0, 0.0, 0.0])
    t_dir /= np.linalg.norm(t_dir)
    duration = (steps + WARMUP) * DT
    path = CosinePath(plane.point, plane.point + 0.02 * t_dir, 4.0)
    task = TaskReference(plane, path, ForceProfile(2.0, 1.0, 0.5), env)
    t_ref = time.perf_counter()
    traj = joint_reference(robot, task, duration, 1.0 / DT, q0, mode=reference, check_limits=False)
    t_ref = time.perf_counter() - t_ref
    gains = Gains.paper() if name == "planar-2link" else Gains.default_for(robot, traj.q[0])
    ctrl = make_controller("ttcaf", robot, task, traj, gains=gains, estimator=estimator)
    if watchdog:
        ctrl = Watchdog(ctrl)
    plant = Plant(robot, plane, env)
    q, v = np.array(traj.q[0]), np.array(traj.v[0])
    ctrl.reset(0.0, q, v)
    lat = np.empty(steps + WARMUP)
    for k in range(steps + WARMUP):
        t = k * DT
        t0 = clock()
        tau = ctrl.step(t, q, v)
        lat[k] = clock() - t0
        for _ in range(5):
            q, v = plant.step(q, v, tau, DT / 5, "rk4")
    us = lat[WARMUP:] / 1e3
    return {
        "steps": int(us.size),
        "p50_us": round(float(np.percentile(us, 50)), 1),
        "p99_us": round(float(np.percentile(us, 99)), 1),
        "p999_us": round(float(np.percentile(us, 99.9)), 1),
        "max_us": round(float(us.max()), 1),
        "over_period": int(np.count_nonzero(us > DT * 1e6)),
        "reference_setup_s": round(t_ref, 3),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--arms", nargs="+", default=["planar-2link", "ur5", "panda"])
    ap.add_argument("--estimators", nargs="+", default=["fuzzy", "momentum"])
    ap.add_argument("--no-gc", action="store_true", help="disable the garbage collector")
    ap.add_argument("--reference", choices=("planned", "streaming"), default="planned")
    ap.add_argument("--watchdog", action="store_true", help="wrap the controller in a Watchdog")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall")
    args = ap.parse_args()
    if args.no_gc:
        gc.disable()
    out = {
        "control_period_us": DT * 1e6,
        "gc": not args.no_gc,
        "reference": args.reference,
        "watchdog": args.watchdog,
        "clock": args.clock,
        "arms": {},
    }
    clock = time.perf_counter_ns if args.clock == "wall" else time.thread_time_ns
    for arm in args.arms:
        out["arms"][arm] = {
            est: _loop(arm, est, args.steps, args.reference, args.watchdog, clock)
            for est in args.estimators
        }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
