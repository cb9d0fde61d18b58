"""Franka Panda pressing on a vertical wall while sliding along it, without a force sensor.

The wall is the plane x = 0.55 m, its outward normal -x (towards the robot);
a linear spring of 2000 N/m (a stiff foam board: 3.5 mm for 7 N). The hand's
contact point (``panda_hand_tcp``) slides 20 cm along y and back in 10 s at
z = 0.4 m while pressing with ``f_d(t) = 5 + 2 sin(pi t)`` N. The environment
is known (the controller's belief is the true spring), so the force comes from
the reference penetration ``f_d / k`` and the estimator only has to cancel
the contact force in the dynamics (docs/theory.md, *The paper's scenario*).

This example writes the scenario with the Python API (``Scenario.from_dict``
takes exactly the layout of a scenario file; ``examples/ur5_table.toml`` shows
the file style). ``sc.to_toml()`` prints the equivalent file.

Estimator: the generalised momentum observer (``--estimator momentum``, the
default here), not the paper's fuzzy estimator. Why: it needs no tuning (it
gets about 1 % peak error out of the box), while the fuzzy estimator's
adaptation gain does not carry over well from the paper's arm: the paper's
1000 gives about 34 % peak error here; the library's default, the paper's
ratio 1000 / 86.9 times the believed stiffness (2.3e4 here), gives 9 %;
1e5 ... 2e5 give 1-2 %, and from about 2.5e5 the 1 kHz loop goes unstable
(the arm flails off the wall). A gain that must be found by trial, a factor
of two from instability, is not what one ships. Try
``--estimator fuzzy --fuzzy-gain 2e5`` to see it, and ``--compare`` for the
table of every option.

Run: ``python examples/panda_wall.py [--out DIR] [--duration S] [--no-animation]
[--estimator momentum|fuzzy] [--fuzzy-gain G] [--compare]``
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ttcaf_pin.cli import guarded
from ttcaf_pin.compare import format_table, metrics_table, run_variants
from ttcaf_pin.scenario import Scenario  # noqa: E402

#: The fuzzy estimator's gain when ``--estimator fuzzy`` is asked for: the
#: default (2.3e4 on this wall) is ~10x too slow for this task (module docstring).
FUZZY_GAIN = 2e5


def wall_scenario(duration: float = 10.0, estimator: dict | None = None) -> Scenario:
    """The Panda wall task; ``estimator`` is the ``[estimator]`` table."""
    return Scenario.from_dict(
        {
            "name": "panda-wall",
            "duration": duration,
            # Contact frame: example-robot-data's panda with its known tool
            # frame ``panda_hand_tcp``; the fingers are locked (they do not move
            # the contact point). q0: inverse kinematics onto the path start
            # from the robot's reference posture (hand pointing down).
            "robot": {"model": "panda"},
            "surface": {"point": [0.55, 0.0, 0.4], "normal": [-1.0, 0.0, 0.0]},
            "environment": {"model": "spring", "stiffness": 2000.0},
            "task": {
                "start": [0.55, -0.1, 0.4],
                "end": [0.55, 0.1, 0.4],
                # The path period stays 10 s whatever the duration: a short run
                # (--duration 2) is the start of the same task, not a faster one.
                "period": 10.0,
                "force": {"offset": 5.0, "amplitude": 2.0, "frequency": 0.5},
                # The hand keeps the posture's orientation (pointing down) and
                # presses the wall with its side, as this example always has;
                # "normal" (the default) turns it to face the wall.
                "orientation": "keep",
            },
            # Default gains for any arm: K = kappa M(q0), Lambda = kappa I, kappa = 0.1 / T.
            "controller": {"type": "ttcaf"},
            "estimator": estimator or {"type": "momentum"},
            "simulation": {"control_rate": 1000.0},
        }
    )


#: ``--compare``: (label, controller, estimator table).
ROWS = [
    ("ttcaf + fuzzy (default gain 2.3e4)", "ttcaf", {"type": "fuzzy"}),
    (f"ttcaf + fuzzy (gain {FUZZY_GAIN:g})", "ttcaf", {"type": "fuzzy", "gain": FUZZY_GAIN}),
    ("ttcaf + momentum", "ttcaf", {"type": "momentum"}),
    ("sensor", "sensor", {}),
    ("no-force", "no-force", {}),
]


def compare(base: Scenario, out: Path) -> dict:
    """Every row on the same task; prints a table and writes ``compare.json``."""
    variants = {label: {"controller.type": ctrl, "estimator": est} for label, ctrl, est in ROWS}
    table = metrics_table(run_variants(base, variants))
    print("\n" + format_table(table))
    out.mkdir(parents=True, exist_ok=True)
    (out / "compare.json").write_text(json.dumps(table, indent=2) + "\n", encoding="utf-8")
    return table


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="ttcaf-out/panda_wall", help="output folder")
    ap.add_argument("--duration", type=float, default=10.0, help="simulated time (s)")
    ap.add_argument("--no-animation", action="store_true", help="skip animation.html")
    ap.add_argument("--estimator", choices=["momentum", "fuzzy"], default="momentum")
    ap.add_argument("--fuzzy-gain", type=float, default=FUZZY_GAIN, help="fuzzy adaptation gain")
    ap.add_argument("--compare", action="store_true", help="also run every estimator option")
    args = ap.parse_args(argv)

    est = {"type": "momentum"}
    if args.estimator == "fuzzy":
        est = {"type": "fuzzy", "gain": args.fuzzy_gain}

    def run() -> None:  # errors become one "error: ..." line and exit 2 (3: diverged)
        sc = wall_scenario(args.duration, est)
        result = sc.run()
        result.save(args.out, animation=not args.no_animation)
        print(result.summary())
        print(f"wrote {Path(args.out) / 'metrics.json'}")
        if args.compare:
            compare(sc, Path(args.out))

    return guarded(run)


if __name__ == "__main__":
    sys.exit(main())
