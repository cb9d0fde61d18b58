"""``ttcaf-pin sweep``: the command line's checks and messages around :func:`run_sweep`."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from ..exceptions import ConfigurationError, ResourceLimit
from .run import run_sweep
from .spec import SweepSpec

__all__ = ["MAX_VARIANTS", "run_sweep_cli"]

#: Default bound on the number of variants of one sweep (``--max-variants``).
MAX_VARIANTS = 10000


def _preflight(variants: list, workers: int) -> str | None:
    """Memory of the largest variant (raises :class:`ResourceLimit`) and a rough
    time estimate of the sweep (returned when over a minute), on the base robot."""
    from ..robot import load_robot
    from ..scenario import Scenario, preflight

    def size(v):
        sim = v.scenario.get("simulation", {})
        return v.scenario["duration"] * sim.get("control_rate", 1000.0), sim.get("log_every", 1)

    big = max(variants, key=lambda v: size(v)[0])
    sc = Scenario.from_dict(big.scenario)
    r = sc.robot
    try:
        robot = load_robot(
            r.get("model") or r["urdf"],
            r.get("frame"),
            package_dirs=r.get("package_dirs"),
            locked_joints=r.get("locked_joints"),
        )
    except Exception:  # noqa: BLE001 - the variant itself will report it as its error
        return None
    rate = big.scenario.get("simulation", {}).get("control_rate", 1000.0)
    est = preflight.estimate_run(sc.duration, rate, robot.nq, robot.nv, size(big)[1])
    try:
        preflight.check_memory(est, robot.nq, robot.nv, size(big)[1])
    except ResourceLimit as exc:
        axes = ", ".join(f"{k} = {val!r}" for k, val in big.axes.items())
        raise ResourceLimit(f"variant {axes}: {exc}") from None
    samples = sum(int(size(v)[0]) + 1 for v in {v.key: v for v in variants}.values())
    t_plan, t_sim = preflight.estimate_seconds(robot, samples)
    total = t_plan + t_sim
    if total <= 60.0:
        return None
    return (
        f"{len(variants):,} variants, {samples:,} control samples in all: about "
        f"{total / 60:.2g} CPU-min, {total / 60 / max(workers, 1):.2g} min on {workers} "
        "workers (rough)"
    )


def run_sweep_cli(args) -> int:
    """``ttcaf-pin sweep SWEEP.toml [--workers N] [--scheduler ADDRESS] [--out DIR]``."""
    if args.workers is not None and args.workers < 1:
        raise ConfigurationError(f"--workers must be >= 1, got {args.workers}")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ConfigurationError(f"--out {out} exists and is not a folder")
    spec = SweepSpec.from_toml(args.sweep)
    limit = getattr(args, "max_variants", None) or MAX_VARIANTS
    n = spec.count()
    if n > limit:
        raise ResourceLimit(
            f"the sweep {args.sweep} has {n:,} variants, above the limit of {limit:,}: "
            f"shrink its axes, or raise the limit with --max-variants {n}"
        )
    variants = spec.variants()
    note = _preflight(variants, args.workers or os.cpu_count() or 1)
    if note:
        print(f"note: {note}", file=sys.stderr, flush=True)
    progress = "always" if getattr(args, "progress", False) else not args.quiet
    table = run_sweep(
        spec,
        "dask" if args.scheduler else "process",
        workers=args.workers,
        out=out,
        scheduler=args.scheduler,
        progress=progress,
    )
    if not args.quiet:
        print(table.to_markdown(), flush=True)
        print(f"wrote {out}/sweep.csv, sweep.md, sweep.png, variants/", flush=True)
    if table.stats["failed"]:
        print(
            f"warning: {table.stats['failed']} of {table.stats['unique']} variants failed "
            f"(see the error column of {out}/sweep.csv)",
            file=sys.stderr,
        )
    return 0
