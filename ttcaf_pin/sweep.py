"""Parameter sweeps: many scenario variants, run as independent tasks.

A sweep file names a base scenario and the values of some of its keys::

    base = "wall.toml"                       # scenario file (relative to this file) or "paper"
    mode = "product"                         # every combination; "zip": i-th value of each axis
    [set]                                    # optional: fixed overrides for every variant
    duration = 5.0
    [axes]                                   # any scenario key, dotted
    "environment.stiffness" = [43.45, 86.9, 173.8]
    "controller.type" = ["ttcaf", "ttca", "spr"]
    "simulation.seed" = { range = [0, 20] }  # or { linspace = [start, stop, num] }

Every variant is validated as a scenario before anything runs. The tasks go
through one :class:`concurrent.futures.Executor`-shaped interface: a local
process pool (default), a Dask cluster (``executor="dask"``, optional
dependency ``ttcaf-pin[dask]``), the calling process (``"serial"``), or any
executor you pass. A failing variant is recorded with its error and never
stops the sweep. With ``out``, each finished variant is stored in
``out/variants/<hash>.json`` (hash of its canonical scenario dict), so a rerun
skips what is done; ``sweep.csv``, ``sweep.md`` and ``sweep.png`` are written
at the end.

Rules:

* When a variant's ``controller.type`` differs from the base's and no
  ``estimator.*`` key is swept or set, the variant uses that controller's
  default estimator (as ``ttcaf-pin compare`` does).
* When a variant has measurement noise (``simulation.q_noise`` or
  ``v_noise`` > 0) and ``simulation.seed`` is neither an axis, nor set, nor in
  the base file, its seed is a stable hash of the variant: reproducible, and
  independent between variants.
* A ``robot.urdf`` / ``robot.package_dirs`` path relative to the base
  scenario file is made absolute (workers need the same file system).
"""

from __future__ import annotations

import concurrent.futures as cf
import copy
import csv
import difflib
import hashlib
import io
import itertools
import json
import math
import os
import socket
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .exceptions import ConfigurationError, ResourceLimit, ScenarioError

__all__ = [
    "SweepSpec",
    "Variant",
    "SweepTable",
    "SerialExecutor",
    "run_sweep",
    "run_variant",
    "variant_hash",
    "sweep_figure",
    "run_sweep_cli",
]

SWEEP_KEYS = ("base", "mode", "set", "axes")
MODES = ("product", "zip")
#: The metric drawn in ``sweep.png`` and listed first in ``sweep.md``.
PLOT_METRIC = "force_error_peak_pct"
#: Default bound on the number of variants of one sweep (``--max-variants``).
MAX_VARIANTS = 10000
#: Metrics that depend on the machine, not on the scenario.
TIMING_METRICS = ("wall_time_s", "real_time_factor")
_MD_METRICS = (
    "force_error_peak_pct",
    "force_error_rms_pct",
    "force_estimate_rms_error",
    "position_error_peak",
    "wall_time_s",
)
_LABELS = {
    "force_error_peak_pct": "peak force error (% of peak desired force)",
    "force_error_rms_pct": "RMS force error (%)",
}
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


# ------------------------------------------------------------------ hashing
def canonical_json(d: dict) -> str:
    """The canonical text of a scenario dict (sorted keys, no spaces)."""
    return json.dumps(d, sort_keys=True, separators=(",", ":"), allow_nan=False)


def variant_hash(scenario: dict) -> str:
    """Stable 16-hex-digit key of a scenario dict (same on every machine)."""
    return hashlib.sha256(canonical_json(scenario).encode()).hexdigest()[:16]


# ------------------------------------------------------------------ the task
def _limit_threads() -> None:
    """One BLAS/OpenMP thread per worker (tasks are the parallelism)."""
    for k in _THREAD_VARS:
        os.environ.setdefault(k, "1")
    try:  # effective even after numpy is loaded, when threadpoolctl is there
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except Exception:  # noqa: BLE001 - optional
        pass


