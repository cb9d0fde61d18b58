"""Desired normal-force profiles ``f_d(t) >= 0`` (N, ``t`` in s).

- :class:`ForceProfile`: the sine ``offset + amplitude sin(2 pi frequency t)``
  (the paper's);
- :class:`PiecewiseLinearForce`: ``f_d`` through ``(times[i], values[i])``,
  linear in between, held at the first / last value outside (N);
- :class:`CallableForce`: any Python function ``f_d(t)`` (N); its rate and
  acceleration by central differences.

Every profile gives ``value``, ``rate``, ``accel``, ``values`` (vectorised),
``max`` and ``offset`` (the mean over the profile's span, the operating
point some engines linearise at).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import ConfigurationError

__all__ = ["ForceProfile", "PiecewiseLinearForce", "CallableForce"]


@dataclass(frozen=True)
class ForceProfile:
    """Desired normal force ``f_d(t) = offset + amplitude sin(2 pi frequency t)`` (N).

    The paper's comparison uses ``0.3 + 0.2 sin(2 pi t)``: ``frequency = 1`` Hz
    (the paper also prints ``sin(pi t)``, i.e. 0.5 Hz; one option away).
    """

    offset: float
    amplitude: float = 0.0
    frequency: float = 0.0

    def __post_init__(self):
        for k in ("offset", "amplitude", "frequency"):
            if not math.isfinite(getattr(self, k)):
                raise ConfigurationError(f"force {k} must be finite, got {getattr(self, k)!r}")
        if self.frequency < 0:
            raise ConfigurationError(f"force frequency must be >= 0 Hz, got {self.frequency}")
        if self.offset - abs(self.amplitude) < 0:
            raise ConfigurationError(
                f"desired force must stay >= 0 N (a contact cannot pull): offset {self.offset} "
                f"< |amplitude| {abs(self.amplitude)}"
            )

    @property
    def max(self) -> float:
        return self.offset + abs(self.amplitude)

    def value(self, t: float) -> float:
        return self.offset + self.amplitude * math.sin(2.0 * math.pi * self.frequency * t)

    def rate(self, t: float) -> float:
        w = 2.0 * math.pi * self.frequency
        return self.amplitude * w * math.cos(w * t)

    def accel(self, t: float) -> float:
        w = 2.0 * math.pi * self.frequency
        return -self.amplitude * w * w * math.sin(w * t)

    def values(self, ts: ArrayLike) -> np.ndarray:
        """:meth:`value` at every time of ``ts`` (s) (N)."""
        ts = np.asarray(ts, dtype=float)
        return self.offset + self.amplitude * np.sin(2.0 * math.pi * self.frequency * ts)


class PiecewiseLinearForce:
    """``f_d(t)`` piecewise linear through ``(times, values)``.

    Args:
        times: At least 2 strictly increasing times (s).
        values: As many forces (N), each >= 0 (a contact cannot pull).

    Raises:
        ConfigurationError: Lengths differ, fewer than 2 entries, times not
            strictly increasing, a negative or non-finite value.
    """

    name = "piecewise-linear"
    amplitude = 0.0
    frequency = 0.0

    def __init__(self, times: ArrayLike, values: ArrayLike):
        t = np.asarray(times, dtype=float).reshape(-1)
        v = np.asarray(values, dtype=float).reshape(-1)
        if t.size != v.size:
            raise ConfigurationError(
                f"force profile: times ({t.size}) and values ({v.size}) must have the same length"
            )
        if t.size < 2:
            raise ConfigurationError("force profile: need at least 2 times and values")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise ConfigurationError("force profile: times and values must be finite")
        if np.any(np.diff(t) <= 0.0):
            i = int(np.argmax(np.diff(t) <= 0.0))
            raise ConfigurationError(
                f"force profile: times must be strictly increasing, got {t[i]:g} then {t[i + 1]:g}"
            )
        if np.any(v < 0.0):
            raise ConfigurationError(
                f"force profile: values must be >= 0 N (a contact cannot pull), got {v.min():g}"
            )
        self.times, self.force_values = t, v
        self._slopes = np.diff(v) / np.diff(t)

    @property
    def max(self) -> float:
        return float(self.force_values.max())

    @property
    def offset(self) -> float:
        """Time-weighted mean of the profile over ``[times[0], times[-1]]`` (N)."""
        t, v = self.times, self.force_values
        return float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(t)) / (t[-1] - t[0]))

    def value(self, t: float) -> float:
        return float(np.interp(t, self.times, self.force_values))

    def rate(self, t: float) -> float:
        """Slope of the segment holding ``t`` (N/s); 0 outside (right-continuous)."""
        ts = self.times
        if t < ts[0] or t >= ts[-1]:
            return 0.0
        i = int(np.searchsorted(ts, t, side="right")) - 1
        return float(self._slopes[i])

    def accel(self, t: float) -> float:
        return 0.0

    def values(self, ts: ArrayLike) -> np.ndarray:
        return np.interp(np.asarray(ts, dtype=float), self.times, self.force_values)

    def params(self) -> dict:
        return {"times": self.times.tolist(), "values": self.force_values.tolist()}


class CallableForce:
    """``f_d(t) = fn(t)`` for any Python callable (N, clamped at 0).

    Args:
        fn: ``t (s) -> force (N)``.
        horizon: Span (s) sampled for :attr:`max` and :attr:`offset` (default 60 s).
        h: Step of the central differences of the rate and acceleration (s).
    """

    name = "callable"
    amplitude = 0.0
    frequency = 0.0

    def __init__(self, fn: Callable[[float], float], horizon: float = 60.0, h: float = 1e-4):
        if not callable(fn):
            raise ConfigurationError(f"force profile: {fn!r} is not callable")
        self.fn, self.h = fn, float(h)
        ts = np.linspace(0.0, float(horizon), 6001)
        vals = self.values(ts)
        if not np.all(np.isfinite(vals)):
            raise ConfigurationError("force profile: the function returns a non-finite force")
        self._max, self._mean = float(vals.max()), float(vals.mean())

    @property
    def max(self) -> float:
        return self._max

    @property
    def offset(self) -> float:
        return self._mean

    def value(self, t: float) -> float:
        return max(0.0, float(self.fn(t)))

    def rate(self, t: float) -> float:
        h = self.h
        return (self.value(t + h) - self.value(t - h)) / (2 * h)

    def accel(self, t: float) -> float:
        h = self.h
        return (self.value(t + h) - 2 * self.value(t) + self.value(t - h)) / (h * h)

    def values(self, ts: ArrayLike) -> np.ndarray:
        return np.array([self.value(float(t)) for t in np.asarray(ts, dtype=float).reshape(-1)])

    def params(self) -> dict:
        return {"fn": getattr(self.fn, "__qualname__", repr(self.fn))}


def _finite(x) -> bool:
    return math.isfinite(float(x))
