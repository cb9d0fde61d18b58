"""The compiled :meth:`Controller.step <ttcaf_pin.controllers.Controller.step>` of a robot loop.

``simulate`` runs its whole closed loop in C++ (:mod:`ttcaf_pin.native`); a robot
loop calls ``controller.step(t, q, v, dt=..., tau_measured=...)`` from Python once
per sample. For the built-in laws and estimators that call runs the same compiled
law and estimator, one sample at a time at the caller's ``t``: the same torque,
estimate and state per step as the Python path (tests: 1e-12 relative).

Which path a controller's ``step`` takes: :attr:`Controller.step_backend
<ttcaf_pin.controllers.Controller.step_backend>`, one of :data:`BACKENDS`:
``"auto"`` (default) compiled when :func:`~ttcaf_pin.native.controller_supports`
covers the controller, else Python; ``"native"`` compiled or a
:class:`~ttcaf_pin.exceptions.ConfigurationError` at ``reset`` naming what is not
covered; ``"python"`` always Python (the reference, e.g. for tests). The
environment variable ``TTCAF_PIN_NATIVE=0`` forces Python too.
``controller.step_backend_reason`` says why a controller steps in Python
(``None`` when compiled). Not covered: what ``simulate``'s compiled loop does
not cover on the controller side (plug-ins, online identification, an approach
phase, a streaming reference, the controller's joint friction model,
``momentum-corrected``) and a noisy simulated ``sensor``.

State: the Python objects stay its owners. Each compiled step reads the carried
state from them (the estimator's ``phi`` / ``residual`` and observer arrays, its
flags, the force loop's ``delta_c``, ``u``, ``c_hat``, the ``rho r`` term's
previous force error) and writes it back with the
:class:`~ttcaf_pin.protocol.StepRecord` (``controller.last``: ``tau``,
``f_hat``, ``e``, ``edot``, ``q_d``, ``v_d``, ``delta_c``, ``saturated``),
``controller.tau_prev`` and ``controller.r``. So what a user reads after a step,
``get_state`` / ``set_state``, and Python steps interleaved with compiled ones
all see one state. The record's arrays are buffers rewritten by the next step
(as the protocol allows); the returned torque is a new array. One difference:
the compiled step does not leave its model terms in ``robot.terms`` (the Python
path's ``robot.compute`` does); call ``robot.compute(q, v)`` to read them.

The object is built at the first step after ``reset`` (the gains, the tuned
estimator and the reference are read then), and again after each ``reset``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from . import compiled, native
from .estimators import FuzzyEstimator, MomentumObserver, SensorEstimator
from .exceptions import ConfigurationError

__all__ = ["BACKENDS", "NativeStep", "prepare", "python_steps", "reason"]

#: Values of ``Controller.step_backend``.
BACKENDS = ("auto", "native", "python")

_ZERO3 = np.zeros(3)


def _buffer(x: Any, shape: tuple, what: str) -> np.ndarray:
    """``x`` itself when it is a C-contiguous float64 array of ``shape`` (written in place)."""
    if not (
        type(x) is np.ndarray
        and x.dtype == np.float64
        and x.flags.c_contiguous
        and x.flags.writeable
        and x.shape == shape
    ):
        raise ConfigurationError(f"compiled step: {what} is not a writable float64 array {shape}")
    return x


def reason(controller: Any) -> str | None:
    """``None`` when ``controller.step`` can run compiled, else why not."""
    backend = controller.step_backend
    if backend not in BACKENDS:
        raise ConfigurationError(f"unknown step_backend {backend!r}; valid: {', '.join(BACKENDS)}")
    if backend == "python":
        return "step_backend = 'python'"
    if not native.available():
        why = str(native.unavailable_reason())
    else:
        why = native.controller_supports(controller)
        est = controller.estimator
        if why is None and isinstance(est, SensorEstimator) and est.noise_std > 0.0:
            why = "a sensor estimator with simulated noise"
        if why is None and getattr(controller.task, "curved", False):
            why = "a curved surface (the step's local normals are tabulated for simulate only)"
        if why is not None:
            why = f"not covered by the compiled step: {why}"
    if why is not None and backend == "native":
        raise ConfigurationError(f'step_backend = "native" but {why}; use "auto" or "python"')
    return why


def python_steps(controller: Any) -> Callable[[], None]:
    """Make ``controller`` (or a wrapper's ``inner`` law) step in Python until the
    returned function is called, which restores its own ``step_backend``."""
    law = getattr(controller, "inner", controller)  # (a Watchdog's wrapped law)
    if not hasattr(law, "step_backend") or not hasattr(law, "__dict__"):
        return lambda: None
    missing = object()
    own = law.__dict__.get("step_backend", missing)
    law.step_backend = "python"

    def restore() -> None:
        if own is missing:
            del law.step_backend
        else:
            law.step_backend = own

    return restore


class _Pending:
    """Stands for the compiled step until the first call builds it (after ``reset``)."""

    __slots__ = ()

    def __call__(self, ctrl, t, q, v, f_measured, dt, tau_measured):
        ctrl._native = NativeStep(ctrl).call
        return ctrl._native(ctrl, t, q, v, f_measured, dt, tau_measured)


_PENDING = _Pending()


def prepare(controller: Any) -> Any:
    """At ``reset``: what ``Controller.step`` dispatches to, or ``None`` (Python).

    ``controller._native(controller, t, q, v, f_measured, dt, tau_measured)`` is
    the compiled step (built at its first call). Sets ``controller.step_backend_reason``.

    Raises:
        ConfigurationError: ``step_backend = "native"`` on a controller the compiled
            step does not cover (names what), or an unknown ``step_backend``.
    """
    why = reason(controller)
    controller.step_backend_reason = why
    return None if why is not None else _PENDING


def _slow(ctrl, t, q, v, f_measured, dt, tau_measured) -> np.ndarray:
    """The compiled step of a sample the C++ entry does not take as it is: the Python
    path's checks and errors (and conversions: a list, a strided array), then the step."""
    q, v, tau_in = ctrl._checked(q, v, dt, tau_measured)
    x = t * ctrl._rate + 0.5  # the nearest sample, as the Python path
    k = int(x)
    if k > ctrl._last or x < 0.0:
        ctrl._past_end(t, k)
    if f_measured is None:
        if isinstance(ctrl.estimator, SensorEstimator):  # the Python path's error
            ctrl.estimator.update(t, None, v, None, tau_in, None)
        f_measured = _ZERO3
    f = np.asarray(f_measured, dtype=float).reshape(3)
    d = dd = 0.0
    if ctrl.force_loop is not None:
        d, dd, _ = ctrl.task.penetration(t)
    own = ctrl._native.__self__
    return own.step(ctrl, float(t), q, v, f, np.asarray(tau_in, dtype=float), d, dd)


class NativeStep:
    """The compiled law and estimator of one controller after ``reset``.

    :attr:`call` is what ``Controller.step`` calls:
    ``call(controller, t, q, v, f_measured, dt, tau_measured)``, with the same
    checks and errors and the same outputs as the Python path. It holds the
    estimator and the force loop, not the controller (no reference cycle).
    """

    def __init__(self, controller: Any):
        mod = compiled.load()
        if mod is None:
            raise ConfigurationError(f"compiled step unavailable: {native.unavailable_reason()}")
        c = controller
        robot, est = c.robot, c.estimator
        nq, nv = robot.nq, robot.nv
        bufs = {
            "f_hat": _buffer(est.f_hat, (3,), "estimator.f_hat"),
            "e": np.zeros(nv),
            "edot": np.zeros(nv),
            "q_d": np.zeros(nq),
            "v_d": np.zeros(nv),
            "r": np.zeros(nv),
        }
        if isinstance(est, FuzzyEstimator):
            bufs["phi"] = _buffer(est.phi, est.phi.shape, "estimator.phi")
        elif isinstance(est, MomentumObserver):
            bufs.update(
                p_hat=_buffer(est._p_hat, (nv,), "estimator p_hat"),
                residual=_buffer(est.residual, (nv,), "estimator.residual"),
                beta=_buffer(est._beta, (nv,), "estimator beta"),
            )
        loop = c.force_loop
        self._own = own = mod.OwnStep()
        own.init(
            robot.model,
            native.controller_config(c, None),
            est,
            loop,
            bufs,
            _slow,
            None if loop is None else c.task.penetration,
        )
        #: The compiled entry (a method of the extension's object).
        self.call = own.call

    def repeat(self, t: float, q, v, n: int) -> float:
        """Benchmark helper: ``n`` compiled steps at one state, no Python in between."""
        return self._own.repeat(float(t), np.asarray(q, float), np.asarray(v, float), int(n))
