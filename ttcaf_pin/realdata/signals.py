"""What a log's signals are like, and the choices derived from it.

Everything here is read from the data (a :class:`~ttcaf_pin.realdata.log.Grid`):

* **Crossover frequency** ``f_cross``: the joints' acceleration spectrum
  ``(2 pi f)^4 S_q(f)`` falls with the motion's content and rises with the
  position noise (differentiated twice); its minimum is where the noise takes
  over (median over joints).
* **Signal band** ``f_signal``: the frequency below which 99 % of the
  acceleration's power (above that noise floor, up to ``f_cross``) lies;
  ``fit_cutoff_hz = min(2 f_signal, f_cross)`` is one candidate of the fit's
  zero-phase filter (:func:`ttcaf_pin.realdata.fit.calibrate_log` validates it
  against ``f_cross / 2^k`` on held-out motion): the filter should pass the
  motion and as little noise as it can, so that the regressor's noise does not
  bias the inertias.
* **Reference velocity**: the central difference of ``q`` through that
  zero-phase filter (no lag, no noise: only for measuring, not causal).
* **Noise and lag** of each causal velocity the estimator could use
  (:class:`VelocitySource`): the recorded ``v``, the backward difference of
  ``q``, and that difference through a 2nd-order low-pass at ``f_cross``;
  their lag (samples, the shift that best aligns them with the reference) and
  their error RMS against the reference (noise and lag together).
* **Noise** of ``q`` and ``tau``: RMS of what a zero-phase filter at
  ``f_cross`` removes; quantisation: the smallest step between samples.

The estimator's gain (:func:`observer_gain`): a momentum observer's residual
``r = K_O (M v - p_hat)`` passes the momentum's measurement error
``M (v - v_true)`` at gain ``K_O`` and the model's torque error through a
first-order low-pass; the gain is the one at which the two are equal on the
worst joint, ``K_O = min_j sigma_model,j / sigma_Mv,j`` (at most the sampled
default ``bandwidth / T``): a faster observer would only add noise on top of
what the model cannot explain anyway.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .log import Grid

__all__ = [
    "VELOCITY_SOURCES",
    "VelocitySource",
    "crossover_frequency",
    "signal_band",
    "zero_phase",
    "reference_velocity",
    "velocity_stats",
    "signal_stats",
    "mass_samples",
    "pin_q",
    "momentum_noise",
    "observer_gain",
]

#: Causal velocities the estimator can use.
VELOCITY_SOURCES = ("recorded", "difference", "filtered")


def _butter(fc: float, T: float):
    from scipy.signal import butter

    wn = min(max(2.0 * fc * T, 1e-6), 0.99)
    return butter(2, wn)


def zero_phase(x: np.ndarray, fc: float, T: float) -> np.ndarray:
    """2nd-order Butterworth at ``fc`` (Hz), forward and backward (no lag)."""
    from scipy.signal import filtfilt

    b, a = _butter(fc, T)
    pad = min(3 * max(len(a), len(b)), len(x) - 1)
    return filtfilt(b, a, x, axis=0, padlen=pad)


def crossover_frequency(grid: Grid) -> float:
    """Where the acceleration spectrum turns from motion to noise (Hz), see the module doc."""
    from scipy.signal import detrend, medfilt, welch

    fs = 1.0 / grid.T
    nper = int(min(len(grid), 2 ** round(math.log2(2.0 * fs))))
    f, P = welch(detrend(grid.q, axis=0), fs=fs, nperseg=nper, axis=0)
    acc = (2.0 * math.pi * f[:, None]) ** 4 * P
    sel = (f >= max(0.5, 2.0 * f[1])) & (f <= fs / 4.0)
    if np.count_nonzero(sel) < 3:
        return fs / 10.0
    fc = []
    for j in range(acc.shape[1]):
        a = medfilt(acc[sel, j], 9) if np.count_nonzero(sel) >= 9 else acc[sel, j]
        fc.append(float(f[sel][int(np.argmin(a))]))
    return float(np.median(fc))


def signal_band(grid: Grid, f_cross: float) -> float:
    """Frequency (Hz) below which 99 % of the motion's acceleration power lies."""
    from scipy.signal import detrend, welch

    fs = 1.0 / grid.T
    nper = int(min(len(grid), 2 ** round(math.log2(4.0 * fs))))
    f, P = welch(detrend(grid.q, axis=0), fs=fs, nperseg=nper, axis=0)
    acc = ((2.0 * math.pi * f[:, None]) ** 4 * P).sum(axis=1)
    sel = f <= f_cross
    a = acc[sel]
    floor = float(a[f[sel] >= 0.5 * f_cross].min()) if np.any(f[sel] >= 0.5 * f_cross) else 0.0
    c = np.cumsum(np.maximum(a - floor, 0.0))
    if c[-1] <= 0:
        return f_cross
    return float(f[sel][int(np.searchsorted(c, 0.99 * c[-1]))])


