"""The paper's figures, from simulation results (matplotlib, no GUI).

Every function returns :class:`matplotlib.figure.Figure` objects built
directly (not through ``pyplot``): nothing is shown, nothing is registered in
pyplot's figure manager, nothing leaks between calls, and any backend works
(``Agg`` included). Save them with :func:`save_figures`.

- :func:`paper_figures`: for one run, ``"tracking"`` (the six panels of the
  paper's Figs. 5-7: (A) q, (B) qdot, (C) e, (D) edot, (E) tau, (F) f_d - f),
  ``"force"`` (Fig. 8 style for one controller: f_d, f and f_hat, and the
  force error over the steady-state window) and ``"errors"`` (Fig. 9 style:
  position, velocity and force errors over the whole run).
- :func:`compare_figure`: Fig. 8, f_d against f and the force error of
  several controllers over the steady-state window.

Forces are normal components (``f_n = -f . n``, docs/theory.md) and the force
error is ``e_f = f_d_n - f_n``; in percent it is relative to ``max f_d`` over
the window, the *peak force error %* of docs/theory.md.

The result objects are duck-typed: ``t``, ``q_angles``, ``q_d_angles``,
``v``, ``v_d``, ``e``, ``edot``, ``tau``, ``f_n``, ``f_hat_n``, ``f_d_n``,
``window``, and for labels ``name``, ``controller``, ``estimator`` and
``robot.joint_names`` when present.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..exceptions import ConfigurationError
from .figure_data import (
    force_error_pct,
    in_window,
    joint_labels,
    run_title,
    series,
    steady_window,
)

__all__ = [
    "paper_figures",
    "tracking_figure",
    "force_figure",
    "errors_figure",
    "compare_figure",
    "calibration_figure",
    "identification_figure",
    "save_figures",
    "FORCE_COLORS",
]

#: Line colours, the same as the animation's arrows (desired, true, estimated).
FORCE_COLORS = {"f_d": "#2ca02c", "f": "#d62728", "f_hat": "#1f77b4"}
_FORMATS = ("png", "pdf", "svg")


def _shade_window(ax, result) -> None:
    t0, t1 = steady_window(result)
    ax.axvspan(t0, t1, color="0.92", zorder=0, lw=0)


def _joint_panel(ax, t, actual, reference, labels, ylabel, title) -> None:
    colors = [f"C{i % 10}" for i in range(actual.shape[1])]
    for j in range(actual.shape[1]):
        ax.plot(t, actual[:, j], color=colors[j], lw=1.2, label=labels[j])
        if reference is not None:
            ax.plot(t, reference[:, j], color=colors[j], lw=1.0, ls="--")
    if reference is not None:
        ax.plot([], [], color="0.3", ls="--", lw=1.0, label="reference")
    ax.set_title(title, loc="left", fontsize=10)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)


# ------------------------------------------------------------------ one run
def tracking_figure(result) -> Figure:
    """The six panels of the paper's Figs. 5-7 for one run."""
    t = series(result, "t")
    q, q_d = series(result, "q_angles"), series(result, "q_d_angles")
    v, v_d = series(result, "v"), series(result, "v_d")
    e, edot, tau = series(result, "e"), series(result, "edot"), series(result, "tau")
    labels = joint_labels(result, q.shape[1])

    fig = Figure(figsize=(11, 9), layout="constrained")
    axes = fig.subplots(3, 2, sharex=True)
    _joint_panel(axes[0, 0], t, q, q_d, labels, "rad", "(A) q")
    _joint_panel(axes[0, 1], t, v, v_d, labels, "rad/s", r"(B) $\dot q$")
    _joint_panel(axes[1, 0], t, e, None, labels, "rad", "(C) e")
    _joint_panel(axes[1, 1], t, edot, None, labels, "rad/s", r"(D) $\dot e$")
    _joint_panel(axes[2, 0], t, tau, None, labels, "N m", r"(E) $\tau$")
    ax = axes[2, 1]
    ax.plot(t, series(result, "f_d_n") - series(result, "f_n"), color=FORCE_COLORS["f"], lw=1.0)
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.set_title(r"(F) $f_d - f$ (normal)", loc="left", fontsize=10)
    ax.set_ylabel("N")
    ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8, loc="best")
    for ax in axes[2]:
        ax.set_xlabel("t (s)")
    fig.suptitle(run_title(result))
    return fig


