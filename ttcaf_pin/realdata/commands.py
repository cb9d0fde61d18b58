"""``ttcaf-pin calibrate`` and ``ttcaf-pin estimate``: the CLI side of :mod:`ttcaf_pin.realdata`.

Both write into a staging folder and publish the set at the end
(:mod:`ttcaf_pin.outputs`), ``metrics.json`` last: a failure leaves no
half-written result.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..console import out_dir, say

__all__ = [
    "add_commands",
    "cmd_calibrate",
    "cmd_estimate",
    "calibration_figures",
    "estimate_figures",
]


def _robot(args):
    from ..robot import load_robot

    return load_robot(args.robot, frame=args.frame)


def _labels(robot):
    return [robot.model.names[j] for j in range(1, robot.model.njoints)]


def calibration_figures(fit: dict, labels) -> dict:
    """``residuals``: per joint, the filtered measured torque minus the URDF's and the identified
    model's prediction over the log."""
    from matplotlib.figure import Figure

    t, tau = fit["t"], fit["tau"]
    nv = tau.shape[1]
    fig = Figure(figsize=(10, 1.6 * nv + 1), layout="constrained")
    axes = fig.subplots(nv, 1, sharex=True)
    for i, ax in enumerate(np.atleast_1d(axes)):
        e0 = fit["tau_urdf"][:, i] - tau[:, i]
        e1 = fit["tau_identified"][:, i] - tau[:, i]
        ax.plot(t, e0, lw=0.8, color="0.6", label=f"URDF ({np.sqrt(np.mean(e0**2)):.3g} N m RMS)")
        ax.plot(
            t, e1, lw=0.9, color="C0", label=f"identified ({np.sqrt(np.mean(e1**2)):.3g} N m RMS)"
        )
        ax.set_ylabel(f"{labels[i]}\nN m", fontsize=8)
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(True, alpha=0.3)
    np.atleast_1d(axes)[-1].set_xlabel("t (s, from the log's start)")
    fig.suptitle("torque residual, model minus measured (filtered)")
    return {"residuals": fig}


def estimate_figures(arrays: dict, metrics: dict) -> dict:
    """``force``: the estimated force at the frame (components and norm) over the log."""
    from matplotlib.figure import Figure

    t, F = arrays["t"], arrays["f_hat"]
    fig = Figure(figsize=(10, 4.5), layout="constrained")
    ax = fig.subplots()
    for i, c in enumerate("xyz"):
        ax.plot(t, F[:, i], lw=0.8, label=f"f_{c}")
    ax.plot(t, np.linalg.norm(F, axis=1), lw=1.0, color="k", label="|f|")
    ax.axvline(metrics["warmup_s"], color="0.5", ls=":", lw=1)
    ax.set_xlabel("t (s, robot time from the log's first sample)")
    ax.set_ylabel("N")
    title = (
        f"estimated force at {metrics['frame']!r}: {metrics['force_rms_N']:.3g} N RMS, "
        f"{metrics['force_peak_N']:.3g} N peak after {metrics['warmup_s']:g} s"
    )
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return {"force": fig}


def _publish(out: Path, files: dict, figs: dict, metrics: dict) -> None:
    from ..io.outputs import publish, staging
    from ..io.plotting import save_figures

    with staging(out) as stage:
        for name, writer in files.items():
            writer(stage / name)
        if figs:
            save_figures(figs, stage)
        (stage / "metrics.json").write_text(json.dumps(metrics, indent=1, default=float) + "\n")
        publish(stage, out, "metrics.json")


