"""A realistic measurement model: what a robot's sensors and logger really give.

Defaults are numbers measured on a public recording of a real Franka Emika
Panda in free motion at 1 kHz (Gaz et al., RA-L 2019), not the data:

=====================  ==========================  ===============================
effect                 default                     measured on the recording
=====================  ==========================  ===============================
velocity lag           ``velocity_lag = 0.005`` s  recorded ``v`` lags ``dq/dt`` 4.9-5.0 ms
velocity noise         ``velocity_noise = 0.012``  0.011-0.014 rad/s RMS per joint
position quantisation  ``q_quantum = 1e-6`` rad    smallest step of ``q`` 1e-6 rad
repeated samples       ``repeat = 0.06``           1,255 of 20,544 rows (6.1 %)
skipped samples        ``skip = 0.07``             1,555 of 20,973 samples (7.4 %)
stamp jitter           ``jitter = 0.0003`` s       host stamps step 0.7-8.8 ms, median 1 ms
torque quantisation    ``tau_quantum = 4e-4``      x effort limit: 0.036 N m of 87, 0.0055 of 12
torque noise           ``tau_noise = 1e-3``        x effort limit (0.03-0.09 N m on the wrist)
torque offsets         ``tau_offset = 2e-3``       x effort limit (identified 0.02-0.28 N m)
=====================  ==========================  ===============================

In simulation (``[simulation] measurement = "realistic"``) the robot gives,
each period: ``q`` rounded to ``q_quantum``; ``v`` delayed by
``velocity_lag`` (linear interpolation between periods) plus Gaussian noise;
with probability ``repeat + skip`` the previous measurement again (a stale or
lost sample: a control loop cannot tell them apart). The loop's velocity is
then chosen from those numbers (:meth:`MeasurementModel.loop_velocity`): the
difference of the measured ``q`` when it is less noisy and less late than
the recorded ``v`` (with the defaults: 4e-4 against 0.012 rad/s, 0.5 against
5 ms), as ``ttcaf-pin calibrate`` chooses it from a log's measured noise. The torque-sensor terms
apply where torques are measured: :func:`synthetic_log`, which writes a log
as a logger would (stamps with jitter, repeated rows, lost rows).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..exceptions import ConfigurationError

__all__ = ["MeasurementModel", "MEASUREMENT_MODES", "synthetic_log", "measurement_model"]

#: Values of ``[simulation] measurement``.
MEASUREMENT_MODES = ("exact", "realistic")


@dataclass
class MeasurementModel:
    """Settings of the realistic measurement (see the module doc for the defaults' origin)."""

    velocity_lag: float = 0.005
    velocity_noise: float = 0.012
    q_quantum: float = 1e-6
    repeat: float = 0.06
    skip: float = 0.07
    jitter: float = 0.0003
    tau_quantum: float = 4e-4
    tau_noise: float = 1e-3
    tau_offset: float = 2e-3

    def __post_init__(self):
        for k, v in asdict(self).items():
            if not (math.isfinite(v) and v >= 0):
                raise ConfigurationError(f"measurement.{k} must be >= 0, got {v!r}")
        if self.repeat + self.skip >= 0.5:
            raise ConfigurationError("measurement: repeat + skip must be < 0.5")

    # ---------------------------------------------------------- control loop
    def loop_velocity(self, dt: float) -> str:
        """The velocity the control loop uses: ``"difference"`` of the measured ``q`` when its
        noise (``q_quantum / (sqrt(6) dt)``, two rounded positions) is below the recorded
        ``v``'s and its lag (``dt / 2``) below ``velocity_lag``; else ``"recorded"``."""
        diff_noise = self.q_quantum / (math.sqrt(6.0) * dt)
        if diff_noise < self.velocity_noise and 0.5 * dt < self.velocity_lag:
            return "difference"
        return "recorded"

    def start(self, nv: int, dt: float, rng: np.random.Generator) -> None:
        """Reset for a run at period ``dt`` (s) with the run's random generator."""
        self._rng = rng
        self._dt = dt
        self._n = int(math.ceil(self.velocity_lag / dt)) + 2
        self._hist = None
        self._last = None
        self._nv = nv
        self.velocity_source = self.loop_velocity(dt)
        self._q_prev = None
        self._since = 1

    def measure(self, robot, q: np.ndarray, v: np.ndarray):
        """The measured ``(q, v)`` of this period (see the module doc)."""
        rng = self._rng
        if self._hist is None:
            self._hist = np.tile(np.asarray(v, dtype=float), (self._n, 1))
        self._hist = np.roll(self._hist, 1, axis=0)
        self._hist[0] = v
        if self._last is not None and rng.random() < self.repeat + self.skip:
            self._since += 1
            return self._last
        x = self.velocity_lag / self._dt
        i = int(x)
        w = x - i
        vm = (1 - w) * self._hist[i] + w * self._hist[min(i + 1, self._n - 1)]
        if self.velocity_noise > 0:
            vm = vm + rng.normal(0.0, self.velocity_noise, self._nv)
        qm = np.array(q, dtype=float)
        if self.q_quantum > 0:  # on the joint angles (continuous joints: not on cos / sin)
            a = robot.angles_from_q(qm) if robot.nq != robot.nv else qm
            a = np.round(a / self.q_quantum) * self.q_quantum
            qm = robot.q_from_angles(a) if robot.nq != robot.nv else a
        if self.velocity_source == "difference":
            if self._q_prev is not None:
                vm = robot.difference(self._q_prev, qm) / (self._since * self._dt)
            self._q_prev = qm
        self._since = 1
        self._last = (qm, vm)
        return self._last

    # ------------------------------------------------------------ compiled
    def native_spec(self, robot: Any, dt: float, n_samples: int, rng: np.random.Generator) -> dict:
        """What ``simulate``'s compiled loop reads to measure as :meth:`measure` does
        (``src/measurement.hpp``): the interpolation's rows, the quantum, the joints whose
        angle is ``atan2(sin, cos)``, and the random numbers of ``n_samples`` calls drawn
        from ``rng`` in :meth:`measure`'s order (a stale draw from the second call on, then
        the velocity noise (rad/s) of a fresh sample): one stale flag and one noise row per
        sample (a stale sample's row is zero, unused)."""
        n = int(math.ceil(self.velocity_lag / dt)) + 2
        x = self.velocity_lag / dt
        i = int(x)
        p = self.repeat + self.skip
        stale = np.zeros(n_samples, dtype=bool)
        noise = np.zeros((n_samples, robot.nv)) if self.velocity_noise > 0 else None
        for k in range(n_samples):
            if k > 0 and rng.random() < p:
                stale[k] = True
            elif noise is not None:
                noise[k] = rng.normal(0.0, self.velocity_noise, robot.nv)
        m = robot.model
        cont = [(int(m.idx_qs[j]), int(m.idx_vs[j])) for j in range(1, m.njoints)
                if m.nqs[j] == 2 and m.nvs[j] == 1]  # fmt: skip
        return {
            "difference": self.loop_velocity(dt) == "difference",
            "plain": robot.nq == robot.nv,
            "history": n,
            "i0": i,
            "i1": min(i + 1, n - 1),
            "w": x - i,
            "dt": float(dt),
            "q_quantum": float(self.q_quantum),
            "continuous_q": [c[0] for c in cont],
            "continuous_v": [c[1] for c in cont],
            "stale": stale.astype(int).tolist(),
            "noise": noise,
        }


def measurement_model(mode: str) -> MeasurementModel | None:
    """``"exact"`` -> None, ``"realistic"`` -> the default :class:`MeasurementModel`."""
    if mode not in MEASUREMENT_MODES:
        raise ConfigurationError(
            f"simulation.measurement must be one of {', '.join(MEASUREMENT_MODES)}, got {mode!r}"
        )
    return MeasurementModel() if mode == "realistic" else None


def _excitation(robot, q_c, t, amplitude):
    """A multisine per joint angle (rad) about ``q_c`` (angles), periodic over the log."""
    nv = robot.nv
    dur = float(t[-1] - t[0]) or 1.0
    w = 2.0 * math.pi / dur
    Q = np.tile(np.asarray(q_c, dtype=float), (t.size, 1))
    V = np.zeros((t.size, nv))
    A = np.zeros((t.size, nv))
    for i in range(nv):
        for n, ph in ((2 + i, 0.3 * i), (5 + 2 * i, 1.1 + 0.7 * i)):
            amp = amplitude / (2.0 * n) * 2.0
            Q[:, i] += amp * np.sin(n * w * t + ph)
            V[:, i] += amp * n * w * np.cos(n * w * t + ph)
            A[:, i] -= amp * (n * w) ** 2 * np.sin(n * w * t + ph)
    return Q, V, A


def synthetic_log(
    robot,
    *,
    duration: float = 8.0,
    T: float = 1e-3,
    model: MeasurementModel | None = None,
    q_center=None,
    amplitude: float = 0.5,
    friction=None,
    force=None,
    seed: int = 0,
) -> dict:
    """Simulated free motion of ``robot`` as a logger records it: ``{t, q, v, tau}``.

    The motion is a multisine about ``q_center`` (default the robot's
    posture); the link-side torque is the inverse dynamics ``M a + h`` plus
    ``friction.torque(v)`` (a :class:`~ttcaf_pin.realdata.friction.LogFriction`)
    plus ``J^T force(t)`` (N, world, at the frame: a contact, in the convention of
    the estimators' ``f_hat``, so that they read ``force(t)``). Then the
    measurement ``model`` (default :class:`MeasurementModel`): velocity lag and
    noise, quantisation, torque noise and per-joint offsets, rows repeated or
    lost, host stamps with jitter.
    """
    import pinocchio as pin

    mm = model or MeasurementModel()
    rng = np.random.default_rng(seed)
    N = int(round(duration / T)) + 1
    t = np.arange(N) * T
    qc = robot.posture if q_center is None else np.asarray(q_center, dtype=float)
    Q, V, A = _excitation(robot, robot.angles_from_q(qc) if robot.nq != robot.nv else qc, t,
                          amplitude)  # fmt: skip
    pq = (lambda a: a) if robot.nq == robot.nv else robot.q_from_angles
    tau = np.zeros_like(Q)
    m, d = robot.model, robot.model.createData()
    for k in range(N):
        tau[k] = pin.rnea(m, d, pq(Q[k]), V[k], A[k])
        if force is not None:  # tau_ext = -J^T f (the estimators' convention, docs/theory.md)
            tau[k] += robot.frame_jacobian(pq(Q[k])).T @ np.asarray(force(t[k]), dtype=float)
    if friction is not None:
        tau += friction.torque(V)
    eff = np.where(np.isfinite(robot.effort_limit), robot.effort_limit, 100.0)
    # the measured velocity: the true one delayed by the lag, plus noise
    lag = mm.velocity_lag / T
    Vm = np.column_stack(
        [np.interp(np.arange(N) - lag, np.arange(N), V[:, j]) for j in range(V.shape[1])]
    )
    Vm += rng.normal(0.0, mm.velocity_noise, Vm.shape)
    Qm = np.round(Q / mm.q_quantum) * mm.q_quantum if mm.q_quantum > 0 else Q.copy()
    taum = tau + rng.normal(0.0, 1.0, tau.shape) * mm.tau_noise * eff
    taum += rng.normal(0.0, 1.0, robot.nv) * mm.tau_offset * eff
    if mm.tau_quantum > 0:
        qt = mm.tau_quantum * eff
        taum = np.round(taum / qt) * qt
    # the logger: lose some samples, repeat others, stamp with the host's clock
    keep = rng.random(N) >= mm.skip
    keep[0] = keep[-1] = True
    rows = np.flatnonzero(keep)
    rep = rng.random(rows.size) < mm.repeat
    rep[0] = False
    src = np.repeat(rows, 1 + rep.astype(int))
    stamp = (
        t[src] + np.abs(rng.normal(0.0, mm.jitter, src.size)) if mm.jitter > 0 else t[src].copy()
    )
    stamp = np.maximum.accumulate(stamp)
    return {"t": stamp, "q": Qm[src], "v": Vm[src], "tau": taum[src], "sample": src}
