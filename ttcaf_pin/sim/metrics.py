"""The figures of a finished run: force and position errors, the identifier's result.

Times in s, forces in N, positions in m; see docs/theory.md (*Metrics*).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "compute_metrics",
    "identification_metrics",
    "identified_law",
    "normal_metrics",
    "window_rms",
]


def compute_metrics(t, f_n, f_d_n, f, f_hat, p, p_ref, window) -> dict:
    """The metrics of docs/theory.md (*Metrics*) over ``window = (t0, t1)``.

    ``force_error_peak_pct = 100 max|f_d - f_n| / max f_d`` and
    ``force_error_rms_pct = 100 rms(f_d - f_n) / rms(f_d)`` over the window;
    ``force_estimate_rms_error`` (N) is the RMS norm of ``f_hat - f``;
    ``position_error_peak`` (m) the largest distance of the contact point to
    its reference.
    """
    sel = (t >= window[0] - 1e-12) & (t <= window[1] + 1e-12)
    e_f = f_d_n[sel] - f_n[sel]
    fd = f_d_n[sel]
    peak = float(np.max(np.abs(e_f))) if e_f.size else math.nan
    fmax = float(np.max(np.abs(fd))) if fd.size else math.nan
    rms_fd = float(np.sqrt(np.mean(fd**2))) if fd.size else math.nan
    est = np.linalg.norm(f_hat[sel] - f[sel], axis=1)
    pos = np.linalg.norm(p[sel] - p_ref[sel], axis=1)
    return {
        "force_error_peak_pct": 100.0 * peak / fmax if fmax > 0 else math.nan,
        "force_error_rms_pct": 100.0 * float(np.sqrt(np.mean(e_f**2))) / rms_fd
        if rms_fd > 0
        else math.nan,
        "force_error_peak_N": peak,
        "force_estimate_rms_error": float(np.sqrt(np.mean(est**2))) if est.size else math.nan,
        "position_error_peak": float(np.max(pos)) if pos.size else math.nan,
    }


def identification_metrics(controller, id_log: dict) -> dict:
    """What the identifier found: final estimates, when it was first trusted (s),
    the basis in use and the controller's law."""
    ident = controller.identifier
    out = {"model": ident.name, "source": ident.source, "feedforward": ident.feedforward}
    law = identified_law(controller)
    if law is not None:
        out["law"] = law.mode
    if hasattr(ident, "basis_in_use"):
        out["basis"] = ident.basis_in_use()
    for k in ident.LOG_FIELDS:
        val = id_log[f"id_{k}"][-1]
        out[k] = bool(val) if k == "trusted" else float(val)
    out["time_trusted"] = None if ident.t_trusted is None else float(ident.t_trusted)
    switches = getattr(ident, "switches", None)
    if switches:
        out["switches"] = [[t, basis] for t, basis in switches]
    return out


def window_rms(ts, x, window) -> float:
    """RMS of the vector rows of ``x`` over ``window`` (None: the second half)."""
    t0, t1 = (ts[-1] / 2.0, ts[-1]) if window is None else window
    w = (ts >= t0) & (ts <= t1)
    return float(np.sqrt(np.mean(np.sum(x[w] ** 2, axis=1)))) if w.any() else float("nan")


def identified_law(controller):
    """The controller's identified contact law (its ``mode`` is the law in use), or ``None``.

    Read through the protocol's optional capability ``identified_law``
    (:class:`~ttcaf_pin.protocol.BaseController`).
    """
    return getattr(controller, "identified_law", None)


def normal_metrics(normal, log: dict, window) -> dict | None:
    """An unknown surface's estimated normal against the true plane's ``normal``: the
    final estimate and ``normal_error_deg`` (degrees) ``final`` and ``rms`` over ``window``;
    ``None`` when the run did not estimate one (no ``id_normal_*`` columns)."""
    if "id_normal_x" not in log:
        return None
    N = np.stack([log[f"id_normal_{c}"] for c in "xyz"], axis=1)
    n = np.asarray(normal, dtype=float)
    c = (N @ n) / (np.linalg.norm(N, axis=1) * np.linalg.norm(n))
    err = np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))
    return {
        "belief": "unknown",
        "normal_estimate": N[-1].tolist(),
        "normal_error_deg": {
            "final": float(err[-1]),
            "rms": window_rms(log["t"], err[:, None], window),
        },
    }
