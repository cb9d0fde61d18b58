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
import os
import shutil
import tempfile
from pathlib import Path

from .exceptions import SimulationDiverged
from .scenario import Scenario, load_scenario

__all__ = [
    "COMPARE_ROWS",
    "run_rows",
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


def run_rows(scenario: Scenario, rows=COMPARE_ROWS, progress: bool = False) -> dict:
    """Run ``scenario`` once per controller in ``rows``; returns ``{name: Result}``.

    Rows other than the scenario's own controller use their default estimator.
    """
    own = scenario.controller.get("type", "ttcaf")
    results = {}
    for name in rows:
        over = identified_row(scenario, name)
        if over is None:
            over = {"controller.type": name}
            if name != own:
                over["estimator"] = {}
            if scenario.identification is not None or scenario.belief:
                over["identification"] = {"model": "none"}  # the paper's rows stay the paper's
        results[name] = scenario.replace(**over).run(progress=progress)
    return results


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


def _gains_text(params: dict) -> str:
    keep = []
    for k in ("K", "Lambda", "rho", "rho_max", "loop", "k_f", "c0", "gamma", "c_hat0"):
        if k in params:
            v = params[k]
            if isinstance(v, float):
                v = f"{v:.4g}"
            elif isinstance(v, list):
                v = "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
            keep.append(f"{k}={v}")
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


def run_comparison(spec, out, *, animation=True, progress=False, pdf=False, rows=COMPARE_ROWS):
    """Run the comparison and write ``compare.json``, ``compare.md``, the figure
    and (for the TTCAF row) ``animation.html`` into ``out``, atomically."""
    from .plotting import compare_figure, save_figures
    from .recording import record_animation

    scenario = spec if isinstance(spec, Scenario) else load_scenario(spec)
    results = run_rows(scenario, rows, progress=progress)
    table = comparison_table(results, paper=scenario.name == "paper")
    md = (
        f"# Comparison on scenario `{scenario.name}`\n\n"
        f"Window {results[rows[0]].window}; peak % = 100 max|f_d - f_n| / max f_d, "
        f"RMS % = 100 rms(f_d - f_n) / rms(f_d).\n\n{table}\n"
    )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=".staging-", dir=out))
    try:
        fig = compare_figure(results)
        save_figures({"compare": fig}, stage, formats=("png", "pdf") if pdf else ("png",))
        (stage / "compare.md").write_text(md, encoding="utf-8")
        anim_bytes = None
        if animation and "ttcaf" in results:
            html = record_animation(results["ttcaf"])
            (stage / "animation.html").write_text(html, encoding="utf-8")
            anim_bytes = len(html.encode("utf-8"))
        data = {name: r.to_dict() for name, r in results.items()}
        (stage / "compare.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
        names = sorted(p.name for p in stage.iterdir())
        if (out / "compare.json").exists():
            os.remove(out / "compare.json")
        for n in names:
            if n != "compare.json":
                os.replace(stage / n, out / n)
        os.replace(stage / "compare.json", out / "compare.json")
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return {"results": results, "table": table, "markdown": md, "animation_bytes": anim_bytes}
