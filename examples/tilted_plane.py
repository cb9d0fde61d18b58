"""xarm7 onto a tilted plane: approach, impact, force ramp, tracking (from a scenario file).

The task is in ``examples/tilted_plane.toml``: a plane tilted 20 degrees, a
Kelvin-Voigt cover, ``orientation = "normal"`` (the tool's approach axis points
into the plane) and ``approach = 0.05`` (the run starts 5 cm off the plane and
comes in along its normal; contact is detected on the force estimate, then
the force is ramped to f_d(0) and the path is tracked).

Besides the usual figures (``result.save``) this script draws
``approach.png``: the contact point's height above the plane and its
reference, the normal force (true, estimated, desired) over the whole run
with the first touch, the detection and the start of tracking marked, and a
zoom on the impact.

Run: ``python examples/tilted_plane.py [--out DIR] [--duration S] [--no-animation]
[--estimator momentum|fuzzy|sensor]``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ttcaf_pin.cli import guarded
from ttcaf_pin.scenario import Scenario

SCENARIO = Path(__file__).with_name("tilted_plane.toml")


def approach_figure(result) -> Figure:
    """Height above the plane, normal force, and the impact, with the phase times."""
    m = result.metrics
    t = result.t
    n = result.plane.normal
    height = (result.p - result.plane.point) @ n * 1e3  # mm, > 0 off the surface
    height_ref = (result.p_ref - result.plane.point) @ n * 1e3
    marks = [
        (m["first_contact_s"], "first touch", "tab:red"),
        (m["contact_detected_s"], "contact detected", "tab:purple"),
        (m["tracking_start_s"], "tracking starts", "tab:green"),
    ]
    fig = Figure(figsize=(11, 8.5), layout="constrained")
    ax_h, ax_f, ax_z = fig.subplots(3, 1)
    ax_h.plot(t, height_ref, "k--", lw=1, label="reference")
    ax_h.plot(t, height, lw=1.2, label="contact point")
    ax_h.set_ylabel("height above the plane (mm)")
    ax_h.set_title("approach along the normal")
    for ax in (ax_f, ax_z):
        ax.plot(t, result.f_d_n, "k--", lw=1, label="desired $f_d$")
        ax.plot(t, result.f_n, lw=1.2, label="true $f$")
        ax.plot(t, result.f_hat_n, lw=1, alpha=0.8, label=r"estimate $\hat f$")
        ax.set_ylabel("normal force (N)")
    ax_f.set_title(
        f"whole run: peak force error {m['force_error_peak_pct']:.2f} % "
        f"(window {m['window'][0]:.2f}-{m['window'][1]:.2f} s)"
    )
    t0 = m["first_contact_s"] - 0.15
    t1 = m["tracking_start_s"] + 0.4
    sel = (t >= t0) & (t <= t1)
    ax_z.set_xlim(t0, t1)
    top = max(float(np.max(result.f_n[sel])), float(np.max(result.f_hat_n[sel])), 1e-3)
    ax_z.set_ylim(-0.05 * top, 1.15 * top)
    ax_z.set_title(
        f"impact: peak {m['impact_peak_force_N']:.2f} N (estimate "
        f"{m['impact_peak_force_estimate_N']:.2f} N), f_d(0) = {m['tracking_start_force_N']:.2f} N"
    )
    for ax in (ax_h, ax_f, ax_z):
        for x, label, color in marks:
            if np.isfinite(x):
                ax.axvline(x, color=color, lw=0.8, ls=":", label=label)
        ax.grid(alpha=0.3)
        ax.set_xlabel("t (s)")
    ax_h.legend(loc="upper right", fontsize=8)
    ax_z.legend(loc="lower right", fontsize=8)
    fig.suptitle(f"{result.name}: {result.robot.name}, {result.controller} + {result.estimator}")
    return fig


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
        result.save(out, animation=not args.no_animation)
        approach_figure(result).savefig(out / "approach.png", dpi=110)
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
