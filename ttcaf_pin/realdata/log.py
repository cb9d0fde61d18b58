"""Recorded robot logs: loading, checking, and the robot's own sample grid.

A log is an ``.npz`` (or a ``.csv`` with a header) holding, one row per
sample: ``t`` (s, the host's time stamps), ``q`` (rad), ``v`` (rad/s) and
``tau`` (N m, measured link-side joint torques, gravity included). In a CSV
the joint columns are ``q1 .. qn`` (or ``q0 ..``, ``q_1``, ``q[1]``), the same
for ``v`` and ``tau``.

Real logs are not on a clean grid. The host's stamps jitter (a PC logging a
1 kHz robot steps 0.7-8.8 ms), some rows repeat the previous robot sample,
others are lost. :func:`robot_grid` rebuilds the robot's grid:

* the period ``T``: first the median positive stamp step, then the stamps'
  mean rate over the rebuilt samples (the robot's clock, not the host's);
* a row identical to the previous one in ``q`` and ``v`` is a repeat and is
  dropped (its ``tau`` may have been refreshed: the first is kept);
* the number of robot samples between two rows is read from the motion:
  ``n = (dq . v_mid) / (T |v_mid|^2)`` (``v_mid`` the mean recorded velocity of
  the two rows), an integer up to noise; where the arm barely moves (less than
  ``MOVE_QUANTA`` position quanta per sample) or ``n`` is not near an integer,
  from the stamps, ``max(1, round(dt / T))``; a lag of the recorded velocity
  is compensated first (the row shift of ``v`` that best explains ``dq``);
* the missing samples are filled by linear interpolation and marked
  (``filled``): the fit leaves them out, the causal estimator integrates over
  the gap with the last sample held.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..exceptions import ConfigurationError

__all__ = ["LogError", "RobotLog", "Grid", "load_log", "robot_grid", "FIELDS", "MIN_ROWS"]

#: The fields a log must hold.
FIELDS = ("t", "q", "v", "tau")
#: Fewest rows of a usable log.
MIN_ROWS = 100
#: Motion per sample (in position quanta) above which the step is read from the motion.
MOVE_QUANTA = 20.0
#: Largest distance of the motion's step count from an integer to trust it.
STEP_TOLERANCE = 0.3
#: Largest lag (rows) of the recorded velocity the grid rebuild compensates.
MAX_SHIFT = 20


class LogError(ConfigurationError):
    """A log file is unusable; the message names the file and the problem."""


@dataclass
class RobotLog:
    """A loaded, checked log (rows as recorded)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    path: str = ""

    @property
    def nv(self) -> int:
        return self.q.shape[1]

    def select(self, mask) -> RobotLog:
        """The rows where ``mask`` is true (e.g. ``log.t < 10.49``)."""
        m = np.asarray(mask, dtype=bool)
        return RobotLog(self.t[m], self.q[m], self.v[m], self.tau[m], self.path)


@dataclass
class Grid:
    """A log on the robot's own sample grid (see the module doc).

    Attributes:
        T: Sample period (s).
        t: Grid times (s), ``t[0]`` the first row's stamp, then ``+ T`` per sample.
        q, v, tau: Signals on the grid (filled samples interpolated).
        filled: True where no row of the log holds the sample.
        stamps: The host's stamp of each grid sample (interpolated where filled).
        stats: Repeats, skips, jitter (JSON-ready).
    """

    T: float
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    filled: np.ndarray
    stamps: np.ndarray
    stats: dict = field(default_factory=dict)

    @property
    def nv(self) -> int:
        return self.q.shape[1]

    def __len__(self) -> int:
        return len(self.t)


def _csv(path: Path) -> dict:
    try:
        with path.open() as fh:
            header = fh.readline()
        names = [h.strip().strip('"') for h in header.replace(";", ",").split(",")]
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise LogError(f"{path}: cannot read the CSV log ({exc})") from None
    if data.shape[1] != len(names):
        raise LogError(f"{path}: the header has {len(names)} columns, the rows {data.shape[1]}")
    cols: dict[str, list[tuple[int, int]]] = {}
    out = {}
    for c, name in enumerate(names):
        if name == "t":
            out["t"] = data[:, c]
            continue
        m = re.fullmatch(r"(q|v|tau)[_\[]?(\d+)\]?", name)
        if m:
            cols.setdefault(m.group(1), []).append((int(m.group(2)), c))
    for k, lst in cols.items():
        out[k] = data[:, [c for _, c in sorted(lst)]]
    return out


