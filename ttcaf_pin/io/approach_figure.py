"""The approach figure (``approach.png``) of a run with ``task.approach``.

Height of the contact point above the surface and its reference, the normal
force (true, estimated, desired) over the whole run with the first touch, the
contact detection and the start of tracking marked, and a zoom on the impact.
:func:`~ttcaf_pin.io.plotting.paper_figures` adds it to a run's figures when the
run had an approach phase.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

__all__ = ["approach_figure", "has_approach"]


def has_approach(result) -> bool:
    """Whether ``result`` ran an approach phase (its metrics have the phase times)."""
    m = getattr(result, "metrics", {}) or {}
    return all(k in m for k in ("first_contact_s", "contact_detected_s", "tracking_start_s"))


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
    true_force = getattr(result, "has_true_force", True)  # a robot's log: the estimate only
    for ax in (ax_f, ax_z):
        ax.plot(t, result.f_d_n, "k--", lw=1, label="desired $f_d$")
        if true_force:
            ax.plot(t, result.f_n, lw=1.2, label="true $f$")
        ax.plot(t, result.f_hat_n, lw=1, alpha=0.8, label=r"estimate $\hat f$")
        ax.set_ylabel("normal force (N)")
    ax_f.set_title(
        f"whole run: peak force error {m['force_error_peak_pct']:.2f} % "
        f"(window {m['window'][0]:.2f}-{m['window'][1]:.2f} s)"
    )
    # the zoom spans the phase times a run has (a robot's run has no true first touch; a
    # run stopped early may not reach the contact): the whole run when it has none
    seen = [x for x, _, _ in marks if np.isfinite(x)]
    t0 = min(seen) - 0.15 if seen else float(t[0])
    t1 = max(seen) + 0.4 if seen else float(t[-1])
    sel = (t >= t0) & (t <= t1)
    if t1 > t0:
        ax_z.set_xlim(t0, t1)
    shown = [result.f_hat_n[sel]] + ([result.f_n[sel]] if true_force else [])
    top = max([float(np.nanmax(f)) for f in shown if np.any(np.isfinite(f))] + [1e-3])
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
