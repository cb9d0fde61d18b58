"""xarm7 onto a tilted plane: approach, impact, force ramp, tracking (from a scenario file).

The task is in ``examples/tilted_plane.toml``: a plane tilted 20 degrees, a
Kelvin-Voigt cover, ``orientation = "normal"`` (the tool's approach axis points
into the plane) and ``approach = 0.05`` (the run starts 5 cm off the plane and
comes in along its normal; contact is detected on the force estimate, then
the force is ramped to f_d(0) and the path is tracked).

Among the figures ``result.save`` writes (as ``ttcaf-pin run`` does) is
``approach.png``: the contact point's height above the plane and its
reference, the normal force (true, estimated, desired) over the whole run
with the first touch, the detection and the start of tracking marked, and a
zoom on the impact (:func:`ttcaf_pin.plot_approach.approach_figure`).

Run: ``python examples/tilted_plane.py [--out DIR] [--duration S] [--no-animation]
[--estimator momentum|fuzzy|sensor]``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ttcaf_pin.cli import guarded
from ttcaf_pin.scenario import Scenario

SCENARIO = Path(__file__).with_name("tilted_plane.toml")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="ttcaf-out/tilted_plane", help="output folder")
    ap.add_argument("--duration", type=float, default=None, help="simulated time (s); file: 10")
    ap.add_argument("--no-animation", action="store_true", help="skip animation.html")
    ap.add_argument("--estimator", choices=["momentum", "fuzzy", "sensor"], default=None)
    args = ap.parse_args(argv)

    def run() -> None:  # errors become one "error: ..." line and exit 2 (3: diverged)
        sc = Scenario.from_toml(SCENARIO)
        over = {}
        if args.duration is not None:
            over["duration"] = args.duration
            over["window"] = [min(4.0, args.duration / 2), args.duration]
        if args.estimator is not None:
            over["estimator"] = {"type": args.estimator}
        sc = sc.replace(**over)
        result = sc.run()
        out = Path(args.out)
        result.save(out, animation=not args.no_animation)  # approach.png among the figures
        print(result.summary())
        m = result.metrics
        print(
            f"first touch {m['first_contact_s']:.3f} s, detected {m['contact_detected_s']:.3f} s, "
            f"tracking from {m['tracking_start_s']:.3f} s; impact peak "
            f"{m['impact_peak_force_N']:.2f} N (f_d(0) = {m['tracking_start_force_N']:.2f} N)"
        )
        for w in m.get("warnings", []):
            print(f"warning: {w}", file=sys.stderr)
        print(f"wrote {out / 'metrics.json'} and {out / 'approach.png'}")

    return guarded(run)


if __name__ == "__main__":
    sys.exit(main())
