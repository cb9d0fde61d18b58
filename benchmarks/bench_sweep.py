"""Sweep throughput: process pool with 1 and N workers, and Dask, on the same variants.

Runs ``--variants`` paper-preset variants (TTCAF, wall stiffness spread over
[43.45, 173.8] N/m, ``--duration`` s each; nothing cached) three times:

* ``process_1``: local process pool, 1 worker (the per-task reference);
* ``process_N``: local process pool, ``--workers`` workers;
* ``dask``: a Dask LocalCluster with ``--workers`` worker processes (1 thread
  each), through the same submit/wait code path. Cluster start-up is timed
  separately (``dask_startup_s``): it is paid once per sweep, not per task.

Prints one JSON object: wall times, ``speedup`` (process_1 / process_N),
``task_s`` (process_1 wall / variants), ``dask_overhead_per_task_s`` (the
extra wall time per task slot on Dask against the process pool: (dask -
process_N) * workers / variants) and its percentage of ``task_s``; whether
all three runs gave identical metrics; and the load average.

Wall-clock figures need an otherwise idle machine. Per run, the figures
measured inside the workers are robust to other load: ``*_task_elapsed_s`` /
``*_task_cpu_s`` (mean per task), ``*_dispatch_per_task_s`` (slots x wall -
sum of task wall times, per task: what the executor adds) and
``*_cpu_efficiency`` (task CPU time / (slots x wall)); hence
``dask_extra_dispatch_per_task_s`` (Dask's dispatch minus the pool's) and its
percentage of a task.

    python benchmarks/bench_sweep.py [--variants 16] [--duration 20] [--workers 2] [--no-dask]
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import time

from ttcaf_pin.sweep import TIMING_METRICS, run_sweep


def _spec(n: int, duration: float) -> dict:
    return {
        "base": "paper",
        "set": {"duration": duration},
        "axes": {"environment.stiffness": {"linspace": [43.45, 173.8, n]}},
    }


def _timed(spec, executor, workers, slots, res, name):
    t0 = time.perf_counter()
    table = run_sweep(spec, executor, workers=workers)
    wall = time.perf_counter() - t0
    st = table.stats
    assert st["failed"] == 0, [r["error"] for r in table if r["error"]]
    n = st["ran"]
    res[f"{name}_wall_s"] = round(wall, 3)
    # inside the workers: wall time and CPU time of the tasks themselves
    res[f"{name}_task_elapsed_s"] = round(st["task_elapsed_s"] / n, 3)
    res[f"{name}_task_cpu_s"] = round(st["task_cpu_s"] / n, 3)
    # what the executor adds per task slot: start-up, dispatch, result transfer, idle tail
    res[f"{name}_dispatch_per_task_s"] = round((wall * slots - st["task_elapsed_s"]) / n, 4)
    # share of the slots' wall time our tasks got as CPU (< 1: other load, or overhead)
    res[f"{name}_cpu_efficiency"] = round(st["task_cpu_s"] / (wall * slots), 3)
    rows = [{k: v for k, v in r.items() if k not in TIMING_METRICS} for r in table]
    return wall, rows


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--variants", type=int, default=16)
    ap.add_argument("--duration", type=float, default=20.0, help="simulated s per variant")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-dask", action="store_true", help="skip the Dask run")
    args = ap.parse_args(argv)
    spec = _spec(args.variants, args.duration)
    n, w = args.variants, args.workers
    load0 = os.getloadavg()
    res = {"variants": n, "duration_s": args.duration, "workers": w, "cpu_count": os.cpu_count()}
    wall1, rows1 = _timed(spec, "process", 1, 1, res, "process_1")
    wallN, rowsN = _timed(spec, "process", w, w, res, f"process_{w}")
    res["speedup"] = round(wall1 / wallN, 3)
    res["task_s"] = round(wall1 / n, 3)
    identical = rows1 == rowsN
    if not args.no_dask:
        from distributed import Client, LocalCluster

        t0 = time.perf_counter()
        cluster = LocalCluster(
            n_workers=w,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
        client.wait_for_workers(w)
        startup = time.perf_counter() - t0
        try:
            wallD, rowsD = _timed(spec, client, None, w, res, "dask")
        finally:
            client.close()
            cluster.close()
        over = (wallD - wallN) * w / n
        disp = res["dask_dispatch_per_task_s"] - res[f"process_{w}_dispatch_per_task_s"]
        res.update(
            {
                "dask_startup_s": round(startup, 3),
                "dask_speedup": round(wall1 / wallD, 3),
                "dask_overhead_per_task_s": round(over, 4),
                "dask_overhead_pct_of_task": round(100.0 * over / (wall1 / n), 2),
                # the same, from the workers' own task times (robust to other load)
                "dask_extra_dispatch_per_task_s": round(disp, 4),
                "dask_extra_dispatch_pct_of_task": round(
                    100.0 * disp / res["dask_task_elapsed_s"], 2
                ),
            }
        )
        identical = identical and rows1 == rowsD
    res["metrics_identical"] = identical
    res["loadavg_before"] = [round(x, 2) for x in load0]
    res["loadavg_after"] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(res))
    return res


if __name__ == "__main__":
    main()