def load_log(path, nv: int | None = None) -> RobotLog:
    """Read and check a log (see the module doc); ``nv``: the robot's joint count.

    Raises:
        LogError: Missing file or field, wrong shapes, non-finite rows,
            stamps that go back, fewer than :data:`MIN_ROWS` rows.
    """
    p = Path(path)
    if not p.is_file():
        raise LogError(f"{p}: no such log file")
    if p.suffix.lower() == ".csv":
        raw = _csv(p)
    else:
        try:
            with np.load(p, allow_pickle=False) as z:
                raw = {k: np.asarray(z[k], dtype=float) for k in z.files if k in FIELDS}
        except (OSError, ValueError) as exc:
            raise LogError(f"{p}: cannot read the log as .npz ({exc})") from None
    missing = [k for k in FIELDS if k not in raw]
    if missing:
        raise LogError(f"{p}: missing field(s) {', '.join(missing)} (a log holds t, q, v, tau)")
    t = np.asarray(raw["t"], dtype=float).reshape(-1)
    n = t.size
    arr = {}
    for k in ("q", "v", "tau"):
        a = np.asarray(raw[k], dtype=float)
        if a.ndim == 1:
            a = a.reshape(-1, 1)
        if a.ndim != 2 or a.shape[0] != n:
            raise LogError(f"{p}: field {k!r} has shape {a.shape}, expected ({n}, joints) like t")
        arr[k] = a
    nj = arr["q"].shape[1]
    for k in ("v", "tau"):
        if arr[k].shape[1] != nj:
            raise LogError(f"{p}: field {k!r} has {arr[k].shape[1]} joints, q has {nj}")
    if nv is not None and nj != nv:
        raise LogError(f"{p}: the log has {nj} joints, the robot {nv}")
    stacked = np.column_stack([t, arr["q"], arr["v"], arr["tau"]])
    bad = ~np.all(np.isfinite(stacked), axis=1)
    if bad.any():
        raise LogError(
            f"{p}: {int(bad.sum())} row(s) with NaN or inf values "
            f"(first: row {int(np.argmax(bad))})"
        )
    if n < MIN_ROWS:
        raise LogError(f"{p}: too short, {n} rows (at least {MIN_ROWS})")
    if np.any(np.diff(t) < 0):
        k = int(np.argmax(np.diff(t) < 0)) + 1
        raise LogError(f"{p}: time stamps go back at row {k} (t = {t[k]:g} s after {t[k - 1]:g} s)")
    if not t[-1] > t[0]:
        raise LogError(f"{p}: the time stamps do not advance")
    return RobotLog(t, arr["q"], arr["v"], arr["tau"], str(p))


def quantum(x: np.ndarray) -> float:
    """Median over columns of the smallest non-zero step between rows (0 if none)."""
    d = np.abs(np.diff(x, axis=0))
    qs = [float(c[c > 0].min()) for c in d.T if np.any(c > 0)]
    return float(np.median(qs)) if qs else 0.0


