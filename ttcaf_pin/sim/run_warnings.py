"""Warnings of a finished run that does not do what was asked (the exit code stays 0).

Force errors in % of the desired force, force estimate errors in N.
"""

from __future__ import annotations

import math

import numpy as np

from .result import Result

__all__ = [
    "WARN_PEAK_PCT",
    "WARN_ESTIMATE_PCT",
    "tracking_warnings",
    "controller_warnings",
    "identified_force_used",
]


def controller_warnings(controller) -> list[str]:
    """The controller's own warnings (a watchdog's holds), if it has any."""
    fn = getattr(controller, "warnings", None)
    return list(fn()) if callable(fn) else []


#: A run whose peak force error (over the metrics window) exceeds this is reported (%).
WARN_PEAK_PCT = 5.0
#: ... and one whose RMS estimate error exceeds this share of the largest desired force (%).
WARN_ESTIMATE_PCT = 10.0


def identified_force_used(result: Result, sel: np.ndarray) -> float | None:
    """RMS (N) of the identified law's force minus the plant's, over the window, when the
    controller feeds that law forward (``identification.feedforward = "model"``, trusted
    over most of the window); ``None`` otherwise (the estimate it uses is ``f_hat``)."""
    ident = result.metrics.get("identification") or {}
    idf = getattr(result, "id_force", None)
    if idf is None or ident.get("feedforward") != "model" or ident.get("law") == "loop":
        return None
    ok = sel & np.isfinite(idf)
    if not ok.any() or ok.sum() < 0.5 * sel.sum():
        return None
    return float(np.sqrt(np.mean((idf[ok] - result.f_n[ok]) ** 2)))


def tracking_warnings(result: Result) -> list[str]:
    """Warnings of a finished run that does not do what was asked (exit code stays 0).

    A peak force error above :data:`WARN_PEAK_PCT`; an estimate whose RMS
    distance to the plant's force exceeds :data:`WARN_ESTIMATE_PCT` of the
    largest desired force (both over the metrics window; sensor-free
    estimators only); a saturated arm (any sample, whole run).
    """
    m = result.metrics
    out = []
    peak = m["force_error_peak_pct"]
    t0, t1 = result.window
    if not math.isfinite(peak) or peak > WARN_PEAK_PCT:
        out.append(
            f"the run does not track: peak force error {peak:.3g} % over [{t0:g}, {t1:g}] s "
            f"(above {WARN_PEAK_PCT:g} %)"
        )
    sel = (result.t >= t0 - 1e-12) & (result.t <= t1 + 1e-12)
    fd_max = float(np.max(np.abs(result.f_d_n[sel]))) if sel.any() else 0.0
    est, what, judged = m["force_estimate_rms_error"], "the force estimate", result.estimator
    used = identified_force_used(result, sel)
    if used is not None:  # the controller feeds forward the identified law, not f_hat
        est, what, judged = used, "the identified contact law's force (what the law uses)", ""
    if (
        judged not in ("none", "sensor")
        and fd_max > 0
        and (not math.isfinite(est) or est > WARN_ESTIMATE_PCT / 100.0 * fd_max)
    ):
        out.append(
            f"{what} is far from the plant's force: RMS error {est:.3g} N "
            f"({100.0 * est / fd_max:.3g} % of the largest desired force {fd_max:.3g} N)"
        )
    n_sat = m["saturated_samples"]
    if n_sat:
        out.append(
            f"the arm saturated: {n_sat} of {len(result.t)} samples hit a joint effort limit"
        )
    return out
