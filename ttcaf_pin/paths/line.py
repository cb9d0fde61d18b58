"""The back-and-forth line, registry name ``"line"``: the paper's cosine law (m, s)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import ConfigurationError
from .base import Path

__all__ = ["CosinePath"]


def _vec3(x, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.size != 3 or not np.all(np.isfinite(a)):
        raise ConfigurationError(f"{what} must be 3 finite numbers, got {x!r}")
    return a


@dataclass(frozen=True)
class CosinePath(Path):
    """Back-and-forth path ``p(t) = start + (end - start)(1 - cos(2 pi t / period)) / 2`` (m).

    With the paper's ``start = (1.2, 0, 1)``, ``end = (1.2, 0, 0)``, ``period = 20 s``
    this is ``z = 0.5 cos(pi t / 10) + 0.5``. Registered as path ``"line"``.
    """

    name: ClassVar[str] = "line"
    start: np.ndarray
    end: np.ndarray
    period: float

    def __post_init__(self):
        object.__setattr__(self, "start", _vec3(self.start, "path start"))
        object.__setattr__(self, "end", _vec3(self.end, "path end"))
        if not (math.isfinite(self.period) and self.period > 0):
            raise ConfigurationError(f"path period must be > 0 s, got {self.period!r}")

    def position(self, t: float) -> np.ndarray:
        w = 2.0 * math.pi / self.period
        return self.start + (self.end - self.start) * (1.0 - math.cos(w * t)) / 2.0

    def velocity(self, t: float) -> np.ndarray:
        w = 2.0 * math.pi / self.period
        return (self.end - self.start) * (w * math.sin(w * t) / 2.0)

    def acceleration(self, t: float) -> np.ndarray:
        w = 2.0 * math.pi / self.period
        return (self.end - self.start) * (w * w * math.cos(w * t) / 2.0)

    def positions(self, ts: ArrayLike) -> np.ndarray:
        """:meth:`position` at every time of ``ts`` (s), as an ``(len(ts), 3)`` array (m)."""
        w = 2.0 * math.pi / self.period
        c = (1.0 - np.cos(w * np.asarray(ts, dtype=float)))[:, None]
        return self.start + (self.end - self.start) * c / 2.0

    def samples(self, ts: ArrayLike) -> np.ndarray:
        """``(p, p', p'')`` at every time of ``ts`` (s) in one array pass, ``(len(ts), 9)``
        (m, m/s, m/s^2): the three laws' own operations, elementwise (a subclass that
        changes a law evaluates them per time)."""
        if any(getattr(type(self), m) is not getattr(CosinePath, m)
               for m in ("position", "velocity", "acceleration")):  # fmt: skip
            return Path.samples(self, ts)
        ts = np.asarray(ts, dtype=float).reshape(-1)
        w = 2.0 * math.pi / self.period
        c, s = np.cos(w * ts)[:, None], np.sin(w * ts)[:, None]
        d = self.end - self.start
        out = np.empty((len(ts), 9))
        out[:, :3] = self.start + d * (1.0 - c) / 2.0
        out[:, 3:6] = d * (w * s / 2.0)
        out[:, 6:] = d * (w * w * c / 2.0)
        return out

    def params(self) -> dict:
        return {"start": self.start.tolist(), "end": self.end.tolist(), "period": self.period}