def robot_grid(log: RobotLog) -> Grid:
    """Rebuild the robot's sample grid from a log (see the module doc)."""
    t, q, v, tau = log.t, log.q, log.v, log.tau
    dt = np.diff(t)
    pos = dt[dt > 0]
    if pos.size == 0:
        raise LogError(f"{log.path}: the time stamps do not advance")
    T = float(np.median(pos))
    step, repeat, trusted = _steps(t, q, v, tau, T)
    # the recorded velocity's lag (rows): the shift of v that best explains the motion
    dq = np.diff(q, axis=0)
    best, shift = math.inf, 0
    for s in range(min(MAX_SHIFT, len(t) // 10) + 1):
        e = dq[trusted] - step[trusted, None] * T * _vmid(v, s)[trusted]
        err = float(np.sum(e * e))
        if err < best:
            best, shift = err, s
    # the robot's clock: the stamps' rate over the whole log (the median step is the host's)
    step, repeat, trusted = _steps(t, q, v, tau, T, shift)
    idx_end = float(step.sum())
    if idx_end > 0:
        T = float((t[-1] - t[0]) / idx_end)
        step, repeat, trusted = _steps(t, q, v, tau, T, shift)
    return _grid(log, T, step, repeat, trusted, pos, shift)


def _vmid(v: np.ndarray, shift: int) -> np.ndarray:
    """Mean recorded velocity of consecutive rows, taken ``shift`` rows later (lag)."""
    if shift:
        v = np.vstack([v[shift:], np.repeat(v[-1:], shift, axis=0)])
    return 0.5 * (v[1:] + v[:-1])


def _steps(t, q, v, tau, T, shift=0):
    """Robot samples between rows: from the motion where it is clear, else from the stamps."""
    dt = np.diff(t)
    dq = np.diff(q, axis=0)
    repeat = np.all(dq == 0, axis=1) & np.all(np.diff(v, axis=0) == 0, axis=1)
    vm = _vmid(v, shift)
    num = np.einsum("ij,ij->i", dq, vm)
    den = np.einsum("ij,ij->i", vm, vm) * T
    n_mot = np.divide(num, den, out=np.zeros_like(num), where=den > 0)
    q_res = max(quantum(q), 1e-12)
    moving = np.sqrt(den * T) > MOVE_QUANTA * q_res
    trusted = moving & (np.abs(n_mot - np.round(n_mot)) < STEP_TOLERANCE) & (n_mot > 0.5)
    n_clock = np.maximum(1.0, np.round(dt / T))
    step = np.where(trusted, np.round(n_mot), n_clock)
    step = np.where(repeat, 0, step).astype(np.int64)
    return step, repeat, trusted


def _grid(log, T, step, repeat, trusted, pos, shift):
    t, q, v, tau = log.t, log.q, log.v, log.tau
    keep = np.concatenate([[True], step > 0])
    idx = np.concatenate([[0], np.cumsum(step)])[keep]
    N = int(idx[-1]) + 1
    grid_idx = np.arange(N)

    def fill(x):
        return np.column_stack([np.interp(grid_idx, idx, x[keep][:, j]) for j in range(x.shape[1])])

    filled = np.ones(N, dtype=bool)
    filled[idx] = False
    stamps = np.interp(grid_idx, idx, t[keep])
    lat = t[keep] - t[0] - idx * T  # host delay relative to the robot's clock
    lat = lat - lat.min()
    steps = step[step > 0]
    gaps = steps[steps > 1]
    stats = {
        "rows": int(t.size),
        "samples": N,
        "period_s": T,
        "repeated_rows": int(np.count_nonzero(repeat)),
        "skipped_samples": int(np.count_nonzero(filled)),
        "gaps_single": int(np.count_nonzero(gaps == 2)),
        "gaps_longer": int(np.count_nonzero(gaps > 2)),
        "longest_gap_samples": int(gaps.max() - 1) if gaps.size else 0,
        "velocity_lag_rows": int(shift),
        "steps_from_motion": int(np.count_nonzero(trusted & ~repeat)),
        "steps_from_stamps": int(np.count_nonzero(~trusted & ~repeat)),
        "stamp_step_ms": [
            float(pos.min() * 1e3),
            float(np.median(pos) * 1e3),
            float(pos.max() * 1e3),
        ],
        "stamp_delay_ms_p50": float(np.median(lat) * 1e3),
        "stamp_delay_ms_p99": float(np.percentile(lat, 99) * 1e3),
        "q_quantum": quantum(q),
        "tau_quantum": quantum(tau),
    }
    if not (math.isfinite(T) and T > 0):
        raise LogError(f"{log.path}: no sample period could be read from the stamps")
    return Grid(T, t[0] + grid_idx * T, fill(q), fill(v), fill(tau), filled, stamps, stats)