def cmd_calibrate(args) -> int:
    from .fit import calibrate_log
    from .log import load_log, robot_grid
    from .store import save_calibration

    out = out_dir(args.out)
    robot = _robot(args)
    log = load_log(args.log, robot.nv)
    grid = robot_grid(log)
    cal = calibrate_log(robot, grid, path=str(log.path))
    m = {"log": str(args.log), "robot": args.robot, "frame": robot.frame, **cal.info}
    figs = {} if args.no_figures else calibration_figures(cal.fit, _labels(robot))
    _publish(out, {"calibration.npz": lambda p: save_calibration(p, cal, robot)}, figs, m)
    e = cal.estimator
    st = grid.stats
    say(args, f"calibrated {robot.name} on {m['duration_s']:.3g} s ({st['repeated_rows']} "
              f"repeated "
              f"rows, {st['skipped_samples']} skipped samples): torque residual "
              f"{m['torque_rms_total_Nm']:.3g} N m RMS "
              f"(URDF {m['torque_rms_total_urdf_Nm']:.3g}), "
              f"rank {m['rank']} of {m['parameters']}, payload change at {robot.frame!r} "
              f"{m['payload_change_kg']:+.3g} kg; estimator: {e['velocity']} velocity, "
              f"gain {e['gain']:.3g} 1/s")  # fmt: skip
    say(
        args,
        f"wrote {out}/calibration.npz, metrics.json"
        + ("" if args.no_figures else ", residuals.png"),
    )
    return 0


def cmd_estimate(args) -> int:
    from .log import load_log, robot_grid
    from .replay import estimate_log
    from .store import load_calibration

    out = out_dir(args.out)
    robot = _robot(args)
    friction, defaults = None, None
    if args.calibration:
        robot, friction, defaults, _ = load_calibration(args.calibration, robot)
    log = load_log(args.log, robot.nv)
    grid = robot_grid(log)
    arrays, m = estimate_log(robot, grid, friction=friction, estimator=args.estimator,
                             gain=args.gain, velocity=args.velocity, defaults=defaults,
                             warmup=args.warmup)  # fmt: skip
    m = {"log": str(args.log), "robot": args.robot, "calibration": args.calibration, **m}
    figs = {} if args.no_figures else estimate_figures(arrays, m)
    _publish(out, {"estimate.npz": lambda p: np.savez(p, **arrays)}, figs, m)
    gain = m["tuning"].get("gain", float("nan"))
    say(args, f"{args.estimator} on {len(arrays['t'])} samples ({m['velocity']['velocity']} "
              f"velocity, gain {gain:.3g} 1/s): force at {robot.frame!r} "
              f"{m['force_rms_N']:.3g} N RMS, {m['force_peak_N']:.3g} N peak "
              f"after {args.warmup:g} s")  # fmt: skip
    say(
        args, f"wrote {out}/estimate.npz, metrics.json" + ("" if args.no_figures else ", force.png")
    )
    return 0


def add_commands(sub) -> None:
    """Register ``calibrate`` and ``estimate`` on the CLI's subparsers."""
    s = sub.add_parser(
        "calibrate", help="identify the robot's dynamics and friction from a free-motion log"
    )
    s.add_argument("log", help="log .npz or .csv (t, q, v, tau)")
    s.add_argument("--robot", required=True, help="robot name or URDF path")
    s.add_argument("--frame", default=None, help="contact frame (default: the robot's)")
    s.add_argument("--out", default="ttcaf-out/calibrate", help="output folder")
    s.add_argument("--no-figures", action="store_true", help="skip the figures")
    s.add_argument("--quiet", action="store_true", help="no summary")
    s.set_defaults(func=cmd_calibrate)

    s = sub.add_parser("estimate", help="run the sensorless estimator over a log, causally")
    s.add_argument("log", help="log .npz or .csv (t, q, v, tau)")
    s.add_argument("--robot", required=True, help="robot name or URDF path")
    s.add_argument("--frame", default=None, help="contact frame (default: the robot's)")
    s.add_argument("--calibration", default=None, help="calibration.npz from ttcaf-pin calibrate")
    s.add_argument("--estimator", default="momentum", help="estimator (default momentum)")
    s.add_argument(
        "--gain", type=float, default=None, help="observer gain 1/s (default: from the noise)"
    )
    s.add_argument("--velocity", default=None, choices=("recorded", "difference", "filtered"),
                   help="velocity source (default: from the noise)")  # fmt: skip
    s.add_argument(
        "--warmup", type=float, default=1.0, help="s left out of the metrics (default 1)"
    )
    s.add_argument("--out", default="ttcaf-out/estimate", help="output folder")
    s.add_argument("--no-figures", action="store_true", help="skip the figures")
    s.add_argument("--quiet", action="store_true", help="no summary")
    s.set_defaults(func=cmd_estimate)
