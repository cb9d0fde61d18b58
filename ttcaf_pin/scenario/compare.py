"""The paper's comparison (its Fig. 8): every controller on one scenario.

Rows: ``ttcaf``, ``ttc``, ``ttca``, ``spr``, ``no-force``, ``sensor`` (the
paper's), ``ttcaf-fb`` (TTCAF with sensorless force feedback, beyond the
paper) and the identified rows ``ttcaf+id``, ``ttca+id`` (sensorless: momentum
observer and online contact identification, :mod:`ttcaf_pin.identification`,
with the scenario's ``[identification]`` table or ``model = "auto"``). Each
row runs the same scenario with only the controller changed; the estimator is
the scenario's for its own controller type and each controller's default
otherwise (sensor for SPR/TTC/TTCA, as in the paper); the paper's rows run
without identification whatever the scenario says.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..control.presets import default_estimator_of
from ..exceptions import SimulationDiverged, TTCAFError
from .core import Scenario
from .presets import load_scenario

__all__ = [
    "COMPARE_ROWS",
    "run_rows",
    "row_failure",
    "run_variants",
    "metrics_table",
    "format_table",
    "comparison_table",
    "run_comparison",
    "identified_row",
    "IDENTIFIED_SUFFIX",
]

COMPARE_ROWS = (
    "ttcaf",
    "ttc",
    "ttca",
    "spr",
    "no-force",
    "sensor",
    "ttcaf-fb",
    "ttcaf+id",
    "ttca+id",
)
#: Suffix of a row that runs its controller sensorless with online identification.
IDENTIFIED_SUFFIX = "+id"

PAPER_PEAK = {
    "ttcaf": "< 1.5",
    "ttc": "2.5",
    "ttca": "~2",
    "spr": "10",
    "sensor": "(errors < 1e-4)",
    "no-force": "(does not track)",
    "ttcaf-fb": "-",
    "ttcaf+id": "-",
    "ttca+id": "-",
}


TABLE_KEYS = (
    "force_error_peak_pct",
    "force_error_rms_pct",
    "force_estimate_rms_error",
    "position_error_peak",
)


def run_variants(scenario: Scenario, variants: dict, progress: bool = False) -> dict:
    """Run ``scenario`` once per ``{label: {dotted key: value}}``.

    Returns ``{label: Result}``; a diverged variant maps to its
    :class:`~ttcaf_pin.exceptions.SimulationDiverged` instead, so that one
    bad row does not lose the others.
    """
    results = {}
    for label, over in variants.items():
        try:
            results[label] = scenario.replace(**over).run(progress=progress)
        except SimulationDiverged as exc:
            results[label] = exc
    return results


def metrics_table(results: dict, keys=TABLE_KEYS) -> dict:
    """``{label: {metric: value}}`` (or ``{"error": message}``) of :func:`run_variants`."""
    return {
        label: {"error": str(r)} if isinstance(r, Exception) else {k: r.metrics[k] for k in keys}
        for label, r in results.items()
    }


def format_table(table: dict) -> str:
    """Fixed-width text of :func:`metrics_table` (peak %, RMS %, estimate error)."""
    lines = [f"{'row':36s} {'peak %':>8s} {'RMS %':>8s} {'f_hat RMS err (N)':>18s}"]
    for label, m in table.items():
        if "error" in m:
            lines.append(f"{label:36s} {m['error']}")
        else:
            lines.append(
                f"{label:36s} {m['force_error_peak_pct']:8.3g} {m['force_error_rms_pct']:8.3g} "
                f"{m['force_estimate_rms_error']:18.3g}"
            )
    return "\n".join(lines)


def run_rows(
    scenario: Scenario,
    rows=COMPARE_ROWS,
    progress: bool = False,
    *,
    keep_going: bool = False,
    on_warning=None,
    on_note=None,
) -> dict:
    """Run ``scenario`` once per controller in ``rows``; returns ``{name: Result}``.

    Rows other than the scenario's own controller use their default estimator,
    with the scenario's settings when it is the scenario's estimator (the paper's
    fuzzy gain for ``ttcaf-fb``), as a sweep does.
    With ``keep_going``, a row that diverges or fails maps to its
    :class:`~ttcaf_pin.exceptions.TTCAFError` and the other rows still run.
    ``on_warning(row, message)`` receives each row's pre-run warnings.
    """
    own = scenario.controller.get("type", "ttcaf")
    own_est = scenario.estimator.get("type") or default_estimator_of(own)
    results = {}
    for name in rows:
        over = identified_row(scenario, name)
        if over is None:
            over = {"controller.type": name}
            if name != own and default_estimator_of(name) != own_est:
                over["estimator"] = {}  # another estimator: its own defaults, as in a sweep
            if scenario.identification is not None or scenario.belief:
                over["identification"] = {"model": "none"}  # the paper's rows stay the paper's
        warn = None if on_warning is None else (lambda msg, _n=name: on_warning(_n, msg))
        try:
            results[name] = scenario.replace(**over).run(
                progress=progress, on_warning=warn, on_note=on_note
            )
        except TTCAFError as exc:
            if not keep_going:
                raise
            results[name] = exc
    return results


def row_failure(exc: Exception) -> dict:
    """The ``compare.json`` entry of a failed row: ``status``, ``error`` and, for a
    diverged run, ``diverged_at`` (s)."""
    if isinstance(exc, SimulationDiverged):
        return {"status": "diverged", "error": str(exc), "diverged_at": exc.time}
    return {"status": "error", "error": str(exc)}


def identified_row(scenario: Scenario, name: str) -> dict | None:
    """Overrides of a ``<controller>+id`` row (``None`` for a plain row): the
    controller with the momentum observer and the scenario's identification
    (``model = "auto"`` when it has none)."""
    if not name.endswith(IDENTIFIED_SUFFIX):
        return None
    base = name[: -len(IDENTIFIED_SUFFIX)]
    idt = scenario.identification_settings()
    if idt.get("model", "none") == "none":
        idt = {**idt, "model": "auto"}
    return {"controller.type": base, "estimator": {"type": "momentum"}, "identification": idt}


def _gain_text(v) -> str:
    """One gain, short: a number, a vector ``[a, b]``, a matrix ``6x6 (diag [a, b])``."""
    if isinstance(v, bool) or not isinstance(v, int | float | list | tuple):
        return str(v)
    if isinstance(v, int | float):
        return f"{v:.4g}"
    if v and all(isinstance(x, list | tuple) for x in v):  # a full matrix (K = kappa M(q0))
        rows, cols = len(v), len(v[0])
        diag = ", ".join(f"{float(v[i][i]):.4g}" for i in range(min(rows, cols)))
        return f"{rows}x{cols} (diag [{diag}])"
    return "[" + ", ".join(_gain_text(x) for x in v) + "]"


def _gains_text(params: dict) -> str:
    keep = []
    for k in ("K", "Lambda", "rho", "rho_max", "loop", "k_f", "c0", "gamma", "c_hat0"):
        if k in params:
            keep.append(f"{k}={_gain_text(params[k])}")
    return ", ".join(keep)


def comparison_table(results: dict, paper: bool = True) -> str:
    """Markdown table: peak and RMS force error per controller, the paper's beside."""
    head = "| controller | estimator | peak force error % | RMS % | estimate RMS err (N) |"
    sep = "|---|---|---:|---:|---:|"
    if paper:
        head += " paper peak % |"
        sep += "---:|"
    head += " gains |"
    sep += "---|"
    lines = [head, sep]
    for name, r in results.items():
        if isinstance(r, Exception):
            f = row_failure(r)
            what = f"diverged at t = {f['diverged_at']:.4g} s" if "diverged_at" in f else "failed"
            row = f"| {name} | - | {what} | - | - |"
            if paper:
                row += f" {PAPER_PEAK.get(name, '-')} |"
            lines.append(row + f" {f['error'].replace('|', '/')} |")
            continue
        m = r.metrics
        row = (
            f"| {name} | {r.estimator} | {m['force_error_peak_pct']:.3g} | "
            f"{m['force_error_rms_pct']:.3g} | {m['force_estimate_rms_error']:.2g} |"
        )
        if paper:
            row += f" {PAPER_PEAK.get(name, '-')} |"
        row += f" {_gains_text(m.get('controller_params', {}))} |"
        lines.append(row)
    return "\n".join(lines)


