"""Per-step cost of the hot path, as ratios over bare Pinocchio dynamics.

Prints one JSON object. For each arm: median microseconds of

* ``bare``: ``computeAllTerms`` + ``aba`` at one state (what any controller
  and plant must at least pay);
* ``controller``: one TTCAF ``Controller.step`` (fuzzy estimator);
* ``closed_loop``: one 1 kHz closed-loop step (controller + one RK4 plant step);

and ``controller_ratio`` / ``closed_loop_ratio`` over ``bare``, measured in the
same process (ratios, not absolute times, are what compare across machines).
Also the paper preset's real-time factor.

    python benchmarks/bench_step.py [--repeat 2000]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import pinocchio as pin

from ttcaf_pin.contact import Plane, Spring
from ttcaf_pin.controllers import Gains, make_controller
from ttcaf_pin.reference import CosinePath, ForceProfile, TaskReference, plan_joint_reference
from ttcaf_pin.robot import load_robot
from ttcaf_pin.simulation import Plant


def _interleaved_us(fns: dict, repeat: int, batch: int = 20) -> dict:
    """Median microseconds per call of each function, measured in interleaved
    batches so that a load change on a shared machine hits all of them alike;
    also the median of the per-round ratios to the first function."""
    names = list(fns)
    for fn in fns.values():  # warm up
        for _ in range(min(200, repeat)):
            fn()
    rounds = max(1, repeat // batch)
    times = {n: np.empty(rounds) for n in names}
    for i in range(rounds):
        for n in names:
            fn = fns[n]
            t0 = time.perf_counter()
            for _ in range(batch):
                fn()
            times[n][i] = (time.perf_counter() - t0) / batch
    out = {f"{n}_us": float(np.median(times[n]) * 1e6) for n in names}
    base = times[names[0]]
    for n in names[1:]:
        out[f"{n}_ratio"] = float(np.median(times[n] / base))
    return out


def _setup(name: str):
    robot = load_robot(name)
    q0 = robot.posture.copy()
    p0 = robot.frame_position(q0)
    pose = robot.frame_pose(q0)
    n = -pose.rotation[:, 2] if robot.nv >= 6 else np.array([-1.0, 0.0, 0.0])
    # A wall just ahead of the tool, the tool pressing it by ~1 mm.
    plane = Plane(p0 - 0.001 * n, n)
    env = Spring(2000.0)
    t_dir = np.cross(n, [0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.cross(n, [1.0, 0.0, 0.0])
    t_dir /= np.linalg.norm(t_dir)
    path = CosinePath(plane.point, plane.point + 0.02 * t_dir, 4.0)
    task = TaskReference(plane, path, ForceProfile(2.0, 1.0, 0.5), env)
    traj = plan_joint_reference(robot, task, 0.5, 1000.0, q0, check_limits=False)
    gains = Gains.paper() if name == "planar-2link" else Gains.default_for(robot, traj.q[0])
    ctrl = make_controller("ttcaf", robot, task, traj, gains=gains)
    q, v = traj.q[0].copy(), traj.v[0].copy() + 0.01
    ctrl.reset(0.0, q, v)
    plant = Plant(robot, plane, env)
    return robot, ctrl, plant, q, v


def bench_arm(name: str, repeat: int) -> dict:
    robot, ctrl, plant, q, v = _setup(name)
    m, d = robot.model, robot.model.createData()
    tau = np.zeros(robot.nv)

    def bare():
        pin.computeAllTerms(m, d, q, v)
        pin.aba(m, d, q, v, tau)

    def controller():
        ctrl.step(0.1, q, v)

    def closed_loop():
        tau_c = ctrl.step(0.1, q, v)
        plant.step(q, v, tau_c, 1e-3, "rk4")

    res = {"nv": robot.nv}
    res.update(
        _interleaved_us(
            {"bare": bare, "controller": controller, "closed_loop": closed_loop}, repeat
        )
    )
    return res


def paper_real_time_factor() -> dict:
    from ttcaf_pin.scenario import paper_scenario

    t0 = time.perf_counter()
    sc = paper_scenario()
    result = sc.run()
    total = time.perf_counter() - t0
    return {
        "paper_real_time_factor": result.metrics["real_time_factor"],
        "paper_sim_wall_s": result.metrics["wall_time_s"],
        "paper_total_wall_s": total,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=2000)
    ap.add_argument("--arms", nargs="*", default=["planar-2link", "ur5", "panda"])
    ap.add_argument("--no-paper", action="store_true")
    args = ap.parse_args()
    out = {"pinocchio": pin.__version__, "arms": {}}
    for name in args.arms:
        out["arms"][name] = bench_arm(name, args.repeat)
    if not args.no_paper:
        out.update(paper_real_time_factor())
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
