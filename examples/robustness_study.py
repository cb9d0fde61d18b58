"""Which controller holds the force without a sensor when the world is not as believed?

Runs every controller/estimator pairing on the paper preset under five
conditions and prints (and writes) a markdown table of peak and RMS force
errors over the steady-state window:

* ``nominal``: the environment is exactly what the controller believes;
* ``k x0.5`` / ``k x2``: the controller believes half / twice the true
  stiffness (``controller.nominal_stiffness``), so its reference penetration
  ``delta_d = f_d / k_nominal`` is wrong by a factor 2;
* ``hunt-crossley``: the true contact is nonlinear and damped,
  ``k delta^1.5 (1 + 1.5 c delta_dot)`` with the same force at 0.5 N, while
  the controller still believes the linear 86.9 N/m spring;
* ``noise``: seeded measurement noise on q (1e-5 rad) and v (1e-3 rad/s).

    python examples/robustness_study.py [--duration 20] [--workers 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

PAIRINGS = [
    ("ttcaf", "fuzzy"),
    ("ttcaf", "momentum"),
    ("ttcaf-fb", "fuzzy"),
    ("ttcaf-fb", "momentum"),
    ("ttca", "momentum"),
    ("ttc", "momentum"),
    ("spr", "momentum"),
    ("ttca", "sensor"),
    ("ttc", "sensor"),
    ("spr", "sensor"),
    ("sensor", "sensor"),
    ("no-force", "none"),
]
SENSORLESS = {"fuzzy", "momentum", "none"}

KF = 86.9
# Hunt-Crossley stiffness giving the spring's 0.5 N at the same penetration.
HC_K = 0.5 / (0.5 / KF) ** 1.5

CONDITIONS = {
    "nominal": {},
    "k x0.5": {"controller.nominal_stiffness": 0.5 * KF},
    "k x2": {"controller.nominal_stiffness": 2.0 * KF},
    "hunt-crossley": {
        "environment": {"model": "hunt-crossley", "stiffness": HC_K, "damping": 0.3},
        "controller.nominal_stiffness": KF,
    },
    "noise": {"simulation.q_noise": 1e-5, "simulation.v_noise": 1e-3, "simulation.seed": 1},
}


def run_one(controller: str, estimator: str, condition: str, duration: float) -> dict:
    from ttcaf_pin.exceptions import TTCAFError
    from ttcaf_pin.scenario import paper_scenario

    overrides = {"estimator": {"type": estimator}, "duration": duration}
    overrides.update(CONDITIONS[condition])
    try:
        m = paper_scenario(controller, **overrides).run().metrics
        return {"peak": m["force_error_peak_pct"], "rms": m["force_error_rms_pct"]}
    except TTCAFError as exc:  # a diverged run is a result too
        return {"error": str(exc)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=20.0, help="s per run (paper: 20)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default="ttcaf-out/robustness", help="output folder")
    ap.add_argument("--quick", action="store_true", help="three pairings only (smoke test)")
    args = ap.parse_args(argv)
    pairings = PAIRINGS[:1] + PAIRINGS[4:5] + PAIRINGS[-2:-1] if args.quick else PAIRINGS
    jobs = [(c, e, cond) for c, e in pairings for cond in CONDITIONS]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = {job: pool.submit(run_one, *job, args.duration) for job in jobs}
        results = {job: fut.result() for job, fut in futures.items()}

    head = "| controller | estimator | sensorless | " + " | ".join(CONDITIONS) + " |"
    lines = [head, "|---|---|---|" + "---:|" * len(CONDITIONS)]
    for c, e in pairings:
        cells = []
        for cond in CONDITIONS:
            r = results[(c, e, cond)]
            cells.append("diverged" if "error" in r else f"{r['peak']:.3g} / {r['rms']:.3g}")
        lines.append(
            f"| {c} | {e} | {'yes' if e in SENSORLESS else 'no'} | " + " | ".join(cells) + " |"
        )
    table = "\n".join(lines)
    print(f"peak / RMS force error % over [{args.duration / 2:g}, {args.duration:g}] s\n")
    print(table)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "robustness.md").write_text(table + "\n", encoding="utf-8")
    data = {f"{c}/{e}/{cond}": r for (c, e, cond), r in results.items()}
    (out / "robustness.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