def reference_velocity(grid: Grid, fc: float) -> np.ndarray:
    """Central difference of the zero-phase filtered ``q`` (rad/s), not causal."""
    return np.gradient(zero_phase(grid.q, fc, grid.T), grid.T, axis=0)


class VelocitySource:
    """A causal joint velocity, sample by sample (the live loop and the replay use it).

    Modes: ``"recorded"`` (the robot's ``v``), ``"difference"`` (``(q_k -
    q_prev) / (n T)``, ``n`` the samples since the last one), ``"filtered"``
    (that difference through a 2nd-order Butterworth low-pass at ``cutoff`` Hz,
    stepped once per robot sample).
    """

    def __init__(self, mode: str, T: float, cutoff: float | None = None):
        if mode not in VELOCITY_SOURCES:
            from ..exceptions import ConfigurationError

            raise ConfigurationError(
                f"velocity source {mode!r} is not one of {', '.join(VELOCITY_SOURCES)}"
            )
        self.mode, self.T, self.cutoff = mode, float(T), cutoff
        self._q = None
        if mode == "filtered":
            b, a = _butter(float(cutoff), T)
            self._b, self._a = b / a[0], a / a[0]
        self._x = None  # direct form II transposed state (2, nv)

    def step(self, q: np.ndarray, v: np.ndarray, n: int = 1) -> np.ndarray:
        """The velocity at this sample; ``n`` robot samples since the previous call."""
        if self.mode == "recorded":
            return np.asarray(v, dtype=float)
        if self._q is None:
            self._q = np.array(q, dtype=float)
            d = np.asarray(v, dtype=float).copy()
            if self.mode == "filtered":  # start at rest in the filter's steady state
                b, a = self._b, self._a
                self._x = np.outer([b[1] + b[2] - a[1] - a[2], b[2] - a[2]], d)
            return d
        d = (np.asarray(q, dtype=float) - self._q) / (n * self.T)
        self._q[:] = q
        if self.mode == "difference":
            return d
        b, a, x = self._b, self._a, self._x
        for _ in range(max(1, int(n))):
            y = b[0] * d + x[0]
            x[0] = b[1] * d - a[1] * y + x[1]
            x[1] = b[2] * d - a[2] * y
        return y

    def describe(self) -> dict:
        out = {"velocity": self.mode}
        if self.mode == "filtered":
            out["velocity_cutoff_hz"] = self.cutoff
        return out


def _run_source(src: VelocitySource, grid: Grid) -> np.ndarray:
    """The source's causal output at every grid sample (filled ones held)."""
    out = np.zeros_like(grid.v)
    last = None
    n = 1
    for k in range(len(grid)):
        if grid.filled[k] and last is not None:
            out[k] = last
            n += 1
            continue
        last = src.step(grid.q[k], grid.v[k], n)
        out[k] = last
        n = 1
    return out


def best_lag(x: np.ndarray, ref: np.ndarray, use: np.ndarray, max_lag: int) -> tuple[float, float]:
    """Lag (samples, x(k) ~ ref(k - lag)) and error RMS at the best integer lag."""
    errs = []
    for L in range(max_lag + 1):
        e = x[L:] - ref[: len(ref) - L]
        u = use[L:] & use[: len(use) - L]
        errs.append(float(np.sqrt(np.mean(e[u] ** 2))) if u.any() else math.inf)
    i = int(np.argmin(errs))
    lag = float(i)
    if 0 < i < max_lag:  # parabola through the three errors^2
        y0, y1, y2 = (errs[i - 1] ** 2, errs[i] ** 2, errs[i + 1] ** 2)
        den = y0 - 2 * y1 + y2
        if den > 0:
            lag = i + 0.5 * (y0 - y2) / den
    return lag, errs[i]


