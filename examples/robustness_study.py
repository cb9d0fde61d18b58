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
* ``noise``: seeded measurement noise on q (1e-5 rad) and v (1e-3 rad/s);
* ``k x0.25`` / ``k x4``: the belief a quarter / four times the truth (``k x4``
  and ``k x0.25`` here name the belief; the scenario files under
  ``examples/identification`` name the truth over the belief);
* ``wall +5 mm`` / ``wall -5 mm``: the wall 5 mm further / nearer than believed;
* ``stiff 1e4`` / ``stiff 1e5``: a damped Kelvin-Voigt contact of 1e4 N/m
  (20 N s/m) / 1e5 N/m (60 N s/m), known.

The rows ``+id`` are sensorless with online contact identification
(``[identification] model = "auto"``, momentum source; ``"linear"`` on the
stiff contacts), see ``docs/identification.md``.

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
    ("ttcaf+id", "momentum"),
    ("ttca+id", "momentum"),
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
    "k x0.25": {"controller.nominal_stiffness": 0.25 * KF},
    "k x4": {"controller.nominal_stiffness": 4.0 * KF},
    "wall +5 mm": {"surface.point": [1.205, 0.0, 0.0], "belief": {"point": [1.2, 0.0, 0.0]}},
    "wall -5 mm": {"surface.point": [1.195, 0.0, 0.0], "belief": {"point": [1.2, 0.0, 0.0]}},
    "stiff 1e4": {"environment": {"model": "kelvin-voigt", "stiffness": 1e4, "damping": 20.0}},
    "stiff 1e5": {"environment": {"model": "kelvin-voigt", "stiffness": 1e5, "damping": 60.0}},
}
STIFF = {"stiff 1e4", "stiff 1e5"}


def run_one(controller: str, estimator: str, condition: str, duration: float) -> dict:
    from ttcaf_pin.exceptions import TTCAFError
    from ttcaf_pin.scenario import paper_scenario

    overrides = {"estimator": {"type": estimator}, "duration": duration}
    overrides.update(CONDITIONS[condition])
    if controller.endswith("+id"):
        controller = controller[:-3]
        model = "linear" if condition in STIFF else "auto"
        overrides["identification"] = {"model": model}
    else:
        overrides["identification"] = {"model": "none"}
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
    ap.add_argument("--pairings", default=None, help="comma-separated controller/estimator")
    ap.add_argument("--conditions", default=None, help="comma-separated condition names")
    args = ap.parse_args(argv)
    pairings = PAIRINGS[:1] + PAIRINGS[4:5] + PAIRINGS[-4:-3] if args.quick else PAIRINGS
    if args.pairings:
        pairings = [tuple(p.split("/")) for p in args.pairings.split(",")]
    conditions = list(CONDITIONS) if not args.conditions else args.conditions.split(",")
    for cond in conditions:
        if cond not in CONDITIONS:
            ap.error(f"unknown condition {cond!r}; valid: {', '.join(CONDITIONS)}")
    jobs = [(c, e, cond) for c, e in pairings for cond in conditions]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = {job: pool.submit(run_one, *job, args.duration) for job in jobs}
        results = {job: fut.result() for job, fut in futures.items()}

    head = "| controller | estimator | sensorless | " + " | ".join(conditions) + " |"
    lines = [head, "|---|---|---|" + "---:|" * len(conditions)]
    for c, e in pairings:
        cells = []
        for cond in conditions:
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
