"""Command line: ttcaf-pin robots | frames | paper | run | check | compare | sweep | calibrate |
estimate.

Exit codes (docs/cli.md): 0 success; 2 bad input, with one ``error: ...``
line on stderr and no traceback; 3 a simulation diverged (with its time).
Set ``TTCAF_DEBUG=1`` to see the traceback of an error.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from .console import out_dir, say
from .exceptions import SimulationDiverged, TTCAFError

__all__ = ["main", "guarded", "PAPER_FIGURES"]

#: The paper's reported figures per controller (its Figs. 5, 6, 8), for the summaries.
PAPER_FIGURES = {
    "ttcaf": "under +-1.5 % (Fig. 8)",
    "ttc": "+-2.5 % (Fig. 8)",
    "ttca": "about +-2 % (Fig. 8)",
    "spr": "+-10 % (Fig. 8)",
    "sensor": "errors below 1e-4 (Fig. 6)",
    "no-force": "does not track (Fig. 5)",
    "ttcaf-fb": "(not in the paper)",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2
        raise _UsageError(f"{message} (see: {self.prog} --help)")


class _UsageError(Exception):
    pass


def _progress(args):
    """The ``progress`` argument of the library: bars on a terminal, or always."""
    if getattr(args, "progress", False):
        return "always"
    return not getattr(args, "quiet", False)


class _Warnings:
    """Prints each warning once, as a ``warning: ...`` line on stderr."""

    def __init__(self, prefix: str = ""):
        self.prefix = prefix
        self.seen: set[str] = set()

    def __call__(self, message: str) -> None:
        if message not in self.seen:
            self.seen.add(message)
            print(f"warning: {self.prefix}{message}", file=sys.stderr, flush=True)

    def rest(self, metrics: dict) -> None:
        for m in metrics.get("warnings") or []:
            self(m)


def _note(message: str) -> None:
    print(f"note: {message}", file=sys.stderr, flush=True)


# ------------------------------------------------------------------ commands
def cmd_robots(args) -> int:
    from .robot import BUNDLED_ROBOTS, ERD_ROBOTS, erd_names

    print("bundled:")
    for name, b in BUNDLED_ROBOTS.items():
        print(f"  {name:16s} {b.description} (contact frame {b.frame!r})")
    print("example-robot-data arms with a known contact frame:")
    for name, frame in ERD_ROBOTS.items():
        print(f"  {name:16s} contact frame {frame!r}")
    others = [n for n in erd_names() if n not in ERD_ROBOTS]
    print("other example-robot-data models (default contact frame: the model's last frame, "
          "which may not be a tool; choose one with --frame / robot.frame, "
          "`ttcaf-pin frames NAME` lists them):")  # fmt: skip
    print("  " + ", ".join(others))
    return 0


def cmd_frames(args) -> int:
    from .robot import inspect_urdf, load_robot

    robot = load_robot(args.robot, package_dirs=args.package_dir or None, locked_joints=[])
    if robot.missing_meshes:
        print(f"warning: mesh files not found: {', '.join(robot.missing_meshes)} "
              "(give --package-dir)", file=sys.stderr)  # fmt: skip
    m = robot.model
    from .robot import BUNDLED_ROBOTS, ERD_ROBOTS

    known = args.robot in BUNDLED_ROBOTS or args.robot in ERD_ROBOTS
    how = "" if known else " (the model's last frame: no known tool frame; choose with --frame)"
    print(f"{robot.name}: nq={m.nq} nv={m.nv}, default contact frame {robot.frame!r}{how}")
    for line in _frame_placement(robot):
        print(line)
    if robot.urdf_path is not None and Path(robot.urdf_path).is_file():
        info = inspect_urdf(robot.urdf_path)
        print("joints:")
        for j in info["joints"]:
            lim = ""
            if j["lower"] is not None and j["type"] in ("revolute", "prismatic"):
                lim = f" [{j['lower']:.4g}, {j['upper']:.4g}]"
            eff = f" effort {j['effort']:g}" if j["effort"] else ""
            print(f"  {j['name']:32s} {j['type']:10s} {j['parent']} -> {j['child']}{lim}{eff}")
    print("frames:")
    for f in list(m.frames)[1:]:
        print(f"  {f.name:40s} {str(f.type).split('.')[-1]:10s} (joint {m.names[f.parentJoint]})")
    return 0


def _frame_placement(robot) -> list[str]:
    """Where the contact frame is at the robot's default posture, and a rough reach: enough
    to place a surface without trial and error."""
    import numpy as np
    import pinocchio as pin

    m, d = robot.model, robot.model.createData()
    q = robot.posture
    pin.framesForwardKinematics(m, d, q)
    pose = d.oMf[robot.frame_id]
    axis = pose.rotation @ np.asarray(robot.tool_axis, dtype=float)
    chain = [j for j in m.supports[m.frames[robot.frame_id].parentJoint] if j > 0 and m.nvs[j] > 0]
    base = d.oMi[chain[0]].translation if chain else np.zeros(3)
    # rough reach: the joint origins' distances along the chain, first moving joint to the frame
    pts = [d.oMi[j].translation for j in chain] + [pose.translation]
    reach = float(sum(np.linalg.norm(b - a) for a, b in zip(pts[:-1], pts[1:])))

    def fmt(x):
        return "[" + ", ".join(f"{float(v):.3f}" for v in x) + "]"

    return [
        f"contact frame {robot.frame!r} at the default posture: position "
        f"{fmt(pose.translation)} m, approach axis {fmt(axis)} (world)",
        f"first moving joint at {fmt(base)} m; rough reach {reach:.3f} m (sum of the joint "
        "offsets along the chain: surfaces farther from that joint are out of reach)",
    ]


def _save_result(result, out: Path, args) -> dict:
    info = result.save(
        out,
        figures=not getattr(args, "no_figures", False),
        animation=not args.no_animation,
        formats=("png", "pdf") if getattr(args, "pdf", False) else ("png",),
    )
    if getattr(args, "live", False):
        _play_live(result, args)
    return info


def _play_live(result, args) -> None:
    """Replay the run in a live Meshcat viewer (a local server on 127.0.0.1)."""
    import meshcat

    from .io.recording import show_live

    viewer = meshcat.Visualizer()
    print(f"live viewer: {viewer.url()}", flush=True)
    if sys.stdin.isatty():
        input("open it in a browser, then press Enter to play ")
    else:
        time.sleep(3.0)  # give a browser a moment to connect
    show_live(result, viewer=viewer, realtime=True)


def _print_summary(args, result, paper_key=None) -> None:
    m = result.metrics
    paper = PAPER_FIGURES.get(paper_key or result.controller)
    if paper_key is None and result.name != "paper":
        paper = None  # the paper's figures belong to its preset, not to any scenario
    say(args, result.summary(warnings=False))  # the warnings go to stderr
    say(
        args,
        f"  peak force error {m['force_error_peak_pct']:.3g} %"
        + (f" (paper: {paper})" if paper else "")
        + f"; saturated samples {m['saturated_samples']}",
    )
    idt = m.get("identification")
    if idt:  # online contact identification (issue 11)
        when = idt.get("time_trusted")
        say(
            args,
            f"  identified ({idt['model']}, {idt.get('basis', '-')} basis, {idt.get('law')} law): "
            f"stiffness {idt['stiffness']:.4g} N/m, surface offset "
            f"{idt['surface_offset'] * 1e3:.3g} mm, exponent {idt['exponent']:.3g}, damping "
            f"{idt['damping']:.3g} N s/m; "
            + (f"trusted from {when:.2f} s" if when is not None else "never trusted (belief used)"),
        )


def cmd_check(args) -> int:
    from .scenario import load_scenario

    sc = load_scenario(args.scenario)
    report = sc.check_built(sc.build())
    print(report.format(), flush=True)
    for w in report.warnings:
        print(f"warning: {w}", file=sys.stderr, flush=True)
    return 0


def cmd_paper(args) -> int:
    from .scenario import paper_scenario

    out = out_dir(args.out)
    dotted = {}
    if args.control_rate is not None:
        dotted["simulation.control_rate"] = args.control_rate
    if args.no_rho:
        dotted["controller.rho"] = False
    if args.estimator:
        dotted["estimator.type"] = args.estimator
    dotted.update(_engine_override(args))
    sc = paper_scenario(args.controller, args.force_frequency, **dotted)
    warn = _Warnings()
    result = sc.run(progress=_progress(args), on_warning=warn, on_note=_note)
    warn.rest(result.metrics)
    info = _save_result(result, out, args)
    _print_summary(args, result)
    _report_files(args, out, info)
    return 0


def _report_files(args, out: Path, info: dict) -> None:
    figs = "" if getattr(args, "no_figures", False) else ", figures"
    say(args, f"wrote {out}/metrics.json, log.npz{figs}" + (
        f", animation.html ({info['animation_bytes'] / 1e6:.2f} MB)"
        if info.get("animation_bytes") else ""))  # fmt: skip


def cmd_run(args) -> int:
    from .scenario import Scenario

    out = out_dir(args.out)
    sc = Scenario.from_toml(args.scenario)
    if args.engine:
        sc = sc.replace(**_engine_override(args))
    if sc.hardware:  # on a robot (ttcaf_pin.hardware)
        return _run_hardware(sc, out, args)
    warn = _Warnings()
    result = sc.run(progress=_progress(args), on_warning=warn, on_note=_note)
    warn.rest(result.metrics)
    info = _save_result(result, out, args)
    _print_summary(args, result)
    _report_files(args, out, info)
    return 0


def _run_hardware(sc, out: Path, args) -> int:
    from .hardware import run_on_hardware

    figures = not getattr(args, "no_figures", False)
    result = run_on_hardware(
        sc, out, figures=figures, animation=not args.no_animation, say=lambda m: say(args, m)
    )
    _print_summary(args, result)
    loop = result.metrics["loop"]
    say(args, f"  loop {loop['rate_hz']:.0f} Hz, {loop['missed']} missed samples, step p50 "
         f"{loop['step_us_p50']:.0f} us, p99 {loop['step_us_p99']:.0f} us")  # fmt: skip
    _report_files(args, out, {})
    return 0


def cmd_compare(args) -> int:
    from .scenario.compare import run_comparison

    out = out_dir(args.out)
    t0 = time.perf_counter()
    warn = _Warnings()
    spec = args.scenario or "paper"
    if args.engine:
        from .scenario import load_scenario

        spec = load_scenario(spec).replace(**_engine_override(args))
    report = run_comparison(
        spec,
        out,
        animation=not args.no_animation,
        progress=_progress(args),
        pdf=args.pdf,
        figures=not args.no_figures,
        on_warning=lambda row, msg: warn(msg),  # the scenario's: once, not once per row
        on_note=_note,
    )
    say(args, report["table"])
    if report.get("animation_bytes"):
        say(args, f"animation.html (ttcaf row): {report['animation_bytes'] / 1e6:.2f} MB")
    say(
        args,
        f"wrote {out}/compare.json, compare.md"
        + ("" if args.no_figures else ", compare.png")
        + f" ({time.perf_counter() - t0:.1f} s)",
    )
    failed = report.get("failed") or {}
    if failed:
        rows = "; ".join(f"{name}: {msg}" for name, msg in failed.items())
        print(
            f"warning: {len(failed)} of {len(report['results'])} rows failed ({rows})",
            file=sys.stderr,
            flush=True,
        )
    return 0


def _engine_override(args) -> dict:
    """``--engine`` as a dotted scenario key (empty when not given)."""
    return {"simulation.engine": args.engine} if args.engine else {}


def cmd_sweep(args) -> int:
    from .sweep import run_sweep_cli

    out_dir(args.out)
    return run_sweep_cli(args)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="ttcaf-pin", description=__doc__.split("\n")[0])
    from . import __version__

    p.add_argument("--version", action="version", version=f"ttcaf-pin {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    sub.required = True

    s = sub.add_parser("robots", help="list the robots that can be loaded by name")
    s.set_defaults(func=cmd_robots)

    s = sub.add_parser("frames", help="list the joints and frames of a robot or URDF")
    s.add_argument("robot", help="robot name or URDF path")
    s.add_argument("--package-dir", action="append", help="parent folder of package:// URIs")
    s.set_defaults(func=cmd_frames)

    def outputs(s, default):
        s.add_argument("--out", default=default, help=f"output folder (default {default})")
        s.add_argument("--no-animation", action="store_true", help="skip animation.html")
        s.add_argument("--no-figures", action="store_true", help="skip the PNG/PDF figures")
        s.add_argument("--pdf", action="store_true", help="also write PDF figures")
        s.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
        s.add_argument(
            "--progress", action="store_true", help="progress bars on stderr even off a terminal"
        )
        s.add_argument("--live", action="store_true", help="also replay in a live Meshcat viewer")
        s.add_argument("--engine", default=None,
                       help="plant engine: pinocchio | mujoco | module:Class "
                            "(default: scenario)")  # fmt: skip

    s = sub.add_parser("paper", help="reproduce the paper's simulation on the bundled arm")
    s.add_argument("--controller", default="ttcaf", help="ttcaf | no-force | sensor | spr | ...")
    s.add_argument("--estimator", default=None, help="override the controller's estimator")
    s.add_argument("--force-frequency", type=float, default=1.0, help="Hz (paper: 1; 0.5)")
    s.add_argument("--control-rate", type=float, default=None, help="Hz (default 1000)")
    s.add_argument("--no-rho", action="store_true", help="switch the rho r term off")
    outputs(s, "ttcaf-out/paper")
    s.set_defaults(func=cmd_paper)

    s = sub.add_parser("run", help="run one scenario file")
    s.add_argument("scenario", help="scenario .toml")
    outputs(s, "ttcaf-out/run")
    s.set_defaults(func=cmd_run)

    s = sub.add_parser(
        "check",
        help="check a scenario without simulating it: start pose, reach and joint-limit "
        "margins, tuned gains, plant step, stability of the sampled loop",
    )
    s.add_argument("scenario", help="scenario .toml (or 'paper')")
    s.set_defaults(func=cmd_check)

    s = sub.add_parser("compare", help="every controller on one scenario (paper by default)")
    s.add_argument("scenario", nargs="?", default=None, help="scenario .toml (default: paper)")
    outputs(s, "ttcaf-out/compare")
    s.set_defaults(func=cmd_compare)

    s = sub.add_parser("sweep", help="parameter sweep over scenario variants")
    s.add_argument("sweep", help="sweep .toml")
    s.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    s.add_argument("--scheduler", default=None, help="dask scheduler address, or 'local'")
    s.add_argument("--out", default="ttcaf-out/sweep", help="output folder")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.add_argument(
        "--progress", action="store_true", help="progress bars on stderr even off a terminal"
    )
    s.add_argument(
        "--max-variants",
        type=int,
        default=None,
        help="refuse a sweep with more variants (default 10000)",
    )
    s.set_defaults(func=cmd_sweep)

    from .realdata.commands import add_commands

    add_commands(sub)  # calibrate, estimate (recorded robot logs)
    return p


def guarded(fn, *args) -> int:
    """Call ``fn(*args)`` and turn what it raises into the CLI contract.

    Returns ``fn``'s exit code (0 if it returns None); a library error prints
    one ``error: ...`` line on stderr and gives 2 (3 for a diverged
    simulation), never a traceback (``TTCAF_DEBUG=1`` shows it). Scripts such
    as ``examples/*.py`` use it to behave like ``ttcaf-pin``.
    """
    debug = bool(os.environ.get("TTCAF_DEBUG"))
    try:
        return int(fn(*args) or 0)
    except SimulationDiverged as exc:
        if debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 3
    except (TTCAFError, _UsageError) as exc:
        if debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return int(getattr(exc, "exit_code", 2))  # 4: a robot stopped early
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `ttcaf-pin robots | head`
        return 0
    except SystemExit as exc:  # --help / --version
        return int(exc.code or 0)
    except Exception as exc:  # a bug: still one line, but say so
        if debug:
            raise
        print(f"error: internal error ({type(exc).__name__}: {exc}); rerun with TTCAF_DEBUG=1",
              file=sys.stderr)  # fmt: skip
        return 1


def _dispatch(argv) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, "control_rate", None) is not None and not args.control_rate > 0:
        raise _UsageError(f"--control-rate must be > 0 Hz, got {args.control_rate}")
    engine = getattr(args, "engine", None)
    if engine is not None:  # the option's error, not the scenario file's key
        from .sim.config import ENGINES

        if engine not in ENGINES and ":" not in engine:  # an import path: resolved with the file
            raise _UsageError(f"--engine {engine!r} is not an engine; valid: {', '.join(ENGINES)}")
    return args.func(args)


def main(argv=None) -> int:
    import warnings

    from .exceptions import RunWarning

    with warnings.catch_warnings():  # the commands print a run's warnings themselves
        warnings.simplefilter("ignore", RunWarning)
        return guarded(_dispatch, argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
