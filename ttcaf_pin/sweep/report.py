"""The sweep's results: the table (CSV, markdown, DataFrame) and the figure."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

from ..io.outputs import write_atomic

__all__ = [
    "PLOT_METRIC",
    "TIMING_METRICS",
    "SweepTable",
    "build_table",
    "sweep_figure",
    "write_outputs",
]

#: The metric drawn in ``sweep.png`` and listed first in ``sweep.md``.
PLOT_METRIC = "force_error_peak_pct"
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


def build_table(spec, variants, records, stats) -> SweepTable:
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


def write_outputs(out: Path, table: SweepTable) -> None:
    write_atomic(out / "sweep.csv", table.to_csv())
    write_atomic(out / "sweep.md", table.to_markdown())
    buf = io.BytesIO()
    sweep_figure(table).savefig(buf, format="png", dpi=120)
    write_atomic(out / "sweep.png", buf.getvalue())