def velocity_stats(grid: Grid, f_cross: float, f_fit: float) -> dict:
    """Lag and error of each causal velocity source against the reference (see module doc)."""
    ref = reference_velocity(grid, f_fit)
    use = ~grid.filled
    edge = int(min(len(grid) // 10, round(2.0 / (f_fit * grid.T))))
    use = use.copy()
    use[:edge] = False
    use[len(use) - edge :] = False
    max_lag = int(min(50, max(5, round(0.02 / grid.T))))
    out = {}
    for mode in VELOCITY_SOURCES:
        src = VelocitySource(mode, grid.T, f_cross if mode == "filtered" else None)
        vel = _run_source(src, grid)
        lag, _ = best_lag(vel, ref, use, max_lag)
        e = (vel - ref)[use]
        out[mode] = {
            "lag_ms": lag * grid.T * 1e3,
            "error_rms": float(np.sqrt(np.mean(e**2))),
            "error_rms_per_joint": np.sqrt(np.mean(e**2, axis=0)).tolist(),
            "_values": vel,
        }
    return {"reference": ref, "use": use, "sources": out}


def signal_stats(grid: Grid) -> dict:
    """Noise levels, lags, quantisation and the filter bands of a log (JSON-ready, plus arrays)."""
    f_cross = crossover_frequency(grid)
    f_sig = signal_band(grid, f_cross)
    f_fit = float(min(max(2.0 * f_sig, 0.5), f_cross))
    use = ~grid.filled
    q_noise = np.sqrt(np.mean((grid.q - zero_phase(grid.q, f_cross, grid.T))[use] ** 2, axis=0))
    tau_noise = np.sqrt(
        np.mean((grid.tau - zero_phase(grid.tau, f_cross, grid.T))[use] ** 2, axis=0)
    )
    vel = velocity_stats(grid, f_cross, f_fit)
    return {
        "crossover_hz": f_cross,
        "signal_band_hz": f_sig,
        "fit_cutoff_hz": f_fit,
        "q_noise_rad": q_noise.tolist(),
        "tau_noise_Nm": tau_noise.tolist(),
        "velocity": vel,
    }


def pin_q(robot, angles: np.ndarray) -> np.ndarray:
    """Pinocchio's ``q`` of a log's joint angles (they differ on continuous joints)."""
    return angles if robot.nq == robot.nv else robot.q_from_angles(angles)


def mass_samples(robot, grid: Grid, use: np.ndarray, n: int = 1000):
    """``(ks, M)``: a subsample of the usable samples and the mass matrices there."""
    ks = np.flatnonzero(use)
    ks = ks[:: max(1, ks.size // n)]
    m, d = robot.model, robot.model.createData()
    M = np.empty((ks.size, robot.nv, robot.nv))
    for i, k in enumerate(ks):
        M[i] = pin.crba(m, d, pin_q(robot, grid.q[k]))
    M = np.triu(M) + np.transpose(np.triu(M, 1), (0, 2, 1))  # symmetric whatever crba fills
    return ks, M


def momentum_noise(masses, vel: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Per joint RMS of ``M(q) (v - v_ref)`` (N m s) on the samples of :func:`mass_samples`."""
    ks, M = masses
    E = np.einsum("kij,kj->ki", M, vel[ks] - ref[ks])
    return np.sqrt(np.mean(E**2, axis=0))


def observer_gain(sigma_model, sigma_mv, T: float, bandwidth: float = 0.5) -> tuple[float, int]:
    """``K_O = min_j sigma_model,j / sigma_Mv,j`` (1/s), at most ``bandwidth / T``; and ``j``."""
    sm = np.asarray(sigma_model, dtype=float)
    sv = np.maximum(np.asarray(sigma_mv, dtype=float), 1e-300)
    ratio = sm / sv
    j = int(np.argmin(ratio))
    return float(min(ratio[j], bandwidth / T)), j
