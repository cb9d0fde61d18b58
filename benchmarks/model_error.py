"""Robustness to robot-model error: every sensorless controller/estimator, side by side.

Writes one scenario file per variant (from the two files in
``examples/model_error/``) and runs each through ``ttcaf-pin run``, then prints
the README's robustness table (peak / RMS force error %)::

    python benchmarks/model_error.py [--out ttcaf-out/model-error] [--only paper|ur5]

Conditions: the plant of the scenario file uncalibrated and calibrated, and
calibrated with the contact stiffness believed x0.5 (a linear belief at half
the true secant stiffness at the peak desired force). The "exact" column is the
same task with a plant equal to the URDF. A rerun skips variants whose
``metrics.json`` exists. Runs one variant at a time (about a minute each).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from ttcaf_pin.contact import make_contact_model
from ttcaf_pin.scenario import Scenario

HERE = Path(__file__).resolve().parent
EXAMPLES = HERE.parent / "examples" / "model_error"

#: (controller, estimator, identification) rows and the columns each is run in.
UNCAL, CAL, CAL_K = "uncalibrated", "calibrated", "calibrated, k x0.5"
COLUMNS = ["exact", UNCAL, CAL, CAL_K]
ROWS = [
    ("ttcaf", "fuzzy", False, ["exact", UNCAL, CAL, CAL_K]),
    ("ttcaf", "momentum", False, ["exact", UNCAL, CAL]),
    ("ttcaf", "momentum-corrected", False, [UNCAL]),
    ("ttca", "momentum", False, [UNCAL, CAL]),
    ("ttcaf", "momentum", True, [UNCAL, CAL]),  # + online contact identification, k x0.5
]

CASES = {
    "paper": ("paper_mass_friction.toml", {}),
    # the UR5 fuzzy gain of examples/ur5_table.toml
    "ur5": ("ur5_payload_friction.toml", {"gain": 5.0e4}),
}


def _half_stiffness(sc: Scenario) -> float:
    """Half the true secant stiffness at the peak desired force (N/m)."""
    env = {k: v for k, v in sc.environment.items() if k != "model"}
    contact = make_contact_model(sc.environment.get("model", "spring"), **env)
    fo = sc.task["force"]
    f_max = fo["offset"] + abs(fo.get("amplitude", 0.0))
    delta = contact.penetration_for(f_max)
    return 0.5 * f_max / delta


def variants(case: str, exact_from_readme: bool = False):
    """``(row, column, scenario)`` for every run of ``case``.

    Identified rows (``+ id``) believe half the contact stiffness and identify the
    contact online (``[belief]``, ``[identification] model = "auto"``); the other
    rows' ``k x0.5`` column is ``controller.nominal_stiffness`` at half the true
    secant stiffness (no identification).
    """
    fname, fuzzy_kw = CASES[case]
    base = Scenario.from_toml(EXAMPLES / fname)
    k_half = _half_stiffness(base)
    for ctrl, est, ident, cols in ROWS:
        est_tab = {"type": est, **(fuzzy_kw if est == "fuzzy" else {})}
        row = f"{ctrl} + {est}" + (" + id (k x0.5)" if ident else "")
        for col in cols:
            if col == "exact" and exact_from_readme:
                continue
            d = base.to_dict()
            d["controller"] = {"type": ctrl}
            d["estimator"] = est_tab
            tag = col.replace(", ", "-").replace(" ", "")
            d["name"] = f"{case}-{ctrl}-{est}{'-id' if ident else ''}-{tag}"
            d["task"]["calibrate"] = col.startswith("calibrated")
            if col == "exact":
                d.pop("plant", None)
            if col == CAL_K:
                d["controller"]["nominal_stiffness"] = k_half
            if ident:
                env = dict(base.environment)
                belief = {k: env[k] for k in ("model", "damping", "exponent") if k in env}
                belief["stiffness"] = 0.5 * env["stiffness"]
                d["belief"] = belief
                d["identification"] = {"model": "auto", "source": "momentum"}
            yield row, col, Scenario.from_dict(d, file=str(EXAMPLES / fname))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="ttcaf-out/model-error")
    ap.add_argument("--only", choices=sorted(CASES), default=None)
    ap.add_argument("--skip-exact", action="store_true", help="no runs of the exact plant")
    args = ap.parse_args(argv)
    out = Path(args.out)
    (out / "scenarios").mkdir(parents=True, exist_ok=True)
    env = dict(
        os.environ, PYTHONPATH=str(HERE.parent) + os.pathsep + os.environ.get("PYTHONPATH", "")
    )
    tables = {}
    for case in [args.only] if args.only else list(CASES):
        res = {}
        for row, col, sc in variants(case, args.skip_exact):
            toml = out / "scenarios" / f"{sc.name}.toml"
            toml.write_text(sc.to_toml(), encoding="utf-8")
            run_dir = out / "runs" / sc.name
            if not (run_dir / "metrics.json").is_file():
                cmd = [sys.executable, "-m", "ttcaf_pin.cli", "run", str(toml), "--out",
                       str(run_dir), "--no-animation", "--quiet"]  # fmt: skip
                p = subprocess.run(cmd, env=env, capture_output=True, text=True)
                if p.returncode != 0:
                    res[(row, col)] = f"exit {p.returncode}"
                    print(f"{sc.name}: {p.stderr.strip().splitlines()[-1:]}", flush=True)
                    continue
            m = json.loads((run_dir / "metrics.json").read_text())
            res[(row, col)] = f"{m['force_error_peak_pct']:.3g} / {m['force_error_rms_pct']:.3g}"
            print(f"{sc.name}: {res[(row, col)]}", flush=True)
        lines = [
            f"| controller + estimator | {' | '.join(COLUMNS)} |",
            "|---|" + "---:|" * len(COLUMNS),
        ]
        for ctrl, est, ident, _ in ROWS:
            row = f"{ctrl} + {est}" + (" + id (k x0.5)" if ident else "")
            cells = " | ".join(res.get((row, c), "-") for c in COLUMNS)
            lines.append(f"| {row} | {cells} |")
        tables[case] = "\n".join(lines)
        print(f"\n{case}:\n{tables[case]}\n", flush=True)
    (out / "model_error.md").write_text(
        "\n\n".join(f"{k}:\n\n{v}" for k, v in tables.items()) + "\n", encoding="utf-8"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
