"""Running a sweep: every variant as an independent task, with a result cache in ``out``."""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import socket
import sys
import time
import warnings
from pathlib import Path
from typing import Any

from ..exceptions import ConfigurationError, RunWarning
from ..io.outputs import write_atomic
from .executors import make_executor, terminate_pool
from .mainguard import GUARD_ADVICE, in_worker_bootstrap, unguarded_script
from .report import SweepTable, build_table, write_outputs
from .spec import SweepSpec, Variant, load_sweep

__all__ = ["run_sweep", "run_variant"]


def run_variant(scenario: dict, plugins: bytes | None = None) -> dict:
    """Run one variant (a scenario dict, TOML layout) and return a JSON-able record.

    Top level and picklable: this is what the workers execute. ``plugins``
    (from :func:`~ttcaf_pin.scenario.plugins_for`) registers the user classes
    first. It never raises for a failing simulation:
    ``{"status": "error", "error": "..."}``.
    """
    from ..scenario import Scenario, install_plugins_in_worker

    t0, c0 = time.perf_counter(), time.process_time()
    rec = {"status": "ok", "metrics": None, "error": None}
    try:
        install_plugins_in_worker(plugins)
        with warnings.catch_warnings():  # they are in the record's metrics
            warnings.simplefilter("ignore", RunWarning)
            rec["metrics"] = Scenario.from_dict(scenario).run().to_dict()
    except Exception as exc:  # noqa: BLE001 - any failure is a result of the sweep
        rec.update(status="error", error=f"{type(exc).__name__}: {exc}")
    rec["elapsed_s"] = time.perf_counter() - t0
    rec["cpu_s"] = time.process_time() - c0
    rec["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return rec


def _refuse_unguarded_start(executor, scheduler) -> None:
    """A sweep on new worker processes, started from a script's top level without the
    ``__main__`` guard (or from a worker re-running that script): refused, with the fix."""
    spawns = executor in (None, "process") or (executor == "dask" and scheduler in (None, "local"))
    if not spawns:
        return
    if in_worker_bootstrap():
        raise ConfigurationError(
            "sweep: started again by a worker process while it imported the main script; "
            + GUARD_ADVICE
        )
    script = unguarded_script()
    if script is not None:
        raise ConfigurationError(
            f"sweep: started at the top level of {script} without "
            '`if __name__ == "__main__":`; every worker process would run the script again '
            "and die (BrokenProcessPool); " + GUARD_ADVICE
        )


def _load_done(path: Path, v: Variant) -> dict | None:
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(rec, dict) or rec.get("scenario") != v.scenario:
        return None  # stale or corrupt: run again
    if rec.get("status") not in ("ok", "error"):
        return None
    return rec


def _progress_bar(total: int, initial: int, enabled):
    if not enabled or (enabled != "always" and not sys.stderr.isatty()):
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return None
    return tqdm(total=total, initial=initial, unit="variant", desc="sweep", leave=False)


def run_sweep(
    spec_or_path: str | os.PathLike | dict | SweepSpec,
    executor: str | cf.Executor | Any | None = None,
    workers: int | None = None,
    out: str | os.PathLike | None = None,
    *,
    scheduler: str | None = None,
    progress: bool = False,
    as_frame: bool = False,
) -> SweepTable | Any:
    """Run every variant of a sweep; returns the table (one row per variant).

    Args:
        spec_or_path: A sweep file, a dict with its layout, or a :class:`SweepSpec`.
        executor: ``"process"`` (default: a local process pool), ``"dask"``
            (``scheduler`` address, or a new LocalCluster when it is None or
            ``"local"``), ``"serial"`` (this process), a ``concurrent.futures``
            Executor, or a ``distributed.Client``.
        workers: Pool size (default: all cores) / LocalCluster workers (default 2).
        out: Folder for ``variants/<hash>.json`` (resume), ``sweep.csv``,
            ``sweep.md``, ``sweep.png``. None: nothing is written or reused.
        progress: tqdm bar over tasks (on a terminal only).
        as_frame: Return a pandas DataFrame (``df.attrs["stats"]``).

    Returns:
        The table, one row per variant with the axis values, the scalar
            metrics and ``error`` (None when the variant ran); ``.stats``
            counts the variants run now, reused, failed.

    Raises:
        ScenarioError: The sweep file or a variant is invalid (before anything runs).
        ConfigurationError: Bad executor / workers, dask missing or unreachable; a
            process-pool (or Dask LocalCluster) sweep started from a script's top level
            without ``if __name__ == "__main__":`` (refused before any worker starts:
            each worker would import the script again).
    """
    _refuse_unguarded_start(executor, scheduler)
    t0 = time.perf_counter()
    spec = load_sweep(spec_or_path)
    variants = spec.variants()  # validates everything first
    unique = {v.key: v for v in variants}
    records: dict[str, dict] = {}
    vdir = None
    if out is not None:
        out = Path(out)
        if out.exists() and not out.is_dir():
            raise ConfigurationError(f"cannot use {out} as the output folder: it is a file")
        vdir = out / "variants"
        for key, v in unique.items():
            rec = _load_done(vdir / f"{key}.json", v)
            if rec is not None:
                records[key] = rec
        for name in ("sweep.csv", "sweep.md", "sweep.png"):  # no stale summary
            (out / name).unlink(missing_ok=True)
    cached = len(records)
    todo = [v for k, v in unique.items() if k not in records]
    ran = 0
    elapsed = cpu = 0.0
    label = "none (nothing to run)"
    if todo:
        from ..scenario import plugins_for

        plugins = plugins_for(v.scenario for v in todo)  # refuses before anything runs
        ex, close, label, max_pending = make_executor(executor, workers, scheduler)
        bar = _progress_bar(len(unique), cached, progress)
        pending: dict[cf.Future, Variant] = {}
        queue = iter(todo)
        window = max_pending or len(todo)

        def fill():
            while len(pending) < window:
                v = next(queue, None)
                if v is None:
                    return
                pending[ex.submit(run_variant, v.scenario, plugins)] = v

        ok = False
        try:
            fill()
            while pending:
                done, _ = cf.wait(list(pending), return_when=cf.FIRST_COMPLETED)
                for fut in done:
                    v = pending.pop(fut)
                    try:
                        rec = fut.result()
                        ran += 1
                        elapsed += rec.get("elapsed_s", 0.0)
                        cpu += rec.get("cpu_s", 0.0)
                        store = True
                    except Exception as exc:  # noqa: BLE001 - worker lost, not importable...
                        rec = {
                            "status": "error",
                            "metrics": None,
                            "error": f"{type(exc).__name__}: {exc}",
                        }
                        store = False  # an infrastructure failure: retry on the next run
                    rec = {"variant": v.key, "axes": v.axes, **rec, "scenario": v.scenario}
                    records[v.key] = rec
                    if vdir is not None and store:
                        from .. import __version__

                        rec["ttcaf_pin"] = __version__
                        write_atomic(vdir / f"{v.key}.json", json.dumps(rec, indent=1))
                    if bar is not None:
                        bar.update(1)
                fill()
            ok = True
        finally:
            if bar is not None:
                bar.close()
            if not ok:
                for fut in pending:
                    fut.cancel()
                if isinstance(ex, cf.ProcessPoolExecutor) and close is not None:
                    terminate_pool(ex)  # ours: interrupted, do not finish running tasks
                    close = None
            if close is not None:
                close()
    failed = sum(1 for v in unique.values() if records[v.key].get("status") != "ok")
    stats = {
        "variants": len(variants),
        "unique": len(unique),
        "cached": cached,
        "ran": ran,
        "ok": len(unique) - failed,
        "failed": failed,
        "wall_time_s": time.perf_counter() - t0,
        "task_elapsed_s": elapsed,
        "task_cpu_s": cpu,
        "executor": label,
    }
    table = build_table(spec, variants, records, stats)
    if out is not None:
        write_outputs(out, table)
    return table.to_frame() if as_frame else table
