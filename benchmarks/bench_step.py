"""Per-step cost of the hot path on both paths, as ratios over bare Pinocchio dynamics.

Prints one JSON object (``--markdown``: also the README's table). For each arm,
median microseconds of

* ``bare``: ``computeAllTerms`` + ``aba`` at one state, called from Python (what
  any controller and plant must at least pay; the issue's baseline);
* ``controller``: one TTCAF ``Controller.step`` (fuzzy estimator), Python path;
* ``closed_loop``: one 1 kHz closed-loop step (controller + one RK4 plant step);
* ``native_bare``: the same ``computeAllTerms`` + ``aba`` in C++ (no Python call);
* ``native_controller`` / ``native_closed_loop``: the compiled step
  (``ttcaf_pin.native``), amortised over a batch run in C++;
* ``own_loop``: what a robot loop pays per sample, one compiled
  ``Controller.step(t, q, v, dt=...)`` called from Python (TTCAF with the momentum
  observer, ``ttcaf_pin.native_step``), timed call by call against a bare step
  timed call by call just before it: ``own_loop_us`` (median), ``own_loop_p99_us``
  and ``own_loop_ratio`` (median step over median bare); ``own_loop_bare_p99_us``
  (the shared machine's own tail) and ``own_loop_python_ratio`` (the Python path);

and the ratios over ``bare``, measured interleaved in the same process (ratios,
not absolute times, are what compare across machines and loads). Cost growth
with substeps (the Panda's closed loop with 1, 2, 4, 8 RK4 steps per period) and
the paper preset's real-time factor on both paths (``simulate`` only, and the
whole ``ttcaf-pin paper`` run with its pre-run check); the modes and the shipped
identification examples against the plain preset (:func:`examples_real_time_factor`);
the compiled step on a
sphere, cylinder and mesh over the plane (:func:`bench_surfaces`).

    python benchmarks/bench_step.py [--repeat 2000] [--markdown]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np
import pinocchio as pin

from ttcaf_pin import native
from ttcaf_pin.contact import Plane, Spring
from ttcaf_pin.controllers import Gains, make_controller
from ttcaf_pin.reference import CosinePath, ForceProfile, TaskReference, plan_joint_reference
from ttcaf_pin.robot import load_robot
from ttcaf_pin.simulation import Plant


def _interleaved_us(fns: dict, repeat: int, batch: int = 20) -> dict:
    """Median microseconds per call of each function, measured in interleaved
    batches so that a load change on a shared machine hits all of them alike;
    also the median of the per-round ratios to the first function. A function
    given as ``(fn, n)`` does ``n`` calls itself (a batch run in C++)."""
    names = list(fns)
    fns = {n: (f if isinstance(f, tuple) else (f, 1)) for n, f in fns.items()}
    for fn, per in fns.values():  # warm up
        for _ in range(max(1, min(200, repeat) // per)):
            fn()
    rounds = max(1, repeat // batch)
    times = {n: np.empty(rounds) for n in names}
    for i in range(rounds):
        for n in names:
            fn, per = fns[n]
            calls = max(1, batch // per)
            t0 = time.perf_counter()
            for _ in range(calls):
                fn()
            times[n][i] = (time.perf_counter() - t0) / (calls * per)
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
    ctrl.step_backend = "python"  # the Python rows (the compiled step: own_loop)
    q, v = traj.q[0].copy(), traj.v[0].copy() + 0.01
    ctrl.reset(0.0, q, v)
    plant = Plant(robot, plane, env)
    own = make_controller("ttcaf", robot, task, traj, gains=gains, estimator="momentum")
    own.reset(0.0, q, v)
    return robot, ctrl, plant, q, v, own


def own_loop(robot, own, q, v, repeat: int) -> dict:
    """The robot loop's compiled ``Controller.step``, call by call, against bare dynamics."""
    if own.step_backend_reason is not None and own.step_backend_reason.startswith("not"):
        return {"own_loop_reason": own.step_backend_reason}
    m, d = robot.model, robot.model.createData()
    tau = np.zeros(robot.nv)
    dt = own.dt
    clock = time.perf_counter_ns
    n = max(5 * repeat, 10000)  # samples enough for a p99
    bare = np.empty(n)
    step = np.empty(n)
    for i in range(-200, n):  # the first 200: warm-up
        t0 = clock()
        pin.computeAllTerms(m, d, q, v)
        pin.aba(m, d, q, v, tau)
        t1 = clock()
        own.step(0.1, q, v, dt=dt)
        t2 = clock()
        if i >= 0:
            bare[i], step[i] = t1 - t0, t2 - t1
    out = {
        "own_loop_backend": "python" if own.step_backend_reason else "native",
        "own_loop_us": float(np.median(step) / 1e3),
        "own_loop_p99_us": float(np.percentile(step, 99) / 1e3),
        "own_loop_bare_us": float(np.median(bare) / 1e3),
        # the machine's own tail: a shared host preempts the bare step alike
        "own_loop_bare_p99_us": float(np.percentile(bare, 99) / 1e3),
    }
    out["own_loop_ratio"] = out["own_loop_us"] / out["own_loop_bare_us"]
    # the same call on the Python path, for comparison (its own bare steps alongside)
    own.step_backend = "python"
    for i in range(-50, n // 4):
        t0 = clock()
        pin.computeAllTerms(m, d, q, v)
        pin.aba(m, d, q, v, tau)
        t1 = clock()
        own.step(0.1, q, v, dt=dt)
        t2 = clock()
        if i >= 0:
            bare[i], step[i] = t1 - t0, t2 - t1
    own.step_backend = "auto"
    py_us = float(np.median(step[: n // 4]) / 1e3)
    out["own_loop_python_us"] = py_us
    out["own_loop_python_ratio"] = py_us / float(np.median(bare[: n // 4]) / 1e3)
    return out


def bench_arm(name: str, repeat: int, substeps: bool = False) -> dict:
    robot, ctrl, plant, q, v, own = _setup(name)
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

    fns = {"bare": bare, "controller": controller, "closed_loop": closed_loop}
    if native.available():
        import _ttcaf_pin_native as _native

        loop = native.NativeLoop(ctrl, plant, 200)
        sim = loop._sim  # the extension's object: batches without a Python call per step
        f = np.zeros(3)
        fns.update(
            native_bare=(lambda: _native.bench_bare(m, q, v, tau, 20), 20),
            native_controller=(lambda: sim.repeat_step(q, v, f, 20), 20),
            native_closed_loop=(lambda: sim.repeat_closed_loop(q, v, 1e-3, 1, 20), 20),
        )
        for sub in (2, 4, 8) if substeps else ():
            fns[f"native_closed_loop_sub{sub}"] = (
                lambda sub=sub: sim.repeat_closed_loop(q, v, 1e-3 / sub, sub, 20),
                20,
            )
    if substeps:
        for sub in (2, 4, 8):

            def python_sub(sub=sub):
                tau_c = ctrl.step(0.1, q, v)
                plant.advance(q, v, tau_c, 1e-3 / sub, sub, "rk4")

            fns[f"closed_loop_sub{sub}"] = python_sub
    res = {"nv": robot.nv}
    res.update(_interleaved_us(fns, repeat))
    res.update(own_loop(robot, own, q, v, repeat))
    return res


def bench_surfaces(name: str, repeat: int) -> dict:
    """The compiled closed-loop step on a curved surface over the same step on the plane.

    One arm, the plane case of :func:`_setup` (the tool pressing ~1 mm) and the same
    task on a sphere of radius 0.2 m touching the plane at its point, on a cylinder
    of that radius and on a closed mesh of that sphere (icosphere, 5120 facets,
    ``smooth`` contact as in the generality cases): the plant's surface and the
    controller's task (the path projected, the local normal per sample) both curved.
    ``native_<shape>_ratio``: median per-round ratio to ``native_plane``, interleaved.
    ``run_<shape>_ratio``: the same from whole compiled runs (``simulate``'s loop
    wall time per plant step, 1 s of each generality case against the plane's
    table case; the mesh's candidate cache is then rebuilt as the contact moves).
    """
    import trimesh

    from ttcaf_pin.surfaces import Cylinder, Mesh, Sphere

    robot, ctrl, plant, q, v, _ = _setup(name)
    task, traj = ctrl.task, ctrl.traj
    R = 0.2
    n = task.plane.normal
    c = task.plane.point - R * n
    t_dir = np.cross(n, [0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.cross(n, [1.0, 0.0, 0.0])
    ico = trimesh.creation.icosphere(subdivisions=4, radius=R)
    shapes = {
        "sphere": Sphere(c, R),
        "cylinder": Cylinder(c, t_dir, R),
        "mesh": Mesh(vertices=np.asarray(ico.vertices) + c, faces=ico.faces, smooth=True),
    }
    fns = {}
    for key, surf in {"plane": None, **shapes}.items():
        if surf is None:
            sim = native.NativeLoop(ctrl, plant, 200)._sim
        else:
            t = TaskReference(surf.tangent_plane(task.plane.point), task.path, task.force,
                              task.belief, surface=surf)  # fmt: skip
            tr = plan_joint_reference(robot, t, 0.2, 1000.0, traj.q[0], check_limits=False)
            cs = make_controller("ttcaf", robot, t, tr, gains=ctrl.gains)
            cs.reset(0.0, q, v)
            sim = native.NativeLoop(cs, Plant(robot, surf, plant.contact), 200)._sim
        fns[f"native_{key}"] = (lambda sim=sim: sim.repeat_closed_loop(q, v, 1e-3, 1, 20), 20)
    out = {"nv": robot.nv}
    out.update(_interleaved_us(fns, repeat))
    out.update(_surface_runs(name))
    return out


def _surface_runs(name: str, rounds: int = 7) -> dict:
    """Loop wall time per step of whole compiled runs of the generality cases (1 s each)."""
    import os
    import sys

    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
    from generality import case as plane_case
    from surface_cases import case

    from ttcaf_pin.scenario import Scenario

    robot = load_robot(name)
    plane = dict(plane_case(name, "table", "hunt-crossley", "momentum", robot=robot), duration=1.0)
    builds = {"plane": Scenario.from_dict(plane)}
    for shape in ("sphere", "cylinder", "mesh"):
        builds[shape] = Scenario.from_dict(case(name, shape, "circle", 1.0))
    built = {k: sc.build() for k, sc in builds.items()}
    from ttcaf_pin.simulation import simulate

    times: dict = {k: [] for k in built}
    subs: dict = {}
    for _ in range(rounds):
        for k, b in built.items():
            b["controller"].reset(0.0, b["q0"], np.zeros(b["robot"].nv))
            cfg = replace(b["config"], log_every=10)  # the metrics' Python pass stays short
            res = simulate(b["robot"], b["plane"], b["contact"], b["controller"], cfg, b["q0"])
            assert res.metrics["backend"] == "native", res.metrics.get("backend_reason")
            steps = round(b["config"].duration * b["config"].control_rate)  # control samples
            # per plant step: the substeps differ with each case's contact and arm mass
            times[k].append(res.metrics["wall_time_s"] / (steps * res.metrics["substeps"]))
            subs[k] = res.metrics["substeps"]
    t = {k: np.array(v) for k, v in times.items()}
    out = {f"run_{k}_us_per_plant_step": float(np.median(v) * 1e6) for k, v in t.items()}
    out.update({f"run_{k}_substeps": v for k, v in subs.items()})
    for k in ("sphere", "cylinder", "mesh"):
        out[f"run_{k}_ratio"] = float(np.median(t[k] / t["plane"]))
    return out


def paper_real_time_factor() -> dict:
    """The paper preset (20 s) on each available path: ``simulate``'s real-time
    factor, and the wall time of the whole run (build, pre-run check, simulate)."""
    from ttcaf_pin.scenario import paper_scenario

    sc = paper_scenario()
    built = sc.build()
    t0 = time.perf_counter()
    sc.check_built(built)
    out = {"paper_check_wall_s": time.perf_counter() - t0}  # the pre-run check alone
    for backend in ("python", "native") if native.available() else ("python",):
        t0 = time.perf_counter()
        sc = paper_scenario(**{"simulation.backend": backend})
        result = sc.run()
        total = time.perf_counter() - t0
        key = "paper" if backend == "python" else "native_paper"
        out.update(
            {
                f"{key}_real_time_factor": result.metrics["real_time_factor"],
                f"{key}_sim_wall_s": result.metrics["wall_time_s"],
                f"{key}_total_wall_s": total,
            }
        )
    return out


#: The modes timed next to the plain paper preset (issue 25 and after: each on the compiled
#: loop now; ``backend`` and ``backend_reason`` in the output say which path it took); and
#: the MuJoCo engine (compiled loop with MuJoCo stepped from C++ when the extension has
#: MuJoCo's headers, else the Python loop with the compiled controller step).
MODES = {
    "identification": {
        "controller.type": "ttca",
        "estimator": {"type": "momentum"},
        "identification": {"model": "auto"},
    },
    "approach": {"task.approach": 0.01},
    # an unknown environment is approached, then identified online
    "approach_identification": {
        "task.approach": 0.01,
        "controller.type": "ttca",
        "estimator": {"type": "momentum"},
        "identification": {"model": "auto"},
    },
    "mujoco": {"simulation.engine": "mujoco"},
    "mujoco_law": {"simulation.engine": "mujoco", "simulation.mujoco_contact": "law"},
    "mujoco_python_loop": {"simulation.engine": "mujoco", "simulation.backend": "python"},
}


#: The shipped identification examples on the paper arm (20 s each), timed next to the
#: plain paper preset (issue 25: the compiled identification at >= 0.5x its real-time factor).
EXAMPLES = (
    "identification/paper_hunt_crossley.toml",
    "identification/paper_k_x2.toml",
    "identification/paper_known.toml",
    "identification/paper_noise.toml",
    "identification/paper_stiff_1e4.toml",
    "identification/paper_stiff_1e5.toml",
    "identification/paper_wall_further.toml",
    "model_error/paper_mass_friction_identified.toml",
)


def examples_real_time_factor(rounds: int = 3) -> dict:
    """Real-time factor of ``simulate`` for each of :data:`EXAMPLES` and the plain paper
    preset, in interleaved rounds (medians; ``ratio``: over the preset's median in the same
    run), with the path each took."""
    import warnings
    from pathlib import Path

    from ttcaf_pin.scenario import load_scenario, paper_scenario

    root = Path(__file__).resolve().parents[1] / "examples"
    cases = {"paper": paper_scenario()}
    for rel in EXAMPLES:
        cases[Path(rel).stem] = load_scenario(root / rel)
    rtf = {n: [] for n in cases}
    info = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the examples' own RunWarnings
        for _ in range(rounds):
            for name, sc in cases.items():
                m = sc.run(check=False).metrics
                rtf[name].append(m["real_time_factor"])
                info[name] = (m["backend"], m.get("backend_reason"), m["substeps"])
    base = float(np.median(rtf["paper"]))
    out = {}
    for name in cases:
        med = float(np.median(rtf[name]))
        out[f"example_{name}"] = {
            "real_time_factor": med,
            "ratio": med / base,
            "backend": info[name][0],
            "backend_reason": info[name][1],
            "substeps": info[name][2],
        }
    return out


def modes_real_time_factor(duration: float = 4.0) -> dict:
    """Real-time factor of ``simulate`` for each of :data:`MODES` on the paper preset
    (``duration`` s), next to the plain preset in the same run (``ratio``), and the path
    it took (``backend``, ``backend_reason``); and the joint reference's planning time on
    each planner (20 s at 1 kHz)."""
    from importlib.util import find_spec

    from ttcaf_pin.reference import plan_joint_reference
    from ttcaf_pin.scenario import paper_scenario

    out = {}
    for name, over in {"paper": {}, **MODES}.items():
        if name.startswith("mujoco") and find_spec("mujoco") is None:
            continue  # (the extra ttcaf-pin[mujoco])
        r = paper_scenario(**over).replace(duration=duration).run(check=False)
        m = r.metrics
        out[f"mode_{name}"] = {
            "real_time_factor": m["real_time_factor"],
            "ratio": m["real_time_factor"] / out["mode_paper"]["real_time_factor"]
            if name != "paper"
            else 1.0,
            "backend": m["backend"],
            "backend_reason": m.get("backend_reason"),
        }
    b = paper_scenario().build()
    robot, task, q0 = b["robot"], b["controller"].task, b["trajectory"].q[0]
    for backend in ("python", "auto"):
        t0 = time.process_time()
        plan_joint_reference(robot, task, 20.0, 1000.0, q0, backend=backend)
        out[f"plan_cpu_s_{backend}"] = time.process_time() - t0
    return out


def markdown(out: dict) -> str:
    """The README's speed table from one run's JSON."""
    rows = [
        "| arm (nv) | bare us | controller / bare, Python | native | "
        "closed loop / bare, Python | native |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for name, r in out["arms"].items():
        rows.append(
            f"| {name} ({r['nv']}) | {r['bare_us']:.1f} | {r['controller_ratio']:.1f} | "
            f"{r.get('native_controller_ratio', float('nan')):.2f} | "
            f"{r['closed_loop_ratio']:.1f} | "
            f"{r.get('native_closed_loop_ratio', float('nan')):.2f} |"
        )
    rows += [
        "",
        "Robot loop, compiled `Controller.step` from Python (TTCAF + momentum):",
        "",
        "| arm | step median us | p99 us | bare p99 us | median / bare | Python path / bare |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for name, r in out["arms"].items():
        if "own_loop_us" in r:
            rows.append(
                f"| {name} | {r['own_loop_us']:.1f} | {r['own_loop_p99_us']:.1f} | "
                f"{r['own_loop_bare_p99_us']:.1f} | {r['own_loop_ratio']:.2f} | "
                f"{r['own_loop_python_ratio']:.1f} |"
            )
    if "paper_real_time_factor" in out:
        rows.append("")
        rows.append(
            f"Paper preset (20 s simulated): {out['paper_real_time_factor']:.0f}x real time on "
            f"the Python path, {out.get('native_paper_real_time_factor', float('nan')):.0f}x "
            "compiled."
        )
    if "mode_paper" in out:
        rows += ["", "| paper preset, mode | real time x | / plain | path |", "|---|---:|---:|---|"]
        for k, v in out.items():
            if k.startswith("mode_"):
                why = f" ({v['backend_reason']})" if v["backend_reason"] else ""
                rows.append(
                    f"| {k[5:]} | {v['real_time_factor']:.1f} | {v['ratio']:.3f} | "
                    f"{v['backend']}{why} |"
                )
    if "example_paper" in out:
        rows += ["", "| example (20 s) | real time x | / paper preset | substeps | path |",
                 "|---|---:|---:|---:|---|"]  # fmt: skip
        for k, v in out.items():
            if k.startswith("example_"):
                why = f" ({v['backend_reason']})" if v["backend_reason"] else ""
                rows.append(
                    f"| {k[8:]} | {v['real_time_factor']:.0f} | {v['ratio']:.2f} | "
                    f"{v['substeps']} | {v['backend']}{why} |"
                )
    if "plan_cpu_s_python" in out:
        rows.append("")
        rows.append(
            f"Joint reference (20 001 samples): {out['plan_cpu_s_python']:.2f} s CPU in "
            f"Python, {out['plan_cpu_s_auto']:.3f} s compiled."
        )
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=2000)
    ap.add_argument("--arms", nargs="*", default=["planar-2link", "ur5", "panda"])
    ap.add_argument("--no-paper", action="store_true")
    ap.add_argument("--no-modes", action="store_true", help="skip identification / approach")
    ap.add_argument("--no-surfaces", action="store_true", help="skip the curved-surface rows")
    ap.add_argument("--markdown", action="store_true", help="also print the README table")
    args = ap.parse_args()
    out = {
        "pinocchio": pin.__version__,
        "native": native.available(),
        "native_reason": native.unavailable_reason(),
        "arms": {},
    }
    for name in args.arms:
        out["arms"][name] = bench_arm(name, args.repeat, substeps=name == args.arms[-1])
    if native.available() and not args.no_surfaces:
        out["surfaces"] = {a: bench_surfaces(a, args.repeat) for a in ("ur5", "panda")}
    if not args.no_paper:
        out.update(paper_real_time_factor())
    if not args.no_modes:
        out.update(modes_real_time_factor())
        out.update(examples_real_time_factor())
    print(json.dumps(out, indent=2))
    if args.markdown:
        print(markdown(out))


if __name__ == "__main__":
    main()
