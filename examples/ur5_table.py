"""UR5 pressing down on a table while sliding, from a scenario file.

The task is in ``examples/ur5_table.toml`` (the file style; ``panda_wall.py``
shows the Python API): a rubber pad (Hunt-Crossley contact) on a table top at
z = 0.2 m, the tool sliding 20 cm and back while pressing 5 + 2 sin(pi t) N.
This script loads the file, applies the command-line overrides with
``Scenario.replace`` (dotted keys, validated like the file), runs it, and
saves the results. ``ttcaf-pin run examples/ur5_table.toml`` does the same
from the shell.

Estimator: the paper's fuzzy estimator, with its adaptation gain raised to
5e4 (the file explains why; on the UR5 it works over a wide range of gains).

Run: ``python examples/ur5_table.py [--out DIR] [--duration S] [--no-animation]
[--estimator fuzzy|momentum] [--compare]``
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ttcaf_pin.cli import guarded
from ttcaf_pin.compare import format_table, metrics_table, run_variants
from ttcaf_pin.scenario import Scenario  # noqa: E402

SCENARIO = Path(__file__).with_name("ur5_table.toml")

#: ``--compare``: (label, dotted overrides).
ROWS = [
    ("ttcaf + fuzzy (default gain)", {"estimator": {"type": "fuzzy"}}),
    ("ttcaf + fuzzy (file: gain 5e4)", {}),
    ("ttcaf + momentum", {"estimator": {"type": "momentum"}}),
    ("sensor", {"controller.type": "sensor", "estimator": {}}),
    ("no-force", {"controller.type": "no-force", "estimator": {}}),
]


def compare(base: Scenario, out: Path) -> dict:
    """Every row on the same task; prints a table and writes ``compare.json``."""
    table = metrics_table(run_variants(base, dict(ROWS)))
    print("\n" + format_table(table))
    out.mkdir(parents=True, exist_ok=True)
    (out / "compare.json").write_text(json.dumps(table, indent=2) + "\n", encoding="utf-8")
    return table


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="ttcaf-out/ur5_table", help="output folder")
    ap.add_argument("--duration", type=float, default=None, help="simulated time (s); file: 10")
    ap.add_argument("--no-animation", action="store_true", help="skip animation.html")
    ap.add_argument(
        "--estimator",
        choices=["fuzzy", "momentum"],
        default=None,
        help="override the file's estimator (fuzzy keeps the file's gain)",
    )
    ap.add_argument("--compare", action="store_true", help="also run every estimator option")
    args = ap.parse_args(argv)

    def run() -> None:  # errors become one "error: ..." line and exit 2 (3: diverged)
        sc = Scenario.from_toml(SCENARIO)
        over = {}
        if args.duration is not None:
            over["duration"] = args.duration
        if args.estimator == "momentum":
            over["estimator"] = {"type": "momentum"}
        sc = sc.replace(**over)
        result = sc.run()
        result.save(args.out, animation=not args.no_animation)
        print(result.summary())
        print(f"wrote {Path(args.out) / 'metrics.json'}")
        if args.compare:
            compare(sc, Path(args.out))

    return guarded(run)


if __name__ == "__main__":
    sys.exit(main())