def force_figure(result) -> Figure:
    """Fig. 8 style for one run: f_d, f, f_hat; the force error over the window."""
    t = series(result, "t")
    f_d, f_n, f_hat = (series(result, k) for k in ("f_d_n", "f_n", "f_hat_n"))
    pct, peak = force_error_pct(result)
    sel = in_window(result)
    t0, t1 = steady_window(result)

    fig = Figure(figsize=(10, 6.5), layout="constrained")
    top, bottom = fig.subplots(2, 1)
    _shade_window(top, result)
    top.plot(t, f_d, color=FORCE_COLORS["f_d"], lw=1.6, label=r"$f_d$ desired")
    if getattr(result, "has_true_force", True):  # a robot's log has the estimate only
        top.plot(t, f_n, color=FORCE_COLORS["f"], lw=1.0, label="$f$ true")
    top.plot(t, f_hat, color=FORCE_COLORS["f_hat"], lw=1.0, ls="--", label=r"$\hat f$ estimate")
    top.set_ylabel("normal force (N)")
    top.set_xlabel("t (s)")
    top.set_title("forces over the run (shaded: steady-state window)", loc="left", fontsize=10)
    top.legend(fontsize=9, loc="best")
    top.grid(True, alpha=0.3)

    bottom.plot(t[sel], pct[sel], color=FORCE_COLORS["f"], lw=1.0)
    if np.isfinite(peak):
        for s in (peak, -peak):
            bottom.axhline(s, color="0.4", lw=0.8, ls=":")
    bottom.axhline(0.0, color="0.5", lw=0.6)
    bottom.set_xlim(t0, t1)
    bottom.set_ylabel(r"$(f_d - f) / \max f_d$ (%)")
    bottom.set_xlabel("t (s)")
    what = "" if getattr(result, "has_true_force", True) else " of the estimate"
    bottom.set_title(
        f"force tracking error{what}, window [{t0:g}, {t1:g}] s: peak {peak:.3g} %",
        loc="left",
        fontsize=10,
    )
    bottom.grid(True, alpha=0.3)
    fig.suptitle(run_title(result))
    return fig


