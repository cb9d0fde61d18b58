"""The compiled :meth:`Controller.step <ttcaf_pin.control.law.Controller.step>` of a robot loop.

``simulate`` runs its whole closed loop in C++ (:mod:`ttcaf_pin.sim.native`); a robot
loop calls ``controller.step(t, q, v, dt=..., tau_measured=...)`` from Python once
per sample. For the built-in laws and estimators that call runs the same compiled
law and estimator, one sample at a time at the caller's ``t``: the same torque,
estimate and state per step as the Python path (tests: 1e-12 relative).

Which path a controller's ``step`` takes: :attr:`Controller.step_backend
<ttcaf_pin.control.law.Controller.step_backend>`, one of :data:`BACKENDS`:
``"auto"`` (default) compiled when the controller's ``native_support(per_step=True)``
says it is covered (a subclass that does not override the math, built-in terms and
estimator), else Python; ``"native"`` compiled or a
:class:`~ttcaf_pin.exceptions.ConfigurationError` at ``reset`` naming what is not
covered; ``"python"`` always Python (the reference, e.g. for tests). The
environment variable ``TTCAF_PIN_NATIVE=0`` forces Python too.
``controller.step_backend_reason`` says why a controller steps in Python
(``None`` when compiled). Not covered: plug-ins; online identification, an
approach phase, a streaming reference, ``momentum-corrected`` (compiled for
``simulate`` only), a noisy simulated ``sensor``, a curved surface and a force
profile other than the sine (both tabulated per sample for ``simulate`` only).

State: the Python objects stay its owners. Each compiled step reads the carried
state from their public attributes (the estimator's arrays of
:func:`~.native_estimators.estimator_buffers` and its ``started`` flag, the force
loop's ``delta_c``, ``u``, ``c_hat``, the :class:`~.terms.LoopShift`'s ``f_n``, the
:class:`~.terms.RhoTerm`'s ``dfd_prev``) and writes it back with the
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

from .. import compiled
from ..exceptions import ConfigurationError
from .native_estimators import estimator_buffers

__all__ = ["BACKENDS", "NativeStep", "prepare", "python_steps", "reason"]

#: Values of ``Controller.step_backend``.
BACKENDS = ("auto", "native", "python")


def reason(controller: Any) -> str | None:
    """``None`` when ``controller.step`` can run compiled, else why not."""
    backend = controller.step_backend
    if backend not in BACKENDS:
        raise ConfigurationError(f"unknown step_backend {backend!r}; valid: {', '.join(BACKENDS)}")
    if backend == "python":
        return "step_backend = 'python'"
    if not compiled.available():
        why = str(compiled.unavailable_reason())
    else:
        why = controller.native_support(per_step=True)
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
        ctrl.compiled_step = NativeStep(ctrl).call
        return ctrl.compiled_step(ctrl, t, q, v, f_measured, dt, tau_measured)


_PENDING = _Pending()


def prepare(controller: Any) -> Any:
    """At ``reset``: what ``Controller.step`` dispatches to, or ``None`` (Python).

    ``controller.compiled_step(controller, t, q, v, f_measured, dt, tau_measured)`` is
    the compiled step (built at its first call). Sets ``controller.step_backend_reason``.

    Raises:
        ConfigurationError: ``step_backend = "native"`` on a controller the compiled
            step does not cover (names what), or an unknown ``step_backend``.
    """
    why = reason(controller)
    controller.step_backend_reason = why
    return None if why is not None else _PENDING


class NativeStep:
    """The compiled law and estimator of one controller after ``reset``.

    :attr:`call` is what ``Controller.step`` calls:
    ``call(controller, t, q, v, f_measured, dt, tau_measured)``, with the same
    checks and errors and the same outputs as the Python path. It holds the
    estimator and the force loop, not the controller (no reference cycle).

    What it reads from the controller: ``native_spec(None)`` (the configuration),
    ``robot``, ``estimator`` (its arrays, written in place), ``rho_r_term``,
    ``force_loop``, ``loop_shift`` and ``task.penetration`` (with a loop), and the
    class's ``native_checked_step`` (the checked entry of a sample the extension does
    not take as it is). At each step the extension reads and writes only public
    attributes: the controller's ``last``, ``tau_prev`` and ``r``, the estimator's
    ``started`` (momentum observer, sensor), ``rho_r_term.dfd_prev``, the force loop's
    ``delta_c``, ``u``, ``c_hat`` and ``loop_shift.f_n`` (tests/test_architecture.py
    checks that the extension names no underscore attribute).
    """

    def __init__(self, controller: Any):
        mod = compiled.load()
        if mod is None:
            raise ConfigurationError(f"compiled step unavailable: {compiled.unavailable_reason()}")
        c = controller
        robot, est = c.robot, c.estimator
        nq, nv = robot.nq, robot.nv
        bufs = estimator_buffers(est, nv)
        bufs.update(
            e=np.zeros(nv), edot=np.zeros(nv), q_d=np.zeros(nq), v_d=np.zeros(nv), r=np.zeros(nv)
        )
        loop = c.force_loop
        self._own = own = mod.OwnStep()
        own.init(
            robot.model,
            c.native_spec(None),
            est,
            loop,
            c.rho_r_term,
            c.loop_shift,
            bufs,
            type(c).native_checked_step,
            None if loop is None else c.task.penetration,
        )
        #: The compiled entry (a method of the extension's object).
        self.call = own.call

    def repeat(self, t: float, q, v, n: int) -> float:
        """Benchmark helper: ``n`` compiled steps at one state, no Python in between."""
        return self._own.repeat(float(t), np.asarray(q, float), np.asarray(v, float), int(n))
