"""Estimators that use no model: a force sensor (``"sensor"``) and no estimate (``"none"``).

:class:`SensorEstimator` reads the measured force (noisy, biased, low-passed);
:class:`NoEstimator` always returns zero (the paper's Fig. 5 case).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ..exceptions import ConfigurationError
from ..validate import nonnegative, positive, vector3
from .base import ForceEstimator, register_estimator

__all__ = ["SensorEstimator", "NoEstimator"]


@register_estimator
class SensorEstimator(ForceEstimator):
    """A force sensor: ``f_hat = lowpass(f_measured + bias + noise)``.

    ``noise`` is seeded Gaussian, ``N(0, noise_std^2)`` per axis per sample
    (re-seeded at every :meth:`reset`, so runs are reproducible). The
    optional first-order low-pass of cut-off ``f_c`` is discretised exactly
    at the control period for an input held over each period and sampled at
    its end: ``y_k = a y_{k-1} + (1 - a) u_k``, ``a = exp(-2 pi f_c dt)`` (a
    step input gives exactly ``1 - exp(-2 pi f_c t_k)`` at the samples). The
    filter starts at the first sample's value (no start-up transient).

    Args:
        noise_std: Standard deviation of the noise (>= 0), N.
        bias: Constant offset (3,), N, world axes.
        cutoff_hz: Low-pass cut-off (> 0), Hz; ``None`` for no filter.
        seed: Seed of the noise.

    Raises (at :meth:`update`):
        ConfigurationError: No measurement given (``f_measured`` is ``None``).

    Attributes:
        started: ``False`` from :meth:`reset` until the first :meth:`update` (whose
            value the filter then starts at), ``True`` after it or a :meth:`set_state`
            with a low-pass on. Carried state: the compiled step reads and writes it.
    """

    name: ClassVar[str] = "sensor"
    needs_measurement: ClassVar[bool] = True

    def __init__(
        self,
        noise_std: float = 0.0,
        bias=(0.0, 0.0, 0.0),
        cutoff_hz: float | None = None,
        seed: int = 0,
    ):
        super().__init__()
        own = "sensor estimator"
        self.noise_std = nonnegative(own, "noise_std", noise_std)
        self.bias = vector3(own, "bias", bias)
        self.cutoff_hz = None if cutoff_hz is None else positive(own, "cutoff_hz", cutoff_hz)
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise ConfigurationError(f"{own}: seed must be an integer, got {seed!r}")
        self.seed = int(seed)
        self._rng = np.random.default_rng(self.seed)
        self._a = 0.0
        self.started = False
        self._u = np.zeros(3)

    def reset(self, robot, plane, dt, q, v, hints=None) -> None:
        super().reset(robot, plane, dt, q, v, hints)
        self._rng = np.random.default_rng(self.seed)
        self._a = (
            0.0 if self.cutoff_hz is None else math.exp(-2.0 * math.pi * self.cutoff_hz * self.dt)
        )
        self.started = False

    def update(self, t, terms, v, r, tau_prev, f_measured):
        if f_measured is None:
            raise ConfigurationError(
                "sensor estimator needs the measured contact force, but f_measured is None "
                "(the simulation passes it to estimators with needs_measurement = True)"
            )
        u = self._u
        np.add(f_measured, self.bias, out=u)
        if self.noise_std > 0.0:
            u += self._rng.normal(0.0, self.noise_std, 3)
        if not self.started or self._a == 0.0:
            self.f_hat[:] = u
            self.started = True
        else:
            a = self._a
            self.f_hat *= a
            self.f_hat += (1.0 - a) * u
        return self.f_hat

    def get_state(self) -> np.ndarray:
        """The filtered output ``f_hat`` (3) when a low-pass is on, else nothing."""
        return self.f_hat.copy() if self._a > 0.0 else np.zeros(0)

    def set_state(self, x) -> None:
        if self._a > 0.0:
            self.f_hat[:] = x
            self.started = True

    def params(self) -> dict:
        return {
            "noise_std": self.noise_std,
            "bias": self.bias.tolist(),
            "cutoff_hz": self.cutoff_hz,
            "seed": self.seed,
        }


# ----------------------------------------------------------------------- none
@register_estimator
class NoEstimator(ForceEstimator):
    """No force information: ``f_hat = 0`` always (the paper's Fig. 5 case)."""

    name: ClassVar[str] = "none"

    def update(self, t, terms, v, r, tau_prev, f_measured):
        self.f_hat[:] = 0.0
        return self.f_hat