def errors_figure(result) -> Figure:
    """Fig. 9 style: position, velocity and force errors over the whole run."""
    t = series(result, "t")
    e, edot = series(result, "e"), series(result, "edot")
    labels = joint_labels(result, e.shape[1])

    fig = Figure(figsize=(10, 8), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    _joint_panel(axes[0], t, e, None, labels, "rad", "position error e")
    _joint_panel(axes[1], t, edot, None, labels, "rad/s", r"velocity error $\dot e$")
    ax = axes[2]
    ax.plot(t, series(result, "f_d_n") - series(result, "f_n"), color=FORCE_COLORS["f"], lw=1.0)
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.set_title(r"force error $f_d - f$ (normal)", loc="left", fontsize=10)
    ax.set_ylabel("N")
    ax.set_xlabel("t (s)")
    ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    fig.suptitle(f"{run_title(result)}: errors over the whole run")
    return fig


def paper_figures(result) -> dict[str, Figure]:
    """The paper's figures for one run: ``{"tracking", "force", "errors"}``,
    ``"identification"`` when the run identified its contact online, and
    ``"calibration"`` with a calibration phase (``result.extra_logs["calibration"]``)
    and ``"approach"`` with an approach phase (:mod:`ttcaf_pin.io.approach_figure`).
    """
    figs = {
        "tracking": tracking_figure(result),
        "force": force_figure(result),
        "errors": errors_figure(result),
    }
    cal = getattr(result, "extra_logs", {}).get("calibration")
    if cal is not None and "tau_fit" in cal:
        figs["calibration"] = calibration_figure(cal, joint_labels(result, cal["tau"].shape[1]))
    if getattr(result, "id_stiffness", None) is not None:
        figs["identification"] = identification_figure(result)
    from .approach_figure import approach_figure, has_approach

    if has_approach(result):  # a run with task.approach: approach.png
        figs["approach"] = approach_figure(result)
    plane = getattr(result, "plane", None)
    if plane is not None and getattr(plane, "name", "plane") != "plane":  # a curved surface
        from .path_figure import path_force_figure

        figs["path_force"] = path_force_figure(result)
    return figs


def calibration_figure(log: Mapping, labels=None) -> Figure:
    """Free-space calibration: per joint, the measured torque and what the URDF and the
    identified model predict from the measured motion (top), and both prediction errors
    (bottom). ``log`` is :attr:`ttcaf_pin.calibration.Calibration.log`."""
    t = np.asarray(log["t_fit"])
    tau = np.asarray(log["tau_fit"])
    urdf, ident = np.asarray(log["tau_fit_urdf"]), np.asarray(log["tau_fit_identified"])
    nv = tau.shape[1]
    labels = labels or [f"joint {i + 1}" for i in range(nv)]
    fig = Figure(figsize=(10, 7), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    for i in range(nv):
        (line,) = axes[0].plot(t, tau[:, i], lw=1.2, label=labels[i])
        axes[0].plot(t, ident[:, i], lw=0.8, ls="--", color=line.get_color())
        axes[1].plot(t, urdf[:, i] - tau[:, i], lw=1.0, color=line.get_color())
        axes[1].plot(t, ident[:, i] - tau[:, i], lw=1.0, ls="--", color=line.get_color())
    axes[0].set_title("measured torque (solid), identified model (dashed)", loc="left",
                      fontsize=10)  # fmt: skip
    axes[0].set_ylabel("N m")
    axes[1].set_title("prediction error: URDF (solid), identified (dashed)", loc="left",
                      fontsize=10)  # fmt: skip
    axes[1].set_ylabel("N m")
    axes[1].set_xlabel("t (s, before the task)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    fig.suptitle("free-space calibration")
    return fig


# ------------------------------------------------------------------ comparison
def identification_figure(result) -> Figure:
    """Online contact identification: stiffness, surface offset, exponent and damping
    at the operating point, the fit's residual, and when the identified law is trusted."""
    t = np.asarray(result.t)
    trusted = np.asarray(result.id_trusted, dtype=bool)
    fig = Figure(figsize=(10, 7.5), layout="constrained")
    axes = fig.subplots(3, 2, sharex=True)
    panels = [
        ("id_stiffness", 1.0, "N/m", "stiffness at the operating point"),
        ("id_surface_offset", 1e3, "mm", "surface offset (from the believed plane)"),
        ("id_exponent", 1.0, "-", "local exponent"),
        ("id_damping", 1.0, "N s/m", "damping at the operating point"),
        ("id_residual", 1.0, "N", "fit residual (RMS)"),
    ]
    for ax, (key, scale, unit, title) in zip(axes.flat, panels, strict=False):
        y = series(result, key) * scale
        ax.plot(t, np.where(trusted, np.nan, y), color="0.6", lw=1.0, label="belief / untrusted")
        ax.plot(t, np.where(trusted, y, np.nan), color=FORCE_COLORS["f_hat"], lw=1.2,
                label="identified, trusted")  # fmt: skip
        ax.set_title(title, loc="left", fontsize=10)
        ax.set_ylabel(unit)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8, loc="best")
    ax = axes[2, 1]
    if getattr(result, "delta_c", None) is not None:
        ax.plot(t, series(result, "delta") * 1e3, color=FORCE_COLORS["f"], lw=1.0,
                label="measured (believed plane)")  # fmt: skip
        ax.plot(t, series(result, "delta_c") * 1e3, color=FORCE_COLORS["f_d"], lw=1.0,
                ls="--", label="reference")  # fmt: skip
        ax.legend(fontsize=8, loc="best")
    ax.set_title("penetration", loc="left", fontsize=10)
    ax.set_ylabel("mm")
    ax.grid(True, alpha=0.3)
    for ax in axes[2]:
        ax.set_xlabel("t (s)")
    tt = t[trusted][0] if trusted.any() else None
    when = f"trusted from {tt:.2f} s" if tt is not None else "never trusted"
    fig.suptitle(f"{run_title(result)}: online contact identification ({when})")
    return fig


# ------------------------------------------------------------------ comparison
def compare_figure(results: Mapping[str, object]) -> Figure:
    """Fig. 8: for each controller, f_d against f and the force error, over the window.

    Args:
        results: ``{label: result}``, in the order the rows are drawn
            (e.g. ``{"spr": ..., "ttc": ..., "ttca": ..., "ttcaf": ...}``).
    """
    if not results:
        raise ConfigurationError("compare_figure needs at least one result")
    n = len(results)
    fig = Figure(figsize=(12, 2.4 * n + 1.0), layout="constrained")
    axes = np.atleast_2d(fig.subplots(n, 2, sharex="col", squeeze=False))
    for row, (label, res) in enumerate(results.items()):
        t = series(res, "t")
        sel = in_window(res)
        t0, t1 = steady_window(res)
        pct, peak = force_error_pct(res)
        left, right = axes[row]
        left.plot(t[sel], series(res, "f_d_n")[sel], color=FORCE_COLORS["f_d"], lw=1.6,
                  label=r"$f_d$")  # fmt: skip
        left.plot(t[sel], series(res, "f_n")[sel], color=FORCE_COLORS["f"], lw=1.0, label="$f$")
        left.set_ylabel(f"{label}\nforce (N)")
        left.set_xlim(t0, t1)
        left.grid(True, alpha=0.3)
        right.plot(t[sel], pct[sel], color=FORCE_COLORS["f"], lw=1.0)
        if np.isfinite(peak):
            for s in (peak, -peak):
                right.axhline(s, color="0.4", lw=0.8, ls=":")
        right.axhline(0.0, color="0.5", lw=0.6)
        right.set_ylabel("error (%)")
        right.set_xlim(t0, t1)
        right.grid(True, alpha=0.3)
        right.set_title(f"{label}: peak {peak:.3g} %", loc="left", fontsize=10)
        if row == 0:
            left.legend(fontsize=9, loc="upper right")
            left.set_title("reference and actual force", loc="left", fontsize=10)
    axes[-1, 0].set_xlabel("t (s)")
    axes[-1, 1].set_xlabel("t (s)")
    fig.suptitle(r"Force tracking of the controllers (steady-state window; error $= f_d - f$)")
    return fig


# ------------------------------------------------------------------ saving
def save_figures(
    figs: Mapping[str, Figure],
    out_dir: str | os.PathLike,
    formats=("png",),
    *,
    dpi: int = 120,
) -> list[Path]:
    """Write each figure as ``out_dir/<name>.<format>``; returns the paths written.

    Args:
        figs: ``{name: Figure}`` (e.g. from :func:`paper_figures`).
        out_dir: Created if missing.
        formats: Any of ``"png"``, ``"pdf"``, ``"svg"``.
        dpi: Resolution of raster formats.
    """
    if isinstance(formats, str):
        formats = (formats,)
    formats = tuple(str(f).lower().lstrip(".") for f in formats)
    bad = [f for f in formats if f not in _FORMATS]
    if bad:
        raise ConfigurationError(
            f"unknown figure format {bad[0]!r}; valid formats: {', '.join(_FORMATS)}"
        )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in figs.items():
        for fmt in formats:
            path = out / f"{name}.{fmt}"
            fig.savefig(path, format=fmt, dpi=dpi)
            paths.append(path)
    return paths
