"""The path family: a point moving in space over time.

A :class:`Path` gives ``position(t)``, ``velocity(t)`` and ``acceleration(t)``
(m, m/s, m/s^2, world axes, ``t`` in s) and ``positions(ts)``, ``samples(ts)``
for many times at once. The task reference projects each path point onto the contact
surface (its closest point), so a path need only lie near the surface.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["Path"]


class Path(ABC):
    """A path ``p(t)`` (m). Subclasses set ``name`` and implement the three laws."""

    #: Registry name (``"line"``, ``"circle"``, ``"waypoints"``).
    name: ClassVar[str] = ""

    @abstractmethod
    def position(self, t: float) -> np.ndarray:
        """``p(t)`` (3,), m."""

    @abstractmethod
    def velocity(self, t: float) -> np.ndarray:
        """``p'(t)`` (3,), m/s."""

    @abstractmethod
    def acceleration(self, t: float) -> np.ndarray:
        """``p''(t)`` (3,), m/s^2."""

    def positions(self, ts: ArrayLike) -> np.ndarray:
        """:meth:`position` at every time of ``ts`` (s), ``(len(ts), 3)`` (m)."""
        ts = np.asarray(ts, dtype=float).reshape(-1)
        return np.array([self.position(float(t)) for t in ts]).reshape(-1, 3)

    def samples(self, ts: ArrayLike) -> np.ndarray:
        """``(p, p', p'')`` at every time of ``ts`` (s), one ``(len(ts), 9)`` array (m,
        m/s, m/s^2): the three laws per time (a path may do it in one array pass)."""
        ts = np.asarray(ts, dtype=float).reshape(-1)
        out = np.empty((len(ts), 9))
        for i, t in enumerate(ts.tolist()):
            out[i, :3] = self.position(t)
            out[i, 3:6] = self.velocity(t)
            out[i, 6:] = self.acceleration(t)
        return out

    def max_speed(self, duration: float, samples: int = 2001) -> float:
        """Largest ``|p'(t)|`` on ``[0, duration]`` (m/s), sampled."""
        ts = np.linspace(0.0, float(duration), samples)
        return float(max(np.linalg.norm(self.velocity(float(t))) for t in ts))
