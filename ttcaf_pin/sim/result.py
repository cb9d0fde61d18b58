"""A finished run: :class:`Result` (the log, its metrics, export, figures, replay).

The figures, the replay and the staged writing of an output folder come from
the io layer, imported when they are asked for (a run needs none of them).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .metrics import compute_metrics

__all__ = ["Result", "json_default"]


class Result:
    """A finished run: the log, its metrics, and ways to look at it.

    Arrays (N samples, one per control period, ``t`` in s): ``t``, ``q``
    (Pinocchio), ``q_angles``, ``v``, ``tau``, ``q_d_angles``, ``v_d``, ``e``,
    ``edot``, ``p``, ``p_ref`` (m), ``f``, ``f_hat``, ``f_d`` (N, world),
    ``f_n``, ``f_hat_n``, ``f_d_n`` (normal components, N), ``delta`` (m),
    ``saturated`` (bool). ``metrics`` is the dict written to ``metrics.json``.
    ``extra_logs`` (``{name: {key: array}}``, empty by default) are written
    next to ``log.npz`` as ``name.npz`` (e.g. a calibration phase before ``t = 0``).

    With online identification also ``id_stiffness`` (N/m), ``id_surface_offset``
    (m, from the believed plane), ``id_exponent``, ``id_damping`` (N s/m),
    ``id_residual`` (N), ``id_trusted`` (bool) and ``delta_c`` (the reference
    penetration, m), and for an unknown surface ``id_normal_x``, ``_y``, ``_z`` (its
    estimated normal), in :attr:`ID_KEYS`; ``metrics["identification"]`` holds the
    final estimates and ``time_trusted`` (s).
    """

    LOG_KEYS = (
        "t", "q", "q_angles", "v", "tau", "q_d_angles", "v_d", "e", "edot",
        "p", "p_ref", "f", "f_hat", "f_d", "f_n", "f_hat_n", "f_d_n", "delta", "saturated",
    )  # fmt: skip

    ID_KEYS = (
        "id_stiffness", "id_surface_offset", "id_exponent", "id_damping", "id_residual",
        "id_trusted", "delta_c", "id_force", "id_normal_x", "id_normal_y", "id_normal_z",
    )  # fmt: skip

    def __init__(self, name, robot, plane, controller, estimator, log, config, window, extra):
        self.name = name
        self.robot = robot
        self.plane = plane
        self.controller = controller
        self.estimator = estimator
        self.config = config
        self.window = (float(window[0]), float(window[1]))
        self.extra_logs: dict[str, dict] = {}
        for k, val in log.items():
            setattr(self, k, val)
        extra = dict(extra)  # the caller's dict is left alone
        self.metrics = {
            "name": name,
            "controller": controller,
            "estimator": estimator,
            "robot": robot.name,
            "frame": robot.frame,
            **compute_metrics(
                self.t, self.f_n, self.f_d_n, self.f, self.f_hat, self.p, self.p_ref, self.window
            ),
            "window": list(self.window),
            "duration": float(config.duration),
            "control_rate": float(config.control_rate),
            "integrator": config.integrator,
            "substeps": extra["substeps"],
            "saturated_samples": int(np.count_nonzero(self.saturated)),
            **{k: v for k, v in extra.items() if k != "substeps"},  # (not popped: the caller's)
        }

    # ------------------------------------------------------------ export
    def to_dict(self) -> dict:
        """The metrics (JSON-ready)."""
        return json.loads(json.dumps(self.metrics, default=json_default))

    def to_npz(self, path: str | os.PathLike) -> Path:
        """Write the log as a compressed ``.npz`` (one array per :attr:`LOG_KEYS`)."""
        path = Path(path)
        keys = self.LOG_KEYS + tuple(k for k in self.ID_KEYS if hasattr(self, k))
        np.savez_compressed(path, **{k: getattr(self, k) for k in keys})
        return path

    def plot(self) -> dict:
        """Paper-style figures (``matplotlib.figure.Figure`` objects, never shown)."""
        from ..io.plotting import paper_figures

        return paper_figures(self)

    def animation_html(self, fps: float = 30.0) -> str:
        """Self-contained Meshcat HTML replay of the run."""
        from ..io.recording import record_animation

        return record_animation(self, fps=fps)

    def save(
        self,
        out_dir: str | os.PathLike,
        *,
        figures: bool = True,
        animation: bool = True,
        formats: tuple[str, ...] = ("png",),
        fps: float = 30.0,
    ) -> dict:
        """Write ``metrics.json``, ``log.npz``, figures and ``animation.html`` to ``out_dir``.

        Everything is first written to a staging folder inside ``out_dir`` and
        then moved in as one set, ``metrics.json`` last: a failure while saving
        never leaves a ``metrics.json`` that does not belong to the other
        files, and files an earlier run wrote there that this one does not
        (``animation.html`` after ``animation=False``) are removed. Files this
        library did not write are kept. :attr:`metrics` is not modified
        (``metrics.json`` also holds ``animation_bytes``).
        Returns ``{"files": [...], "animation_bytes": int | None}``.
        """
        from ..io.outputs import publish, staging
        from ..io.plotting import save_figures

        out = Path(out_dir)
        info = {"files": [], "animation_bytes": None}
        metrics = self.to_dict()
        with staging(out) as stage:
            self.to_npz(stage / "log.npz")
            for log_name, arrays in self.extra_logs.items():
                np.savez_compressed(stage / f"{log_name}.npz", **arrays)
            if figures:
                figs = self.plot()
                save_figures(figs, stage, formats=formats)
            if animation:
                html = self.animation_html(fps=fps)
                (stage / "animation.html").write_text(html, encoding="utf-8")
                info["animation_bytes"] = len(html.encode("utf-8"))
                metrics["animation_bytes"] = info["animation_bytes"]
            (stage / "metrics.json").write_text(
                json.dumps(metrics, indent=2) + "\n", encoding="utf-8"
            )
            names = publish(stage, out, "metrics.json")
            info["files"] = [str(out / n) for n in names]
        return info

    def summary(self, warnings: bool = True) -> str:
        """One line of the run's figures, then one ``  warning: ...`` line per warning
        (``warnings=False``: the figures only)."""
        m = self.metrics
        return (
            f"{self.name} [{self.controller}/{self.estimator}] on {self.robot.name}: "
            f"peak force error {m['force_error_peak_pct']:.3g} %, "
            f"RMS {m['force_error_rms_pct']:.3g} %, "
            f"estimate RMS error {m['force_estimate_rms_error']:.3g} N, "
            f"position error peak {m['position_error_peak']:.3g} m "
            f"(window {m['window'][0]:g}-{m['window'][1]:g} s; "
            f"{m['wall_time_s']:.2f} s wall, {m['real_time_factor']:.1f}x real time)"
        ) + "".join(f"\n  warning: {w}" for w in (m.get("warnings", []) if warnings else []))

    def __repr__(self) -> str:
        return f"<Result {self.name}: {self.controller}/{self.estimator}, {len(self.t)} samples>"


def json_default(o):
    """JSON form of the numpy scalars and arrays and paths in the metrics."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o)}")
