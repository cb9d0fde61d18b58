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

ROWS = [
    ("ttcaf", "fuzzy"),
    ("ttcaf", "momentum"),
    ("ttcaf-fb", "momentum"),
    ("ttca", "momentum"),
]

CASES = {
    "paper": ("paper_mass_friction.toml", {}),
    # the UR5 fuzzy gain of examples/ur5_table.toml
    "ur5": ("ur5_payload_friction.toml", {"gain": 5.0e4}),
}

COLUMNS = ["exact", "uncalibrated", "calibrated", "calibrated, k x0.5"]


def _half_stiffness(sc: Scenario) -> float:
    """Half the true secant stiffness at the peak desired force (N/m)."""
    env = {k: v for k, v in sc.environment.items() if k != "model"}
    contact = make_contact_model(sc.environment.get("model", "spring"), **env)
    fo = sc.task["force"]
    f_max = fo["offset"] + abs(fo.get("amplitude", 0.0))
    delta = contact.penetration_for(f_max)
    return 0.5 * f_max / delta


def variants(case: str):
    fname, fuzzy_kw = CASES[case]
    base = Scenario.from_toml(EXAMPLES / fname)
    k_half = _half_stiffness(base)
    for ctrl, est in ROWS:
        est_tab = {"type": est, **(fuzzy_kw if est == "fuzzy" else {})}
        for col in COLUMNS:
            d = base.to_dict()
            d["controller"] = {"type": ctrl}
            d["estimator"] = est_tab
            d["name"] = f"{case}-{ctrl}-{est}-{col.replace(', ', '-').replace(' ', '')}"
            d["task"]["calibrate"] = col.startswith("calibrated")
            if col == "exact":
                d.pop("plant", None)
            if col.endswith("k x0.5"):
                d["controller"]["nominal_stiffness"] = k_half
            yield ctrl, est, col, Scenario.from_dict(d, file=str(EXAMPLES / fname))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="ttcaf-out/model-error")
    ap.add_argument("--only", choices=sorted(CASES), default=None)
    args = ap.parse_args(argv)
    out = Path(args.out)
    (out / "scenarios").mkdir(parents=True, exist_ok=True)
    env = dict(
        os.environ, PYTHONPATH=str(HERE.parent) + os.pathsep + os.environ.get("PYTHONPATH", "")
    )
    tables = {}
    for case in [args.only] if args.only else list(CASES):
        res = {}
        for ctrl, est, col, sc in variants(case):
            toml = out / "scenarios" / f"{sc.name}.toml"
            toml.write_text(sc.to_toml(), encoding="utf-8")
            run_dir = out / "runs" / sc.name
            if not (run_dir / "metrics.json").is_file():
                cmd = [sys.executable, "-m", "ttcaf_pin.cli", "run", str(toml), "--out",
                       str(run_dir), "--no-animation", "--quiet"]  # fmt: skip
                p = subprocess.run(cmd, env=env, capture_output=True, text=True)
                if p.returncode != 0:
                    res[(ctrl, est, col)] = f"exit {p.returncode}"
                    print(f"{sc.name}: {p.stderr.strip().splitlines()[-1:]}", flush=True)
                    continue
            m = json.loads((run_dir / "metrics.json").read_text())
            res[(ctrl, est, col)] = (
                f"{m['force_error_peak_pct']:.3g} / {m['force_error_rms_pct']:.3g}"
            )
            print(f"{sc.name}: {res[(ctrl, est, col)]}", flush=True)
        lines = [
            f"| controller | estimator | {' | '.join(COLUMNS)} |",
            "|---|---|" + "---:|" * len(COLUMNS),
        ]
        for ctrl, est in ROWS:
            cells = " | ".join(res.get((ctrl, est, c), "-") for c in COLUMNS)
            lines.append(f"| {ctrl} | {est} | {cells} |")
        tables[case] = "\n".join(lines)
        print(f"\n{case}:\n{tables[case]}\n", flush=True)
    (out / "model_error.md").write_text(
        "\n\n".join(f"{k}:\n\n{v}" for k, v in tables.items()) + "\n", encoding="utf-8"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