def run_variant(scenario: dict, plugins: bytes | None = None) -> dict:
    """Run one variant (a scenario dict, TOML layout) and return a JSON-able record.

    Top level and picklable: this is what the workers execute. ``plugins``
    (from :func:`~ttcaf_pin.scenario.plugins_for`) registers the user classes
    first. It never raises for a failing simulation:
    ``{"status": "error", "error": "..."}``.
    """
    from .scenario import Scenario, install_plugins_in_worker

    t0, c0 = time.perf_counter(), time.process_time()
    rec = {"status": "ok", "metrics": None, "error": None}
    try:
        install_plugins_in_worker(plugins)
        rec["metrics"] = Scenario.from_dict(scenario).run().to_dict()
    except Exception as exc:  # noqa: BLE001 - any failure is a result of the sweep
        rec.update(status="error", error=f"{type(exc).__name__}: {exc}")
    rec["elapsed_s"] = time.perf_counter() - t0
    rec["cpu_s"] = time.process_time() - c0
    rec["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return rec


# ------------------------------------------------------------------ the spec
@dataclass
class Variant:
    """One point of the sweep: its axis values and its full scenario dict."""

    axes: dict
    scenario: dict
    key: str
    seed: int | None = None  # set when derived from the variant


def _raw(exc: ScenarioError) -> str:
    """The message of a ScenarioError without its ``key ... in FILE:`` prefix."""
    msg = str(exc)
    where = []
    if exc.key:
        where.append(f"key {exc.key!r}")
    if exc.file:
        where.append(f"in {exc.file}")
    prefix = " ".join(where) + ": " if where else ""
    return msg[len(prefix) :] if prefix and msg.startswith(prefix) else msg


def _flatten(table: dict, prefix: str, is_leaf) -> dict:
    """``{"a": {"b": 1}}`` -> ``{"a.b": 1}`` (unquoted dotted TOML keys make tables)."""
    out = {}
    for k, v in table.items():
        full = f"{prefix}{k}"
        if isinstance(v, dict) and not is_leaf(v):
            out.update(_flatten(v, full + ".", is_leaf))
        else:
            out[full] = v
    return out


def _is_generator(v: dict) -> bool:
    return bool(v) and set(v) <= {"range", "linspace"}


def _axis_values(key: str, spec, file) -> list:
    def fail(msg):
        raise ScenarioError(msg, key=f"axes.{key}", file=file)

    shape = (
        "expected a list of values, { range = [start, stop(, step)] } "
        "or { linspace = [start, stop, num]}"
    )
    if isinstance(spec, list):
        if not spec:
            fail("an axis needs at least one value")
        return list(spec)
    if not (isinstance(spec, dict) and len(spec) == 1 and _is_generator(spec)):
        fail(f"{shape}, got {spec!r}")
    (kind, args), = spec.items()  # fmt: skip
    if not isinstance(args, list) or not all(
        isinstance(a, int | float) and not isinstance(a, bool) for a in args
    ):
        fail(f"{kind} takes a list of numbers, got {args!r}")
    if kind == "range":
        if not (2 <= len(args) <= 3) or not all(isinstance(a, int) for a in args):
            fail(f"range takes 2 or 3 integers [start, stop(, step)], got {args!r}")
        if len(args) == 3 and args[2] == 0:
            fail("range step must not be 0")
        vals = list(range(*args))
    else:
        if len(args) != 3 or not isinstance(args[2], int) or args[2] < 1:
            fail(f"linspace takes [start, stop, num] with an integer num >= 1, got {args!r}")
        a, b, n = float(args[0]), float(args[1]), args[2]
        if not (math.isfinite(a) and math.isfinite(b)):
            fail(f"linspace bounds must be finite, got {args!r}")
        vals = [a] if n == 1 else [a + (b - a) * i / (n - 1) for i in range(n)]
    if not vals:
        fail(f"{kind} {args!r} gives no values")
    return vals


@dataclass
class SweepSpec:
    """A validated sweep file (see the module docstring)."""

    base: str = "paper"
    axes: dict = field(default_factory=dict)
    mode: str = "product"
    set: dict = field(default_factory=dict)
    file: str | None = None

    @classmethod
    def from_toml(cls, path) -> SweepSpec:
        from .scenario import read_toml

        return cls.from_dict(read_toml(path, "sweep"), file=str(path))

    @classmethod
    def from_dict(cls, data: dict, file: str | None = None) -> SweepSpec:
        if not isinstance(data, dict):
            raise ScenarioError(f"expected a table, got {data!r}", file=file)
        for k in data:
            if k not in SWEEP_KEYS:
                close = difflib.get_close_matches(k, SWEEP_KEYS, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ScenarioError(
                    f"unknown sweep key{hint}; valid keys: {', '.join(SWEEP_KEYS)}",
                    key=k,
                    file=file,
                )
        if "base" not in data:
            raise ScenarioError('missing required key (a scenario file or "paper")', "base", file)
        base = data["base"]
        if not isinstance(base, str) or not base:
            raise ScenarioError(f"expected a file name or 'paper', got {base!r}", "base", file)
        mode = data.get("mode", "product")
        if mode not in MODES:
            raise ScenarioError(f"expected one of {', '.join(MODES)}, got {mode!r}", "mode", file)
        raw_axes = data.get("axes")
        if not isinstance(raw_axes, dict) or not raw_axes:
            raise ScenarioError("a sweep needs an [axes] table with at least one key", "axes", file)
        axes = {
            k: _axis_values(k, v, file)
            for k, v in _flatten(raw_axes, "", _is_generator).items()
        }  # fmt: skip
        fixed = data.get("set", {})
        if not isinstance(fixed, dict):
            raise ScenarioError(f"expected a table [set], got {fixed!r}", "set", file)
        fixed = _flatten(fixed, "", lambda v: False)
        both = sorted(set(fixed) & set(axes))
        if both:
            raise ScenarioError("both an axis and in [set]", key=both[0], file=file)
        if mode == "zip":
            lens = {k: len(v) for k, v in axes.items()}
            if len(set(lens.values())) > 1:
                raise ScenarioError(
                    "mode 'zip' needs axes of equal length, got "
                    + ", ".join(f"{k}: {n}" for k, n in lens.items()),
                    key="axes",
                    file=file,
                )
        return cls(base=base, axes=axes, mode=mode, set=fixed, file=file)

    # ------------------------------------------------------------ variants
    def _base_scenario(self):
        from .scenario import Scenario, paper_scenario

        if self.base == "paper":
            return paper_scenario(), False
        p = Path(self.base)
        if not p.is_absolute():
            p = (Path(self.file).parent if self.file else Path.cwd()) / p
        sc = Scenario.from_toml(p)
        return sc, "seed" in sc.simulation

    def _fail(self, exc: ScenarioError, what: str) -> ScenarioError:
        return ScenarioError(f"{_raw(exc)} ({what})", key=exc.key, file=self.file)

    def _culprit(self, key: str | None, point: dict) -> str:
        """Which axis (or [set] entry) an error in a variant comes from."""

        def related(k):
            return key is not None and (k == key or k.startswith(key + ".")
                                        or key.startswith(k + "."))  # fmt: skip

        for k, v in point.items():
            if related(k):
                return f"axis {k!r} = {v!r}"
        for k, v in self.set.items():
            if related(k):
                return f"[set] {k!r} = {v!r}"
        return "variant " + ", ".join(f"{k} = {v!r}" for k, v in point.items())

    def count(self) -> int:
        """Number of variants, without building them."""
        lens = [len(v) for v in self.axes.values()]
        if not lens:
            return 1
        return min(lens) if self.mode == "zip" else math.prod(lens)

    def points(self) -> list[dict]:
        """The axis values of every variant, in order (first axis slowest)."""
        keys = list(self.axes)
        if self.mode == "zip":
            combos = zip(*self.axes.values())
        else:
            combos = itertools.product(*self.axes.values())
        return [dict(zip(keys, c)) for c in combos]

    def variants(self) -> list[Variant]:
        """Every variant, validated as a scenario (nothing runs).

        Raises:
            ScenarioError: naming the key and the sweep file (or the base
                scenario file, for an error in the base itself).
        """
        from .scenario import Scenario, set_dotted

        base_sc, base_seed = self._base_scenario()
        base = base_sc.to_dict()
        r = base["robot"]
        if "urdf" in r:
            r["urdf"] = base_sc.resolve_path(r["urdf"])
        if "package_dirs" in r:
            r["package_dirs"] = [base_sc.resolve_path(p) for p in r["package_dirs"]]
        base_ctrl = base.get("controller", {}).get("type", "ttcaf")
        swept = set(self.axes) | set(self.set)
        est_given = any(k == "estimator" or k.startswith("estimator.") for k in swept)
        seed_given = base_seed or "simulation.seed" in swept
        out = []
        for point in self.points():
            d = copy.deepcopy(base)
            try:
                for k, v in {**self.set, **point}.items():
                    set_dotted(d, k, copy.deepcopy(v))
            except ScenarioError as exc:
                raise self._fail(exc, "not a scenario key") from None
            ctrl = d.get("controller")
            ctrl = ctrl.get("type", "ttcaf") if isinstance(ctrl, dict) else base_ctrl
            if ctrl != base_ctrl and not est_given:
                d["estimator"] = {}
            try:
                sc = Scenario.from_dict(d, file=None)
            except ScenarioError as exc:
                raise self._fail(exc, self._culprit(exc.key, point)) from None
            d = sc.to_dict()
            seed = None
            sim = d.get("simulation", {})
            if not seed_given and (sim.get("q_noise", 0) > 0 or sim.get("v_noise", 0) > 0):
                seed = int(variant_hash(d)[:8], 16)
                d.setdefault("simulation", {})["seed"] = seed
            out.append(Variant(axes=point, scenario=d, key=variant_hash(d), seed=seed))
        return out


def load_sweep(spec_or_path) -> SweepSpec:
    """A :class:`SweepSpec`, a dict with the sweep-file layout, or a path."""
    if isinstance(spec_or_path, SweepSpec):
        return spec_or_path
    if isinstance(spec_or_path, dict):
        return SweepSpec.from_dict(spec_or_path)
    return SweepSpec.from_toml(spec_or_path)


# ------------------------------------------------------------------ executors
class SerialExecutor(cf.Executor):
    """Runs each task in the calling process, at ``submit`` (no parallelism)."""

    def submit(self, fn, /, *args, **kwargs):
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - delivered through the future
            fut.set_exception(exc)
        return fut


def _process_pool(workers: int) -> cf.Executor:
    import multiprocessing as mp

    # forkserver: no fork of a process that may hold threads (tqdm, dask, ...)
    method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    return cf.ProcessPoolExecutor(
        max_workers=workers, mp_context=mp.get_context(method), initializer=_limit_threads
    )


def _terminate_pool(ex: cf.ProcessPoolExecutor) -> None:
    if hasattr(ex, "terminate_workers"):  # Python >= 3.14
        ex.terminate_workers()
        return
    procs = list((getattr(ex, "_processes", None) or {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        try:
            proc.terminate()
        except Exception:  # noqa: BLE001 - already gone
            pass


def _dask_executor(scheduler: str | None, workers: int | None):
    """``(executor, close, label)`` on a Dask scheduler, or a new LocalCluster."""
    try:
        import logging

        from distributed import Client, LocalCluster
    except ImportError:
        raise ConfigurationError(
            "the dask scheduler needs the optional dependency dask[distributed]: "
            "pip install 'ttcaf-pin[dask]'"
        ) from None
    if scheduler in (None, "local"):
        cluster = LocalCluster(
            n_workers=workers or 2,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
        label = f"dask LocalCluster ({workers or 2} workers)"

        def close():
            client.close()
            cluster.close()
    else:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise ConfigurationError(
                f"cannot connect to the dask scheduler at {scheduler!r}: {exc}"
            ) from None
        label = f"dask {scheduler}"
        close = client.close
    return client.get_executor(pure=False), close, label


def _make_executor(executor, workers, scheduler):
    """``(executor, close or None, label, max_pending)``."""
    if workers is not None and (isinstance(workers, bool) or int(workers) < 1):
        raise ConfigurationError(f"workers must be >= 1, got {workers!r}")
    if executor is None:
        executor = "dask" if scheduler else "process"
    if isinstance(executor, str):
        if executor == "serial":
            return SerialExecutor(), None, "serial", 1
        if executor == "process":
            n = workers or os.cpu_count() or 1
            ex = _process_pool(n)
            return ex, lambda: ex.shutdown(wait=True), f"process pool ({n} workers)", None
        if executor == "dask":
            ex, close, label = _dask_executor(scheduler, workers)
            return ex, close, label, None
        raise ConfigurationError(
            f"unknown executor {executor!r}; valid: serial, process, dask, or an Executor"
        )
    if hasattr(executor, "get_executor") and not isinstance(executor, cf.Executor):
        return executor.get_executor(pure=False), None, "dask client", None  # a dask Client
    if not hasattr(executor, "submit"):
        raise ConfigurationError(f"not an executor: {executor!r}")
    return executor, None, type(executor).__name__, None


# ------------------------------------------------------------------ files
def _write_atomic(path: Path, data: str | bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, "xb") as fh:  # (mode from the umask, unlike mkstemp's 0600)
            fh.write(data.encode() if isinstance(data, str) else data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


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


class SweepTable(list):
    """The sweep's rows (list of dicts, one per variant) with ``columns`` and ``stats``.

    ``stats``: ``variants``, ``unique``, ``cached`` (read from ``out``),
    ``ran`` (simulated now), ``ok``, ``failed``, ``wall_time_s``,
    ``task_elapsed_s`` / ``task_cpu_s`` (sums over the tasks run now, as
    measured inside the workers), ``executor``.
    """

    def __init__(self, rows, columns, stats, spec):
        super().__init__(rows)
        self.columns = list(columns)
        self.stats = dict(stats)
        self.spec = spec

    def to_frame(self):
        import pandas as pd

        df = pd.DataFrame(list(self), columns=self.columns)
        df.attrs["stats"] = dict(self.stats)
        return df

    def to_csv(self) -> str:
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=self.columns, lineterminator="\n")
        w.writeheader()
        for row in self:
            w.writerow({k: "" if row.get(k) is None else row.get(k) for k in self.columns})
        return buf.getvalue()

    def to_markdown(self) -> str:
        return _markdown(self)


def _scalar(v) -> bool:
    return v is None or isinstance(v, str | int | float | bool)


def _build_table(spec, variants, records, stats) -> SweepTable:
    axis_cols = list(spec.axes)
    seed_col = ["simulation.seed"] if any(v.seed is not None for v in variants) else []
    metric_cols: list[str] = []
    for v in variants:
        m = (records.get(v.key) or {}).get("metrics") or {}
        for k, val in m.items():
            if _scalar(val) and k not in metric_cols and k not in axis_cols + seed_col:
                metric_cols.append(k)
    columns = axis_cols + seed_col + metric_cols + ["error", "variant"]
    rows = []
    for v in variants:
        rec = records.get(v.key) or {"error": "not run"}
        m = rec.get("metrics") or {}
        row = dict(v.axes)
        if seed_col:
            row["simulation.seed"] = v.seed
        row.update({k: m.get(k) for k in metric_cols})
        row["error"] = rec.get("error") or None
        row["variant"] = v.key
        rows.append(row)
    return SweepTable(rows, columns, stats, spec)


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _markdown(table: SweepTable) -> str:
    spec, st = table.spec, table.stats
    axis_cols = list(spec.axes)
    metrics = [m for m in _MD_METRICS if m in table.columns]
    cols = axis_cols + metrics + ["error"]
    src = spec.file or "(dict)"
    lines = [
        f"# Sweep {Path(src).name}",
        "",
        f"Base scenario `{spec.base}`, mode `{spec.mode}`: {st['variants']} variants "
        f"({st['ok']} ok, {st['failed']} failed; {st['ran']} run now, {st['cached']} "
        f"from earlier runs); executor: {st['executor']}; {st['wall_time_s']:.1f} s wall.",
        "",
        "| " + " | ".join(cols) + " |",
        "|" + "|".join("---" for _ in cols) + "|",
    ]
    for row in table:
        cells = []
        for c in cols:
            s = _fmt(row.get(c))
            if c == "error" and len(s) > 100:
                s = s[:97] + "..."
            cells.append(s.replace("|", "\\|").replace("\n", " "))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _numeric(vals) -> bool:
    return all(isinstance(x, int | float) and not isinstance(x, bool) for x in vals)


def sweep_figure(table: SweepTable, metric: str = PLOT_METRIC):
    """``metric`` against the first axis, one line per value of the second axis
    (mean over any further axes, with their min-max band). A matplotlib Figure."""
    from matplotlib.figure import Figure

    spec = table.spec
    keys = list(spec.axes)
    xkey = keys[0]
    gkey = keys[1] if len(keys) > 1 and spec.mode == "product" else None
    xs = list(dict.fromkeys(_hashable(x) for x in spec.axes[xkey]))
    groups = list(dict.fromkeys(_hashable(x) for x in spec.axes[gkey])) if gkey else [None]
    numeric = _numeric(xs)
    pos = xs if numeric else list(range(len(xs)))
    rest = [k for k in keys if k not in (xkey, gkey)]
    fig = Figure(figsize=(6.4, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for g in groups:
        mean, lo, hi = [], [], []
        for x in xs:
            vals = [
                r[metric]
                for r in table
                if _hashable(r[xkey]) == x
                and (gkey is None or _hashable(r[gkey]) == g)
                and isinstance(r.get(metric), int | float)
                and math.isfinite(r[metric])
            ]
            mean.append(sum(vals) / len(vals) if vals else math.nan)
            lo.append(min(vals) if vals else math.nan)
            hi.append(max(vals) if vals else math.nan)
        label = f"{gkey} = {g}" if gkey else None
        (line,) = ax.plot(pos, mean, marker="o", label=label)
        if rest and any(a != b for a, b in zip(lo, hi)):
            ax.fill_between(pos, lo, hi, color=line.get_color(), alpha=0.2, lw=0)
    if numeric and all(x > 0 for x in xs) and max(xs) / min(xs) >= 20:
        ax.set_xscale("log")
    if not numeric:
        ax.set_xticks(pos, [str(x) for x in xs])
    ax.set_xlabel(xkey)
    ax.set_ylabel(_LABELS.get(metric, metric))
    title = f"{metric} vs {xkey}"
    if rest:
        title += f"\n(mean and min-max over {', '.join(rest)})"
    ax.set_title(title, fontsize=10)
    if gkey:
        ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    return fig


def _hashable(x):
    return json.dumps(x, sort_keys=True) if isinstance(x, list | dict) else x


def _write_outputs(out: Path, table: SweepTable) -> None:
    _write_atomic(out / "sweep.csv", table.to_csv())
    _write_atomic(out / "sweep.md", table.to_markdown())
    buf = io.BytesIO()
    sweep_figure(table).savefig(buf, format="png", dpi=120)
    _write_atomic(out / "sweep.png", buf.getvalue())


# ------------------------------------------------------------------ running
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
        ConfigurationError: Bad executor / workers, dask missing or unreachable.
    """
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
        from .scenario import plugins_for

        plugins = plugins_for(v.scenario for v in todo)  # refuses before anything runs
        ex, close, label, max_pending = _make_executor(executor, workers, scheduler)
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
                        from . import __version__

                        rec["ttcaf_pin"] = __version__
                        _write_atomic(vdir / f"{v.key}.json", json.dumps(rec, indent=1))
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
                    _terminate_pool(ex)  # ours: interrupted, do not finish running tasks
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
    table = _build_table(spec, variants, records, stats)
    if out is not None:
        _write_outputs(out, table)
    return table.to_frame() if as_frame else table


def _preflight(variants: list, workers: int) -> str | None:
    """Memory of the largest variant (raises :class:`ResourceLimit`) and a rough
    time estimate of the sweep (returned when over a minute), on the base robot."""
    from . import preflight
    from .robot import load_robot
    from .scenario import Scenario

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