def run_comparison(
    spec,
    out,
    *,
    animation=True,
    progress=False,
    pdf=False,
    figures=True,
    rows=COMPARE_ROWS,
    on_warning=None,
    on_note=None,
):
    """Run the comparison and write ``compare.json``, ``compare.md``, the figure
    and (for the TTCAF row) ``animation.html`` into ``out``, as one set.

    A row that diverges or fails is recorded (``compare.json``: ``status``,
    ``error``, ``diverged_at``; a line of the table) and the others still run;
    the returned ``failed`` maps those rows to their messages. When every row
    fails, the first row's error is raised.
    """
    from ..io.outputs import publish, staging
    from ..io.plotting import compare_figure, save_figures
    from ..io.recording import record_animation

    scenario = spec if isinstance(spec, Scenario) else load_scenario(spec)
    results = run_rows(
        scenario, rows, progress=progress, keep_going=True, on_warning=on_warning, on_note=on_note
    )
    ok = {name: r for name, r in results.items() if not isinstance(r, Exception)}
    failed = {name: str(r) for name, r in results.items() if isinstance(r, Exception)}
    if not ok:
        raise results[rows[0]]
    data = {
        name: row_failure(r) if isinstance(r, Exception) else r.to_dict()
        for name, r in results.items()
    }
    anim_bytes = None
    with staging(out) as stage:
        # the rows first: a failure while formatting the report never loses them
        (stage / "compare.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
        try:
            table = comparison_table(results, paper=scenario.name == "paper")
            first = next(iter(ok.values()))
            md = (
                f"# Comparison on scenario `{scenario.name}`\n\n"
                f"Window {first.window}; peak % = 100 max|f_d - f_n| / max f_d, "
                f"RMS % = 100 rms(f_d - f_n) / rms(f_d).\n\n{table}\n"
            )
            if failed:
                md += (
                    f"\n{len(failed)} of {len(results)} rows failed: "
                    + "; ".join(f"{n}: {m}" for n, m in failed.items())
                    + "\n"
                )
            (stage / "compare.md").write_text(md, encoding="utf-8")
            if figures:
                fig = compare_figure(ok)
                save_figures({"compare": fig}, stage, formats=("png", "pdf") if pdf else ("png",))
            if animation and "ttcaf" in ok:
                html = record_animation(ok["ttcaf"])
                (stage / "animation.html").write_text(html, encoding="utf-8")
                anim_bytes = len(html.encode("utf-8"))
        except BaseException:
            publish(stage, Path(out), "compare.json")  # what was written, the rows at least
            raise
        publish(stage, Path(out), "compare.json")
    return {
        "results": results,
        "table": table,
        "markdown": md,
        "animation_bytes": anim_bytes,
        "failed": failed,
    }
