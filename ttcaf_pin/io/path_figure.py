"""The force error along the path on a surface (a figure of every run on a curved surface)."""

from __future__ import annotations

import numpy as np

from .figure_data import force_error_pct, in_window, run_title

__all__ = ["path_force_figure"]


def path_force_figure(result):
    """The contact point's trace seen along the nominal normal (the surface's
    tangent-plane coordinates ``t1``, ``t2``, mm), coloured by the normal-force
    error ``100 (f_d - f_n) / max f_d`` (%), the metrics window bold; and the same
    error against the distance travelled along the path (mm)."""
    from matplotlib.figure import Figure

    pct, peak = force_error_pct(result)
    P = np.asarray(result.p, dtype=float)
    surf = result.plane
    o, T = np.asarray(surf.point), np.asarray(surf.tangents)
    uv = (P - o) @ T * 1e3
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))]) * 1e3
    sel = in_window(result)
    fig = Figure(figsize=(11, 4.5), layout="constrained")
    ax, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.4]})
    lim = max(float(np.nanmax(np.abs(pct[sel]))), 1e-6)
    ax.plot(uv[:, 0], uv[:, 1], color="0.8", lw=0.8, zorder=0)
    sc = ax.scatter(uv[sel, 0], uv[sel, 1], c=pct[sel], cmap="coolwarm", vmin=-lim, vmax=lim,
                    s=4, lw=0)  # fmt: skip
    fig.colorbar(sc, ax=ax, label="force error (% of max f_d)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("t1 (mm)")
    ax.set_ylabel("t2 (mm)")
    ax.set_title(f"contact trace on the {getattr(surf, 'name', 'surface')}", loc="left",
                 fontsize=10)  # fmt: skip
    ax2.plot(s, pct, color="0.6", lw=0.8)
    ax2.plot(np.where(sel, s, np.nan), np.where(sel, pct, np.nan), color="C3", lw=1.2)
    ax2.axhline(0.0, color="0.5", lw=0.6)
    ax2.set_xlabel("distance along the path (mm)")
    ax2.set_ylabel("force error (% of max f_d)")
    ax2.set_title(f"peak {peak:.3g} % in the window", loc="left", fontsize=10)
    ax2.grid(True, alpha=0.3)
    fig.suptitle(f"{run_title(result)}: force error along the path")
    return fig
