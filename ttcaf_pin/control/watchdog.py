"""A watchdog around any controller: hold a safe torque on a bad sample.

A real loop gets a NaN from a driver, a sample of the wrong size, or wakes up
late. :class:`Watchdog` wraps a controller; on such a sample it does not run
the law, returns a held torque and reports it, and runs the law again on the
next valid sample. What is held (``hold``):

- ``"gravity"`` (default): ``g(q)``, the arm holds its weight (no tracking, no
  force, no feed-forward);
- ``"last"``: the torque the law commanded at the last valid sample.

The wrapped controller's state is left as it was, so the next valid sample's
torque is the one the law gives from that state: the *controller* continues
as if the bad sample had never come. The *arm* did get the held torque for a
period, though. On the next valid sample the watchdog therefore passes the
held torque as ``tau_measured`` when the loop passes none (the momentum
observer integrates the torque the arm really got, not the law's previous
one). What remains is the period the estimator did not integrate: it resumes
from its state at the last valid sample. One NaN sample on the UR5 table of
``examples/robot_loop.py`` (momentum observer): estimate error 0.002 N before,
0.83 N on the next sample in either mode, halving every sample (``K_O T = 0.5``);
before the held torque was passed on it was 3.4 N. ``"last"`` also keeps the
contact force's feed-forward on the arm through the glitch; ``"gravity"``
drops the force for that period.
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..exceptions import ConfigurationError, InvalidSample
from ..protocol import BaseController, StepRecord

__all__ = ["Watchdog", "HOLD_REASONS", "HOLDS"]

#: What a :class:`Watchdog` holds on a bad sample.
HOLDS = ("gravity", "last")

#: Why a :class:`Watchdog` holds a sample (the ``reason`` of its record).
HOLD_REASONS = (
    "invalid sample",  # q or v of the wrong size, not numbers, or not finite
    "missed deadline",  # dt off the control period by more than the tolerance
    "refused by the controller",  # the controller raised InvalidSample (e.g. past the end)
    "non-finite torque",  # the law returned NaN or inf
)


class Watchdog(BaseController):
    """Wrap ``controller``: on a bad sample, hold a safe torque and report.

    A sample is held when ``q`` or ``v`` has the wrong size or a non-finite
    entry, when ``dt`` (if the loop passes it) is off the control period by
    more than ``period_tolerance`` (a missed deadline), when the controller
    raises :class:`~ttcaf_pin.exceptions.InvalidSample` (a bad ``tau_measured``,
    a time past the reference's end), or when the torque it returns is not
    finite. A held sample returns (``hold = "gravity"``) ``g(q)``, the gravity
    torque at the newest valid configuration (this sample's ``q`` if it is finite
    and of the right size, else the last valid one), computed on a Pinocchio
    ``Data`` of the watchdog's own, or (``hold = "last"``) the torque of the last
    valid sample; :attr:`last` then has ``held = True`` and the ``reason`` (one of
    :data:`HOLD_REASONS`). The next valid sample runs the law again: a built-in
    controller's state is unchanged by a refused sample, so the torque is the one
    the law gives from the state it had (the arm, though, moved under the held
    torque: see the module doc for what that does to an estimate).

    Args:
        controller: Any :class:`~ttcaf_pin.protocol.BaseController`.
        period_tolerance: Largest relative deviation of ``dt`` from the control
            period that is not a missed deadline (dimensionless; 0.1: 10 %, the
            built-in controllers' own limit).
        timeout: Longest run of consecutive held samples (s); beyond it
            :meth:`step` raises :class:`~ttcaf_pin.exceptions.InvalidSample`
            (the loop should stop the robot). ``None``: hold for ever.
        hold: ``"gravity"`` (``g(q)``, above) or ``"last"`` (the torque of the last
            valid sample, N m; gravity before the first one). ``"last"`` keeps the
            force and tracking feed-forward for a glitch of a sample or two (and
            what the estimators assume was applied); over a longer outage it holds
            a torque computed for an older state, so keep ``timeout`` short.

    Attributes:
        holds: Held samples since :meth:`reset`.
        consecutive: Held samples in a row, up to the last one.
        reasons: ``Counter`` of the reasons since :meth:`reset`.

    Every other attribute (``gains``, ``estimator``, ``f_hat``, ...) is the
    wrapped controller's.
    """

    def __init__(
        self,
        controller: BaseController,
        *,
        period_tolerance: float = 0.1,
        timeout: float | None = None,
        hold: str = "gravity",
    ):
        if not isinstance(controller, BaseController):
            raise ConfigurationError(
                f"Watchdog wraps a BaseController (a built-in or your own), got {controller!r}"
            )
        if not (math.isfinite(period_tolerance) and 0 < period_tolerance < 1):
            raise ConfigurationError(
                f"watchdog period_tolerance must be in (0, 1), got {period_tolerance!r}"
            )
        if timeout is not None and not (timeout > 0):
            raise ConfigurationError(f"watchdog timeout must be > 0 s or None, got {timeout!r}")
        if hold not in HOLDS:
            raise ConfigurationError(f"watchdog hold must be one of {HOLDS}, got {hold!r}")
        self.hold = hold
        self.inner = controller
        self.name = controller.name  # type: ignore[misc]
        self.robot, self.task, self.traj = controller.robot, controller.task, controller.traj
        self.dt = float(controller.dt)
        self.estimator = controller.estimator
        self.identifier = getattr(controller, "identifier", None)
        self.identified_law = getattr(controller, "identified_law", None)
        self.period_tolerance = float(period_tolerance)
        self.timeout = timeout
        robot = self.robot
        self._model = robot.model
        self._data = robot.model.createData()
        self._nq, self._nv = robot.nq, robot.nv
        self._q_last = np.array(controller.traj.q[0], dtype=float)
        # the record of a held sample (its arrays written in place when one is held)
        self._held = StepRecord.zeros(robot.nq, robot.nv, self._q_last)
        self._held.held = True
        self.last = controller.last
        self.holds = 0
        self.consecutive = 0
        self.reasons: Counter[str] = Counter()
        self._tau_last: np.ndarray | None = None

    def __getattr__(self, name: str) -> Any:
        if name == "inner":  # not set yet (unpickling, copy)
            raise AttributeError(name)
        return getattr(self.inner, name)

    # ------------------------------------------------------------ protocol
    def reset(self, t0: float, q: ArrayLike, v: ArrayLike) -> None:
        """Reset the wrapped controller and the counters (an invalid ``q`` or ``v`` raises)."""
        self.inner.reset(t0, q, v)
        self._q_last[:] = np.asarray(q, dtype=float).reshape(-1)
        self.last = self.inner.last
        self._tau_last = None
        self.holds = self.consecutive = 0
        self.reasons.clear()

    def step(
        self,
        t: float,
        q: ArrayLike,
        v: ArrayLike,
        f_measured: ArrayLike | None = None,
        *,
        dt: float | None = None,
        tau_measured: ArrayLike | None = None,
    ) -> np.ndarray:
        """The wrapped controller's torque, or the held gravity torque (a new array).

        Raises:
            NotReady: :meth:`reset` was not called.
            InvalidSample: More than ``timeout`` seconds of held samples in a row.
        """
        qa = self._vector(q, self._nq)
        va = self._vector(v, self._nv)
        if qa is None or va is None:
            return self._hold("invalid sample", None)
        if dt is not None and not abs(dt - self.dt) <= self.period_tolerance * self.dt:
            return self._hold("missed deadline", qa)
        if tau_measured is None and self.consecutive:
            # the arm got the held torque over the last period, not the law's previous one
            tau_measured = self._held.tau
        try:
            tau = self.inner.step(t, qa, va, f_measured, dt=dt, tau_measured=tau_measured)
        except InvalidSample:
            return self._hold("refused by the controller", qa)
        if not math.isfinite(float(tau @ tau)):
            return self._hold("non-finite torque", qa)
        self._q_last[:] = qa
        self._tau_last = tau.copy() if self.hold == "last" else None
        self.consecutive = 0
        self.last = self.inner.last
        return tau

    # ------------------------------------------------------------ pieces
    @staticmethod
    def _vector(x, n: int) -> np.ndarray | None:
        """``x`` as a finite float vector of size ``n``, or ``None``."""
        if type(x) is not np.ndarray or x.dtype != np.float64:
            try:
                x = np.asarray(x, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                return None
        if x.shape != (n,) or not math.isfinite(float(x @ x)):
            return None
        return x

    def _hold(self, reason: str, q: np.ndarray | None) -> np.ndarray:
        self.holds += 1
        self.consecutive += 1
        self.reasons[reason] += 1
        if self.timeout is not None and self.consecutive * self.dt > self.timeout + 1e-12:
            raise self.timeout_error(reason)
        self._record(reason, q)
        return self._held.tau.copy()

    def timeout_error(self, reason: str | int) -> InvalidSample:
        """The error of more than ``timeout`` seconds of held samples in a row (the last
        one held for ``reason``: one of :data:`HOLD_REASONS` or its index)."""
        if isinstance(reason, int):
            reason = HOLD_REASONS[reason]
        return InvalidSample(
            f"watchdog: {self.consecutive} samples held in a row "
            f"({self.consecutive * self.dt:.3g} s > timeout {self.timeout:g} s; "
            f"last: {reason})"
        )

    def _record(self, reason: str, q: np.ndarray | None = None, tau: Any = None) -> None:
        """The held sample's record (its torque: ``tau``, or computed here)."""
        rec, prev = self._held, self.inner.last
        if tau is not None:
            rec.tau[:] = tau
        elif self._tau_last is not None:  # hold = "last", after a valid sample
            rec.tau[:] = self._tau_last
        else:
            qg = self._q_last if q is None else q
            rec.tau[:] = pin.computeGeneralizedGravity(self._model, self._data, qg)
        rec.f_hat[:] = prev.f_hat
        rec.q_d[:] = prev.q_d
        rec.v_d[:] = prev.v_d
        rec.e[:] = prev.e
        rec.edot[:] = prev.edot
        rec.delta_c = prev.delta_c
        rec.saturated = False
        rec.reason = reason
        self.last = rec

    # ------------------------------------------------------------ compiled form
    def native_support(self, per_step: bool = False) -> str | None:
        """``None`` when ``simulate``'s compiled loop runs this watchdog and its law, else
        why not. The loop computes the holds a simulation can meet (a sample past the
        reference's end, a non-finite torque, a sample whose squared norm overflows; a
        missed deadline cannot come: ``simulate`` passes no ``dt``), with both ``hold``
        rules and the ``timeout``. (The robot loop's step of the wrapped law is compiled on
        its own: ``per_step`` names the watchdog.)"""
        if per_step:
            return "a Watchdog (the wrapped law's own step runs compiled)"
        if type(self) is not Watchdog:
            return f"controller {type(self).__name__} is not a built-in law"
        support = getattr(type(self.inner), "native_support", None)
        if support is None:
            return f"controller {type(self.inner).__name__} is not a built-in law"
        return support(self.inner, per_step=False)

    def native_spec(self, n_samples: int | None) -> dict:
        """The wrapped law's export plus the watchdog's rule and state (``watchdog``)."""
        cfg = self.inner.native_spec(n_samples)
        cfg["watchdog"] = {
            "hold": HOLDS.index(self.hold),
            "timeout": math.inf if self.timeout is None else float(self.timeout),
            "q_last": self._q_last.copy(),
            "have_last": self._tau_last is not None,
            "tau_last": np.zeros(self._nv) if self._tau_last is None else self._tau_last.copy(),
        }
        return cfg

    def native_write_back(self, state: dict) -> None:
        """Leave the wrapped law and the watchdog as the Python loop would (``state``: the
        compiled loop's outputs; ``watchdog``: its counts, reasons, held record)."""
        self.inner.native_write_back(state)
        w = state["watchdog"]
        self.holds, self.consecutive = int(w["holds"]), int(w["consecutive"])
        self.reasons.clear()
        for code, count in w["reasons"]:  # in the order they first came
            self.reasons[HOLD_REASONS[int(code)]] = int(count)
        self._q_last[:] = w["q_last"]
        self._tau_last = np.array(w["tau_last"]) if w["have_last"] and self.hold == "last" else None
        self.last = self.inner.last
        if w["last_held"]:
            self._record(HOLD_REASONS[int(w["last_reason"])], tau=w["held_tau"])

    # ------------------------------------------------------------ reports
    def params(self) -> dict:
        out = dict(self.inner.params())
        out["watchdog"] = {
            "period_tolerance": self.period_tolerance,
            "timeout": self.timeout,
            "hold": self.hold,
        }
        return out

    def tuning(self) -> dict:
        return self.inner.tuning()

    def warnings(self) -> list[str]:
        out = list(self.inner.warnings())
        if self.holds:
            why = ", ".join(f"{r}: {n}" for r, n in self.reasons.most_common())
            what = "the gravity torque" if self.hold == "gravity" else "the last torque"
            out.append(f"the watchdog held {what} on {self.holds} samples ({why})")
        return out
