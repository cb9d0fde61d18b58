"""The compiled form of the built-in force estimators, decided by capability.

The compiled law computes five estimators (``none``, ``fuzzy``, ``momentum``, ``sensor``;
``momentum-corrected`` in ``simulate`` only).
An estimator has their compiled form when it is an instance of one of those classes that
keeps its :meth:`update` (the math: a subclass that only changes a tuning rule, ``reset``, or
its parameters keeps the compiled path); anything else runs in Python, with a reason that
names the estimator. This module is the one place that knows the built-in estimators'
carried state: the arrays the compiled step reads and writes in place
(:func:`estimator_buffers`) and the public flag ``started`` of
:class:`~ttcaf_pin.estimation.momentum.MomentumObserver` and
:class:`~ttcaf_pin.estimation.sensor.SensorEstimator` (``False`` from ``reset`` until the
first update), which the extension reads and writes on the estimator object.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..estimation.corrected import CorrectedMomentumObserver
from ..estimation.fuzzy import FuzzyEstimator
from ..estimation.momentum import MomentumObserver
from ..estimation.sensor import NoEstimator, SensorEstimator
from ..exceptions import ConfigurationError
from .terms import overridden

__all__ = [
    "ESTIMATOR_KINDS",
    "estimator_kind",
    "estimator_support",
    "estimator_spec",
    "estimator_buffers",
    "estimator_write_back",
]

#: The compiled loop's code of each estimator class it computes.
ESTIMATOR_KINDS: dict[type, int] = {
    NoEstimator: 0,
    FuzzyEstimator: 1,
    CorrectedMomentumObserver: 4,  # (before its base: the first match decides)
    MomentumObserver: 2,
    SensorEstimator: 3,
}


def _label(est: Any) -> str:
    name = getattr(est, "name", "") or type(est).__name__
    return f"estimator {name!r} ({type(est).__name__})"


def estimator_kind(est: Any) -> tuple[type | None, str | None]:
    """``(base, None)``: the built-in class whose compiled form ``est`` has; or
    ``(None, reason)``, the reason naming the estimator."""
    for base in ESTIMATOR_KINDS:
        if isinstance(est, base):
            if type(est).update is not base.update and not _probes(est):
                return None, f"{_label(est)} overrides update"
            return base, None
    return None, f"{_label(est)} has no compiled form"


def _probes(est: Any) -> bool:
    """Whether ``est``'s update is the observer's plus a probe that ``simulate``'s compiled
    loop records (``NATIVE_PROBE_UPDATE``, ``native_probe_end``:
    :class:`~ttcaf_pin.realdata.probe.ProbedMomentum`; a subclass that overrides its update
    again is not)."""
    cls = type(est)
    return (
        getattr(cls, "NATIVE_PROBE_UPDATE", None) is cls.update
        and callable(getattr(est, "native_probe_end", None))
        and isinstance(est, MomentumObserver)
        and not isinstance(est, CorrectedMomentumObserver)
    )


def estimator_support(est: Any, per_step: bool = False) -> str | None:
    """``None`` when the compiled law computes ``est`` (after its ``reset``), else why not.

    ``per_step``: for the robot loop's compiled step (:mod:`~.native_step`), which does not
    draw a simulated sensor's noise.
    """
    base, why = estimator_kind(est)
    if why is not None:
        return why
    if base is CorrectedMomentumObserver:
        if per_step:  # its fit's state is private to the estimator: simulate only
            return "momentum-corrected (its model-error fit is compiled for simulate only)"
        bad = overridden(est, CorrectedMomentumObserver, ("_solve", "_regressor", "native_spec"))
        if bad:
            return f"{_label(est)} overrides {', '.join(bad)}"
        if not est.damping > 0.0:
            return "a momentum observer with damping 0"
    elif getattr(est, "model_torque", None) is not None:
        return "an estimator with a model torque"
    if base is FuzzyEstimator:
        systems = [est.system] + ([est.tangential_system] if est.tangential else [])
        if any(s is None or s.n_inputs != 2 or not s.full_2d_grid for s in systems):
            return "a fuzzy layout other than two inputs on a full grid"
    if base is MomentumObserver and not est.damping > 0.0:
        return "a momentum observer with damping 0"
    if per_step and _probes(est):
        return f"{_label(est)} (its probe is compiled for simulate only)"
    if per_step and base is SensorEstimator and est.noise_std > 0.0:
        return "a sensor estimator with simulated noise"
    return None


def estimator_spec(est: Any, n_samples: int | None) -> dict:
    """The estimator's entries of the compiled configuration (after its ``reset``).

    ``n_samples``: the samples of a ``simulate`` run (a noisy sensor's noise is drawn
    for them upfront, from its own seed), ``None`` for the per-step object.
    """
    base, why = estimator_kind(est)
    if why is not None:
        raise ConfigurationError(f"compiled loop: {why}")
    cfg: dict[str, Any] = {"estimator": ESTIMATOR_KINDS[base]}
    if base is FuzzyEstimator:
        pl = est.plane
        d_in, r_in = est.system.inputs
        cfg.update(
            est_plane_d=float(pl.point @ pl.normal),
            est_normal=np.asarray(pl.normal, dtype=float),
            fz_c0=[float(c) for c in d_in.centers],
            fz_w0=[1.0 / float(s) for s in d_in.sigmas],
            fz_c1=[float(c) for c in r_in.centers],
            fz_w1=[1.0 / float(s) for s in r_in.sigmas],
            phi=np.ascontiguousarray(est.phi),
            fz_B=np.asarray(est.B, dtype=float),
            fz_step=est.dt * float(est.tuned()["gain"]),
            fz_gate=bool(est.contact_gate),
            fz_bounded=est.projection is not None,
        )
        if est.tangential:
            vt_in = est.tangential_system.inputs[1]
            cfg.update(
                fz_c2=[float(c) for c in vt_in.centers],
                fz_w2=[1.0 / float(s) for s in vt_in.sigmas],
            )
        if est.projection is not None:
            lo, hi = est.projection
            big = max(abs(lo), abs(hi))
            m = est.phi.shape[0]
            cfg.update(
                fz_lo=np.array([lo] + [-big] * (m - 1), dtype=float),
                fz_hi=np.array([hi] + [big] * (m - 1), dtype=float),
            )
    elif base is MomentumObserver:
        cfg.update(mo_gain=float(est.gain), mo_damping=float(est.damping))
        if _probes(est) and not est.probe_ended:  # the loop records the probe
            cfg["mo_probe"] = int(est.probe_samples)
    elif base is CorrectedMomentumObserver:  # the observer and its fit (est.native_spec)
        cfg.update(
            mo_gain=float(est.gain), mo_damping=float(est.damping), corrected=est.native_spec()
        )
    elif base is SensorEstimator:
        a = 0.0 if est.cutoff_hz is None else math.exp(-2.0 * math.pi * est.cutoff_hz * est.dt)
        cfg.update(se_bias=np.asarray(est.bias, dtype=float), se_a=a)
        if est.noise_std > 0.0:  # the estimator's own stream, re-seeded at reset
            rng = np.random.default_rng(est.seed)
            cfg["se_noise"] = rng.normal(0.0, est.noise_std, (n_samples, 3))
    return cfg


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


def estimator_buffers(est: Any, nv: int) -> dict[str, np.ndarray]:
    """The estimator's own arrays the compiled step reads and writes in place, by the
    extension's key (``f_hat``, ``phi``; ``p_hat``, ``residual``, ``beta``).

    Raises:
        ConfigurationError: An array is not a writable C-contiguous float64 array of its size.
    """
    base, why = estimator_kind(est)
    if why is not None:
        raise ConfigurationError(f"compiled loop: {why}")
    out = {"f_hat": _buffer(est.f_hat, (3,), "estimator.f_hat")}
    if base is FuzzyEstimator:
        out["phi"] = _buffer(est.phi, est.phi.shape, "estimator.phi")
    elif base is MomentumObserver:
        out.update(
            p_hat=_buffer(est.p_hat, (nv,), "estimator p_hat"),
            residual=_buffer(est.residual, (nv,), "estimator.residual"),
            beta=_buffer(est.beta, (nv,), "estimator beta"),
        )
    return out


def estimator_write_back(est: Any, state: dict) -> None:
    """Leave ``est`` as its Python ``update`` would after the compiled loop's last sample
    (``state``: the extension's ``Sim.state()``)."""
    est.f_hat[:] = state["f_hat"]
    if "phi" in state:
        est.phi[...] = state["phi"]
    if "residual" in state:
        est.residual[:] = state["residual"]
    if "corrected" in state:
        est.native_write_back(state["corrected"])
