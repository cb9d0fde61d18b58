"""The momentum observer's gain in a simulated run, from the noise of the signals it receives.

``ttcaf-pin estimate`` and ``calibrate`` choose the observer's gain from a log
(:func:`~ttcaf_pin.realdata.replay.probe_defaults`): the gain at which the
momentum noise it passes, ``K_O sigma_Mv``, equals the error it has anyway
(:func:`~ttcaf_pin.realdata.signals.observer_gain`). A simulated run with
``[simulation] measurement = "realistic"`` does the same, as a robot would, on
what its controller receives:

* **The probe.** The observer starts at the sampled default ``bandwidth / T``
  and keeps the first :func:`probe_seconds` of the ``(q, v)`` it is given. Its
  velocity's error is measured against the centred difference of the measured
  ``q`` (:func:`central_velocity`: no lag, half the quantisation noise of a
  causal difference) on the fresh samples whose neighbours are fresh too (a
  stale sample repeats the previous one), after the probe's first tenth (the
  contact's onset: the run starts on the surface): its RMS and lag (noise and
  lag together, as on a log), the momentum noise ``M (v - v_ref)`` per joint
  (:func:`~ttcaf_pin.realdata.signals.momentum_noise`) and ``sigma_F``, the RMS
  of the force it makes through the observer's map, ``(J J^T + lambda I)^-1 J M
  (v - v_ref)`` (N s, :func:`force_noise`). Not the log's zero-phase reference
  at the spectral crossover: a closed loop's own motion is broadband (the arm
  answers the noise through the feedback; the UR10's wrist moves 0.03 rad/s RMS
  above 1 Hz), the crossover falls to about 1 Hz and that motion would count as
  noise (``sigma_F`` six times what the velocity's error against the plant's
  true one gives).
* **The error it has anyway.** On a log (free motion) that is the model's torque
  error, ``sigma_model``, and the external torque is zero. In a contact task the
  force changes, and a first-order observer lags it by ``f_dot / K_O``; its
  model is not measured (the run has no free-motion stretch: it starts on the
  surface; a ``[plant]`` error is the plant's, the controller is not told), so
  the error it has anyway is that lag. The gain at which the noise equals it,
  ``K_O sigma_F = f_dot / K_O``, is ``K_O = sqrt(f_dot / sigma_F)``: the log's rule
  ``observer_gain(sigma, sigma_F, T)`` with ``sigma = f_dot / K_O = sqrt(f_dot
  sigma_F)``, at most ``bandwidth / T`` (:func:`run_gain`). ``f_dot`` is the RMS
  rate of the task's desired force over the run (N/s, :func:`force_rate`): the
  controller knows it. (The log's rule on such a run's own free motion, the
  model exact: ``K_O`` of 1-2 1/s, an estimate lagging the force by seconds.)
* **The switch.** At the probe's end the gain becomes ``K_O``, the residual kept
  continuous (``p_hat = M v - r / K_O``); the choice and what it was measured
  from are in ``metrics.json`` under ``tuning.estimator.gain_choice``.

A gain the scenario sets, another estimator, and ``measurement = "exact"``
are left alone (:func:`probed_estimator`).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..estimation.momentum import MomentumObserver
from .log import MIN_ROWS, quantum
from .replay import PROBE_SECONDS
from .signals import best_lag, momentum_noise, observer_gain

__all__ = [
    "ProbedMomentum",
    "central_velocity",
    "force_noise",
    "force_rate",
    "hold_seconds",
    "probe_choice",
    "probe_masses",
    "probe_seconds",
    "probed_estimator",
    "probes",
    "run_gain",
]


def probe_seconds(duration: float) -> float:
    """The probe's length (s): :data:`PROBE_SECONDS` (the log's), at most a quarter of the
    run (the default metrics window is its second half)."""
    return float(min(PROBE_SECONDS, 0.25 * duration))


def hold_seconds(duration: float) -> float:
    """The probe's length (s) in a run with an approach phase, where the arm holds still at
    the start meanwhile (:class:`~ttcaf_pin.task.approach.ApproachReference` ``hold``):
    :data:`PROBE_SECONDS`, at most a tenth of the run (the approach, the ramp and the
    tracking's first half still fit before the default metrics window)."""
    return float(min(PROBE_SECONDS, 0.1 * duration))


def probes(measurement: str, estimator_type: str | None, estimator_keys: dict) -> bool:
    """Whether a scenario's momentum observer will be a :class:`ProbedMomentum` (realistic
    measurements, the momentum observer, no ``gain`` in the file), before it is built."""
    return (
        measurement == "realistic"
        and estimator_type == "momentum"
        and ("gain" not in estimator_keys)
    )


def force_rate(task, duration: float, samples: int = 2001) -> float:
    """RMS of ``|d f_d / dt|`` (N/s) over ``[0, duration]``, ``f_d`` the task's desired force."""
    ts = np.linspace(0.0, float(duration), samples)
    fd = np.array([np.asarray(task.desired_force(t), dtype=float) for t in ts])
    rate = np.diff(fd, axis=0) / np.diff(ts)[:, None]
    return float(np.sqrt(np.mean(np.sum(rate**2, axis=1))))


def probe_masses(robot, qs: np.ndarray, use: np.ndarray, n: int = 1000):
    """``(ks, M, J)``: a subsample of the usable rows of ``qs`` (Pinocchio ``q``), the mass
    matrices and the contact Jacobians there (as :func:`~ttcaf_pin.realdata.signals.mass_samples`
    on a log's grid)."""
    ks = np.flatnonzero(use)
    ks = ks[:: max(1, ks.size // n)]
    m, d = robot.model, robot.model.createData()
    M = np.empty((ks.size, robot.nv, robot.nv))
    J = np.empty((ks.size, 3, robot.nv))
    for i, k in enumerate(ks):
        M[i] = pin.crba(m, d, qs[k])
        J[i] = robot.frame_jacobian(qs[k])
    M = np.triu(M) + np.transpose(np.triu(M, 1), (0, 2, 1))  # symmetric whatever crba fills
    return ks, M, J


def force_noise(masses, vel: np.ndarray, ref: np.ndarray, damping: float) -> float:
    """RMS (N s) of ``(J J^T + damping I)^-1 J M (v - v_ref)`` on the samples of
    :func:`probe_masses`: the momentum noise as the observer's force estimate maps it."""
    ks, M, J = masses
    E = np.einsum("kij,kj->ki", M, vel[ks] - ref[ks])
    A = np.einsum("kij,klj->kil", J, J) + damping * np.eye(3)
    F = np.linalg.solve(A, np.einsum("kij,kj->ki", J, E)[..., None])[..., 0]
    return float(np.sqrt(np.mean(np.sum(F**2, axis=1))))


def central_velocity(robot, qs: np.ndarray, T: float) -> np.ndarray:
    """``(q_k+1 - q_k-1) / 2T`` (rad/s, :meth:`Robot.difference`), the ends one-sided: no lag."""
    n = len(qs)
    out = np.zeros((n, robot.nv))
    for k in range(n):
        a, b = max(k - 1, 0), min(k + 1, n - 1)
        if b > a:
            out[k] = robot.difference(qs[a], qs[b]) / ((b - a) * T)
    return out


def run_gain(sigma_f: float, rate: float, T: float, bandwidth: float = 0.5) -> float:
    """``K_O = sqrt(rate / sigma_f)`` (1/s), at most ``bandwidth / T``, by the log's
    :func:`~ttcaf_pin.realdata.signals.observer_gain` (see the module doc)."""
    return observer_gain([math.sqrt(rate * sigma_f)], [sigma_f], T, bandwidth)[0]


class ProbedMomentum(MomentumObserver):
    """The momentum observer at ``bandwidth / T`` for a probe of ``probe`` seconds, then at
    the gain derived from what it received (module doc); ``rate``: the task's force rate."""

    def __init__(self, rate: float, probe: float, bandwidth: float = 0.5, damping: float = 1e-6):
        super().__init__(None, bandwidth, damping)
        self.rate, self.probe = float(rate), float(probe)
        self.gain_choice: dict | None = None
        self.on_switch: list = []  # called with the new gain (1/s) at the switch

    def reset(self, robot, plane, dt, q, v, hints=None) -> None:
        super().reset(robot, plane, dt, q, v, hints)
        n = int(round(self.probe / self.dt))
        self._n, self._k = n, 0
        self._t = np.zeros(n)
        self._q = np.zeros((n, robot.nq))
        self._v = np.zeros((n, robot.nv))
        self.gain_choice = None

    def update(self, t, terms, v, r, tau_prev, f_measured):
        f = super().update(t, terms, v, r, tau_prev, f_measured)
        k = self._k
        if k < self._n:
            self._t[k], self._q[k], self._v[k] = t, terms.q, v
            self._k = k + 1
            if self._k == self._n:
                self._switch(terms, v)
        return f

    #: :meth:`update` is the observer's plus the probe, which ``simulate``'s compiled loop
    #: records itself (:meth:`native_probe_end`; ``ttcaf_pin.control.native_estimators``).
    NATIVE_PROBE_UPDATE = update

    @property
    def probe_samples(self) -> int:
        """The probe's length in samples (after :meth:`reset`)."""
        return self._n

    @property
    def probe_ended(self) -> bool:
        """Whether the probe has its samples (the gain was chosen, or the default kept)."""
        return self._k >= self._n

    def _choose(self, t, q, v) -> float | None:
        """The probe's choice (:attr:`gain_choice`); the new gain (1/s, set) or ``None``."""
        choice = probe_choice(self.robot, t, q, v, self.dt,
                              self.rate, self.bandwidth, self.damping)  # fmt: skip
        self.gain_choice = choice
        K = choice.get("gain")
        if K is None or not (0.0 < K * self.dt < 2.0):
            return None
        self.gain = float(K)
        return self.gain

    def _switch(self, terms, v) -> None:
        """The gain from the probe; ``p_hat`` so that the residual stays what it was."""
        if self._choose(self._t, self._q, self._v) is None:
            return
        self._p_hat[:] = terms.M @ v - self.residual / self.gain
        for call in self.on_switch:
            call(self.gain)
        self._q = self._v = None  # (the probe's arrays are no longer needed)

    def native_probe_end(self, t: np.ndarray, q: np.ndarray, v: np.ndarray) -> float | None:
        """The probe's end on ``simulate``'s compiled loop, which recorded its samples
        ``t`` (s), ``q`` (Pinocchio ``q``, n x nq) and ``v`` (rad/s, n x nv): the choice as
        :meth:`update` makes it, the ``on_switch`` calls; returns the new gain (1/s), or
        ``None`` when the default is kept. (The compiled loop sets ``p_hat`` itself.)"""
        self._t[:], self._q[:], self._v[:] = t, q, v
        self._k = self._n
        K = self._choose(self._t, self._q, self._v)
        if K is not None:
            for call in self.on_switch:
                call(self.gain)
            self._q = self._v = None
        return K

    def tuned(self) -> dict:
        out = super().tuned()
        if self.gain_choice is not None:
            out["gain_rule"] = self.gain_choice["rule"]
            out["gain_choice"] = self.gain_choice
        else:
            out["gain_rule"] = f"bandwidth / T until the probe ends at {self.probe:.3g} s"
        return out


def probe_choice(robot, t, q, v, T, rate, bandwidth=0.5, damping=1e-6) -> dict:
    """What the probe measured and the gain it gives (JSON-ready; ``gain`` None: the
    default kept, ``reason`` says why). ``t, q, v``: the observer's samples (Pinocchio ``q``)."""
    n = len(t)
    out: dict = {"default_gain": bandwidth / T, "probe_s": float(n * T), "force_rate_N_s": rate}
    kept = {"gain": None, "rule": "bandwidth / T"}
    if n < MIN_ROWS:
        return {**out, **kept, "reason": f"probe of {n} samples (at least {MIN_ROWS})"}
    # a stale sample repeats the previous one (a control loop cannot tell stale from lost)
    fresh = np.ones(n, dtype=bool)
    fresh[1:] = ~(np.all(q[1:] == q[:-1], axis=1) & np.all(v[1:] == v[:-1], axis=1))
    use = fresh.copy()
    use[1:-1] &= fresh[:-2] & fresh[2:]  # both neighbours fresh: a centred difference
    use[[0, -1]] = False
    use[: n // 10] = False  # the contact's onset (the run starts on the surface)
    if np.count_nonzero(use) < MIN_ROWS:
        return {**out, **kept, "reason": f"{int(use.sum())} usable samples (at least {MIN_ROWS})"}
    ref = central_velocity(robot, q, T)
    max_lag = int(min(50, max(5, round(0.02 / T))))
    lag, _ = best_lag(v, ref, use, max_lag)
    err = (v - ref)[use]
    masses = probe_masses(robot, q, use)
    smv = momentum_noise(masses[:2], v, ref)
    sigma_f = force_noise(masses, v, ref, damping)
    out.update(
        {
            "samples_used": int(use.sum()),
            "stale_samples": int(np.count_nonzero(~fresh)),
            "q_quantum_rad": quantum(robot.angles_from_qs(q)),
            "velocity_lag_ms": lag * T * 1e3,
            "velocity_noise_rad_s": float(np.sqrt(np.mean(err**2))),
            "velocity_noise_rad_s_per_joint": np.sqrt(np.mean(err**2, axis=0)).tolist(),
            "momentum_noise_Nms": smv.tolist(),
            "force_noise_Ns": sigma_f,
            "model_residual_Nm": None,  # not measured: the run starts on the surface
        }
    )
    if not rate > 0.0:
        why = "the desired force is constant: no lag to balance the noise with"
        return {**out, **kept, "reason": why}
    K = run_gain(sigma_f, rate, T, bandwidth)
    out["gain"] = K
    out["rule"] = (
        f"sqrt(f_dot / sigma_F) on the first {out['probe_s']:.3g} s (at most {bandwidth:g} / T)"
    )
    out["predicted_error_N"] = math.hypot(K * sigma_f, rate / K)
    return out


def probed_estimator(estimator, measurement: str, task, duration: float):
    """The hook where a scenario builds its estimator: a :class:`ProbedMomentum` in place of a
    momentum observer whose gain the scenario did not set, in a run with realistic
    measurements; ``estimator`` itself otherwise."""
    if measurement != "realistic" or type(estimator) is not MomentumObserver:
        return estimator
    if estimator.gain_given is not None:
        return estimator
    probe = probe_seconds(duration)
    if getattr(task, "hold", 0.0) > 0.0:  # an approach holding still for the probe
        probe, task = task.hold, task.track  # its desired force is 0 until the contact
    return ProbedMomentum(force_rate(task, duration), probe,
                          estimator.bandwidth, estimator.damping)  # fmt: skip
