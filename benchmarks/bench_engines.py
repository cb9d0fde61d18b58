"""Every controller in both engines: the library's plant and MuJoCo.

On the paper preset, runs each row (controller/estimator) with
``simulation.engine = "pinocchio"``, with MuJoCo and its calibrated contact,
and with MuJoCo's default contact (``native`` without parameters). On the UR5
table (``examples/ur5_table.toml``), the rows of :data:`UR5_ROWS` in both
engines, and for its first row also MuJoCo with the contact law applied as a
force (``law``; on the paper's spring that is the library's own plant step
for step) and MuJoCo's default contact. Prints the markdown tables of peak
force errors (%) and writes the metrics as JSON (a rerun skips what is done).

    python benchmarks/bench_engines.py [--out engines.json] [--scenario paper ur5]

35 runs of 10-20 s simulated: a few minutes on an idle core.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from ttcaf_pin.exceptions import SimulationDiverged
from ttcaf_pin.scenario import Scenario, paper_scenario

ROOT = Path(__file__).resolve().parent.parent

ROWS = {
    "TTCAF + fuzzy": {"controller.type": "ttcaf"},  # the scenario's own fuzzy estimator
    "TTCAF + momentum": {"controller.type": "ttcaf", "estimator": {"type": "momentum"}},
    "TTCAF-fb + fuzzy": {"controller.type": "ttcaf-fb", "estimator": {}},
    "TTC + sensor": {"controller.type": "ttc", "estimator": {}},
    "TTCA + sensor": {"controller.type": "ttca", "estimator": {}},
    "TTCA + momentum": {"controller.type": "ttca", "estimator": {"type": "momentum"}},
    "SPR + sensor": {"controller.type": "spr", "estimator": {}},
    "sensor": {"controller.type": "sensor", "estimator": {}},
    "no-force": {"controller.type": "no-force", "estimator": {}},
}

KEYS = ("force_error_peak_pct", "force_error_rms_pct", "force_estimate_rms_error",
        "position_error_peak")  # fmt: skip

ENGINES = {
    "pinocchio": {"simulation.engine": "pinocchio"},
    "mujoco calibrated": {"simulation.engine": "mujoco"},
    "mujoco law": {"simulation.engine": "mujoco", "simulation.mujoco_contact": "law"},
    "mujoco default contact": {
        "simulation.engine": "mujoco",
        "simulation.mujoco_contact": "native",
    },
}


#: On the UR5 table (slower), the rows the engines are compared on; the law and
#: MuJoCo's default contact only for the first.
UR5_ROWS = ("TTCAF + fuzzy", "TTCAF + momentum", "TTCA + momentum")


def _wanted(sname: str, row: str, eng: str) -> bool:
    if sname == "paper":
        return eng != "mujoco law"
    return row in UR5_ROWS and (eng in ("pinocchio", "mujoco calibrated") or row == UR5_ROWS[0])


def scenarios() -> dict:
    return {
        "paper": paper_scenario(),
        "ur5": Scenario.from_toml(ROOT / "examples" / "ur5_table.toml"),
    }


def run(names, out: Path) -> dict:
    data = json.loads(out.read_text()) if out.is_file() else {}
    for sname in names:
        sc = scenarios()[sname]
        for row, over in ROWS.items():
            for eng, eover in ENGINES.items():
                key = f"{sname} | {row} | {eng}"
                if key in data or not _wanted(sname, row, eng):
                    continue
                t0 = time.process_time()
                try:
                    m = sc.replace(**over, **eover).run().to_dict()
                    rec = {k: m[k] for k in KEYS}
                except SimulationDiverged as exc:
                    rec = {"error": str(exc)}
                rec["cpu_s"] = time.process_time() - t0
                data[key] = rec
                print(key, rec, flush=True)
                out.write_text(json.dumps(data, indent=1) + "\n")
    return data


def table(data: dict, sname: str) -> str:
    head = "| row | " + " | ".join(ENGINES) + " |"
    lines = [head, "|---|" + "---:|" * len(ENGINES)]
    for row in ROWS:
        if not any(_wanted(sname, row, eng) for eng in ENGINES):
            continue
        cells = []
        for eng in ENGINES:
            rec = data.get(f"{sname} | {row} | {eng}")
            if rec is None:
                cells.append("-")
            elif "error" in rec:
                cells.append("diverged")
            else:
                cells.append(f"{rec['force_error_peak_pct']:.3g}")
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="engines.json")
    ap.add_argument("--scenario", nargs="+", default=["paper", "ur5"])
    args = ap.parse_args()
    data = run(args.scenario, Path(args.out))
    for s in args.scenario:
        print(f"\n## {s}: peak force error (%)\n\n{table(data, s)}")


if __name__ == "__main__":
    main()
