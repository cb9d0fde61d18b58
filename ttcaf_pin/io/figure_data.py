"""What the figures read from a result: checked series, the steady-state window (s),
the normal-force error in % of ``max f_d``, joint labels and the run's title."""

from __future__ import annotations

import numpy as np

from ..exceptions import ConfigurationError

__all__ = ["series", "steady_window", "in_window", "force_error_pct", "joint_labels", "run_title"]


def series(result, name: str) -> np.ndarray:
    """``result.<name>`` as a float array; its first axis must match ``result.t``."""
    a = np.asarray(getattr(result, name), dtype=float)
    n = np.asarray(result.t).shape[0]
    if a.shape[0] != n:
        raise ConfigurationError(f"result.{name} has {a.shape[0]} samples, result.t has {n}")
    return a


def steady_window(result) -> tuple[float, float]:
    """The metrics window ``(t0, t1)`` (s); default: the second half of the run."""
    t = np.asarray(result.t, dtype=float)
    w = getattr(result, "window", None)
    if w is None:
        return float(t[-1]) / 2, float(t[-1])
    return float(w[0]), float(w[1])


def in_window(result) -> np.ndarray:
    """Boolean mask of the samples in :func:`steady_window` (all of them if none is)."""
    t = np.asarray(result.t, dtype=float)
    t0, t1 = steady_window(result)
    sel = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    return sel if sel.any() else np.ones_like(t, dtype=bool)


def force_error_pct(result) -> tuple[np.ndarray, float]:
    """``100 e_f / max f_d`` over the window (array, all samples) and its peak magnitude."""
    f_d = series(result, "f_d_n")
    e_f = f_d - series(result, "f_n")
    sel = in_window(result)
    ref = float(np.max(f_d[sel]))
    if not ref > 0:
        return np.full_like(e_f, np.nan), float("nan")
    pct = 100.0 * e_f / ref
    return pct, float(np.max(np.abs(pct[sel])))


def joint_labels(result, nv: int) -> list[str]:
    """The robot's joint names when there are ``nv`` of them, else ``joint 1``, ...."""
    names = getattr(getattr(result, "robot", None), "joint_names", None)
    if names is not None and len(names) == nv:
        return list(names)
    return [f"joint {i + 1}" for i in range(nv)]


def run_title(result) -> str:
    """``"name: controller / estimator"`` for a figure's title."""
    name = getattr(result, "name", "")
    ctrl = getattr(result, "controller", "?")
    est = getattr(result, "estimator", "?")
    return f"{name}: {ctrl} / {est}" if name else f"{ctrl} / {est}"
