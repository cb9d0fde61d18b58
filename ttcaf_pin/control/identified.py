"""The identified law: what a controller does with an online contact identifier.

:class:`IdentifiedLaw` turns the identified contact law ``F(d, v)`` (N of penetration d, m,
and its rate, m/s) into the joint reference (through :class:`~.ik_corrector.NormalCorrection`)
and the normal feed-forward; :class:`IdentifierLike` lists what it reads from an identifier
(:class:`~ttcaf_pin.identification.ContactIdentifier` has all of it).
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np

from ..paths.force import ForceProfile
from .gains import Gains
from .ik_corrector import NormalCorrection
from .stiff_contact import NormalForceGains, force_law_gains, normal_axis

__all__ = ["IdentifiedLaw", "IdentifierLike", "force_signal_gain"]


class IdentifierLike(Protocol):
    """What :class:`IdentifiedLaw` reads from a contact identifier (penetrations in m from
    the believed surface, forces in N, pressing positive)."""

    name: str
    #: ``"position"``, ``"force"`` or ``"auto"`` (chosen at reset).
    law: str
    #: ``"model"`` or ``"estimator"``: the feed-forward once trusted.
    feedforward: str
    gain: float  # its own source observer's bandwidth (1/s)
    k_i: float  # integral gain on the force error (1/s)
    time_constant: float  # blend and reference-following time constant (s)
    search_rate: float  # contact search speed (m/s)
    surface_rate: float  # a tracked surface's penetration rate (m/s)
    surface_accel: float  # ... and acceleration (m/s^2)
    trusted: bool
    contact: bool
    lost_samples: int
    d_meas: float  # measured penetration (m) and rate (m/s) of the last update
    v_meas: float
    y: float  # the last source force (N)

    def params(self) -> dict: ...
    def reset(self, robot: Any, plane: Any, belief: Any, dt: float, hints: Any) -> None: ...
    def update(self, t, terms, v, tau_prev, f_hat, f_measured) -> None: ...
    def force(self, d: float, v: float = 0.0) -> float: ...
    def slope(self, d: float) -> float: ...
    def inverse(self, f: float, d0: float | None = None, v: float = 0.0) -> float: ...
    def move_prior(self, shift: float) -> None: ...


def force_signal_gain(estimator: Any, dt: float) -> float | None:
    """The bandwidth (1/s) of the estimator's force signal when it is a first-order observer
    of the contact force, else ``None`` (the identifier's own source is used then).

    An estimator may say it itself (``estimator.force_signal_gain(dt)``); else the built-in
    ones: the momentum observer's gain ``K_O``, a sensor ``0.5 / dt``.
    """
    own = getattr(estimator, "force_signal_gain", None)
    if own is not None:
        return own(dt)
    name = getattr(estimator, "name", "")
    if name == "sensor":
        return 0.5 / dt
    if name == "momentum":
        return getattr(estimator, "gain", None)
    return None


class IdentifiedLaw:
    """What a controller does with a :class:`~ttcaf_pin.identification.ContactIdentifier`.

    *Position law* (soft contacts). Before trust: the belief's reference, moved
    into the surface at ``search_rate`` while no force is seen. After trust: the
    reference penetration ``delta_c`` follows ``F^-1(f_d(t))`` of the identified
    law (first order, ``time_constant``, with the target's rate fed forward), plus
    the integral ``delta_I' = k_i (f_d - F(d_meas, v_meas)) / F'(d_meas)``; the
    normal feed-forward blends over ``time_constant`` from the estimator to the
    identified law at the measured penetration and rate (a force signal without
    the estimator's lag); ``rho r`` is off. The joint reference is shifted by
    ``delta_c + delta_I - delta_d`` along the normal exactly
    (:class:`~.ik_corrector.NormalCorrection`).

    *Force law* (stiff contacts): the same reference (without ``delta_I``), and
    along the normal the feed-forward ``f_d + k_i integral(f_d - f_hat)`` instead
    of ``f_hat``, with :func:`~.stiff_contact.force_law_gains`. A position-based
    reference alone cannot hold a stiff contact: its penetration (micrometres) is
    below the tracking error, and cancelling a stiff contact by its estimate removes
    the stiffness that keeps the loop stable.

    With an outer force loop (``ttc``, ``ttca``, ``spr``: ``mode = "loop"``) the
    identified law only sets the loop's compliance ``c0``.

    Args:
        ident: The identifier (:class:`IdentifierLike`).
        robot, task, trajectory: The controller's arm, task and joint reference.
        dt: Control period (s).
        loop: The controller has an outer force loop.

    Attributes:
        mode: ``"position"``, ``"force"`` or ``"loop"`` (set at :meth:`reset`).
        replaces_rho: The ``rho r`` term is off (force law, or trusted).
        delta_ref: The reference penetration of the last :meth:`reference` (m), what
            the step records as ``delta_c``.
    """

    #: :class:`~ttcaf_pin.protocol.StepRecord` fields the law fills (through the step).
    RECORD_FIELDS = ("delta_c",)

    def __init__(self, ident: Any, robot: Any, task: Any, trajectory: Any, dt: float, loop: bool):
        self.ident = ident
        self.robot, self.task, self.traj, self.dt = robot, task, trajectory, float(dt)
        self.n = task.plane.normal
        self.corr = NormalCorrection(robot, trajectory, self.n, task.path)
        # the law is chosen at reset (it needs the start state); "loop" for TTC/TTCA/SPR
        self.mode = "loop" if loop else ident.law
        self.force_gains: NormalForceGains | None = None
        self.replaces_rho = False
        self.delta_ref = 0.0
        self._fh = np.zeros(3)

    def params(self) -> dict:
        out = {"model": self.ident.name, **self.ident.params(), "law": self.mode}
        if self.force_gains is not None:
            g = self.force_gains
            out.update(
                force_k_i=g.k_i,
                force_k_p=g.k_p,
                Lambda_c=g.mass,
                spectral_radius=g.spectral_radius,
            )
        return out

    def reset(self, t0: float, q, v, *, gains: Gains, estimator: Any, loop: bool) -> None:
        """Reset the identifier and choose the law at the start state ``(q, v)``."""
        ident, task, dt = self.ident, self.task, self.dt
        T = len(self.traj) * dt
        hints = task.hints(T)
        ident.reset(self.robot, task.plane, task.belief, dt, hints)
        self.corr.reset()
        d0, dd0, _ = task.penetration(t0)
        self.delta_c, self.delta_c_dot = d0, dd0
        self.delta_i = 0.0
        self.w = 0.0
        self.i_f = 0.0
        self.search = 0.0
        self._moved = 0.0
        self._lost_limit = max(1, int(round(0.15 / dt)))
        self._bound = 2.0 * max(hints.delta_max, 1e-6)
        d_op = task.belief.penetration_for(0.5 * max(hints.f_max, 1e-9))
        k_b = task.belief.stiffness(d_op)
        mode = ident.law
        self._obs_gain = force_signal_gain(estimator, dt)
        if loop:
            mode = "loop"  # TTC / TTCA / SPR: the identified law sets c0 only
        elif mode == "auto":
            _, _, s = normal_axis(self.robot, q, self.n, gains.K, gains.Lambda)
            mode = "force" if k_b > 10.0 * s else "position"
        self.mode = mode
        if mode == "force":
            K_O = self._obs_gain if self._obs_gain is not None else ident.gain
            self.force_gains = force_law_gains(
                self.robot, q, self.n, gains, k_b, task.belief.damping(d_op), K_O, dt
            )
        self.replaces_rho = mode == "force"

    # ------------------------------------------------------------ compiled form
    #: The methods whose math the compiled loop reproduces (``loop`` mode).
    COMPILED_METHODS = ("observe", "loop_compliance", "feedforward", "reference")

    def native_support(self, per_step: bool = False) -> str | None:
        """``None`` when the compiled loop computes this law (after :meth:`reset`), else why
        not: ``simulate``'s position, force and outer-loop forms are compiled, with a
        compiled identifier (the reference's tables are per sample of a run: the robot
        loop's step runs the law in Python)."""
        if per_step:
            return "online contact identification (the robot loop's compiled step)"
        bad = [m for m in self.COMPILED_METHODS
               if getattr(type(self), m) is not getattr(IdentifiedLaw, m)]  # fmt: skip
        if bad:
            return f"identified law {type(self).__name__} overrides {', '.join(bad)}"
        if type(self.corr) is not NormalCorrection:
            return f"the reference correction {type(self.corr).__name__}"
        return self.ident.native_support()

    def native_spec(self, f_hat: np.ndarray, n_samples: int) -> dict:
        """The compiled loop's entries: the identifier's (``identifier``), the law's form
        (``id_mode``: 0 the outer loop's, 1 position, 2 force) and state, ``rho r`` off
        already, ``f_hat`` the controller's last estimate (the identifier's first input);
        the position and force laws with their tables per sample of the run (the force
        profile and the task's penetration, the path) and the prior's grid. After an
        approach phase the tables start empty: they are on the tracking plan's clock, given
        when the approach hands over (:meth:`native_tracking`)."""
        cfg: dict = {
            "identifier": self.ident.native_spec(),
            "id_replaces_rho": bool(self.replaces_rho),
            "id_f_hat": np.array(f_hat, dtype=float).reshape(3),
            "id_mode": {"loop": 0, "position": 1, "force": 2}[self.mode],
        }
        if self.mode == "loop":
            return cfg
        ident, task = self.ident, self.task
        if getattr(task, "joint_reference", None) is not None:  # after an approach
            tab, P = np.zeros((0, 6)), np.zeros((0, 9))
        else:
            tab, P = self._tables(task, np.arange(n_samples) * self.dt)
        g = self.force_gains
        cfg["id_law"] = {
            "normal": np.asarray(self.n, dtype=float),
            "corr_dq": np.array(self.corr.dq, dtype=float),
            "path": P,
            "task": tab,
            **ident.native_prior_grid(),
            "delta_c": float(self.delta_c),
            "delta_c_dot": float(self.delta_c_dot),
            "delta_i": float(self.delta_i),
            "w": float(self.w),
            "i_f": float(self.i_f),
            "search": float(self.search),
            "moved": float(self._moved),
            "bound": float(self._bound),
            "lost_limit": int(self._lost_limit),
            "force_k_p": 0.0 if g is None else float(g.k_p),
            "force_k_i": 0.0 if g is None else float(g.k_i),
            "k_i": float(ident.k_i),
            "search_rate": float(ident.search_rate),
            "signal_is_estimate": self._obs_gain is not None,
            "feedforward_model": ident.feedforward == "model",
        }
        return cfg

    def _tables(self, task: Any, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(task, path)`` at the times ``ts`` (s) of ``task``'s clock: ``(f_d, rate,
        accel, d, d', d'')`` (N, m and their rates) and the path's ``(p, v, a)`` (m)."""
        fo, path, n = task.force, self.corr.path, len(ts)
        tab = np.empty((n, 6))
        if type(fo) is ForceProfile:  # the sine in one array pass (as penetration_samples)
            wf = 2.0 * math.pi * fo.frequency
            s, c = np.sin(wf * ts), np.cos(wf * ts)
            tab[:, 0] = fo.offset + fo.amplitude * s
            tab[:, 1] = fo.amplitude * wf * c
            tab[:, 2] = -fo.amplitude * wf * wf * s
        else:
            tab[:, :3] = np.array(
                [(fo.value(t), fo.rate(t), fo.accel(t)) for t in ts.tolist()], dtype=float
            ).reshape(n, 3)
        for j, col in enumerate(task.penetration_samples(ts)):
            tab[:, 3 + j] = col
        own = getattr(path, "samples", None)  # (p, v, a) per time, in one pass if it can
        if own is not None:
            P = np.asarray(own(ts), dtype=float).reshape(n, 9)
        else:
            P = np.array([(*path.position(t), *path.velocity(t), *path.acceleration(t))
                          for t in ts.tolist()], dtype=float).reshape(n, 9)  # fmt: skip
        return tab, P

    def native_tracking(self, approach: Any, ts: np.ndarray) -> dict:
        """The position and force laws' tables once ``approach`` (an
        :class:`~ttcaf_pin.task.approach.ApproachReference`, its state the run's) hands over
        to tracking, at the run's times ``ts`` (s): what :meth:`reference` reads at ``t``,
        the tracking plan's force profile and penetration at ``t - t_track`` and the path
        there; at a time less than 1e-12 s before ``t_track`` (tracking already, as the
        approach decides) the phased task's own values."""
        t_track = float(approach.t_track)
        tab, P = self._tables(approach.track, ts - t_track)
        fo = approach.force
        for i in np.nonzero(ts < t_track)[0].tolist():
            t = float(ts[i])
            tab[i, :3] = fo.value(t), fo.rate(t), fo.accel(t)
            tab[i, 3:] = approach.penetration(t)
        return {"id_task": tab, "id_path": P}

    def native_write_back(self, state: dict) -> None:
        """Take the state the compiled loop ends with (its identifier's, ``rho r`` off, the
        position and force laws' state)."""
        self.replaces_rho = bool(state["id_replaces_rho"])
        self.ident.native_write_back(state["identifier"])
        s = state.get("id_law")
        if s is not None:
            self.delta_c, self.delta_c_dot, self.delta_i = (
                s["delta_c"],
                s["delta_c_dot"],
                s["delta_i"],
            )
            self.w, self.i_f, self.search, self._moved = s["w"], s["i_f"], s["search"], s["moved"]
            self.delta_ref = s["delta_ref"]
            self.corr.dq[:] = s["corr_dq"]

    def observe(self, t, terms, v, tau_prev, f_hat, f_measured) -> None:
        """The identifier's update at this sample (before the reference and the torque)."""
        self.ident.update(t, terms, v, tau_prev, f_hat, f_measured)
        if self.ident.trusted and not self.replaces_rho:
            self.replaces_rho = True

    def start_tracking(self, t: float) -> None:
        """Tracking begins at ``t`` after an approach: the penetration command starts at
        the task's (the ramp's end), the integral and the correction from zero."""
        d, dd, _ = self.task.penetration(t)
        shift = float(getattr(self.task, "shift", 0.0))
        if shift != 0.0:  # an unknown surface found off the guess: track from there
            d += shift
            self.search = self._moved = shift
            self.ident.move_prior(shift)
        self.delta_c, self.delta_c_dot = d, dd
        self.delta_i = 0.0
        self.corr.reset()

    def loop_compliance(self, delta_c: float) -> float:
        """The outer loop's compliance ``c0 = 1 / F'(delta_c)`` (m/N) of the identified law."""
        return 1.0 / self.ident.slope(delta_c)

    def reference(self, t: float, k: int, terms, t_path: float | None = None):
        """``(q_d, v_d, a_d)`` of sample ``k`` at ``t`` (``t_path``: the path's time, when
        it is not ``t``: after an approach); sets :attr:`delta_ref`."""
        ident, task = self.ident, self.task
        dt = self.dt
        fo = task.force
        fd, fd_dot, fd_dd = fo.value(t), fo.rate(t), fo.accel(t)
        d_nom, dd_nom, ddd_nom = task.penetration(t)
        tc = ident.time_constant
        if ident.trusted:
            # F(target) = f_d: target' = f_d' / F', target'' = (f_d'' - F'' target'^2) / F'
            target = ident.inverse(fd, self.delta_c, self.delta_c_dot)
            kt = ident.slope(target)
            h = 1e-3 * abs(target) + 1e-9
            k2 = (ident.slope(target + h) - ident.slope(target - h)) / (2.0 * h)
            rate_t = fd_dot / kt
            acc_t = (fd_dd - k2 * rate_t * rate_t) / kt
            rate_t += ident.surface_rate  # a tracked moving surface (ttcaf_pin.tracking)
            acc_t += ident.surface_accel
        else:
            if (
                ident.search_rate > 0.0
                and not ident.contact
                and ident.lost_samples > self._lost_limit
                and fd > 0.0
            ):
                self.search += dt * ident.search_rate
            elif ident.contact and self.search != self._moved:
                ident.move_prior(self.search)
                self._moved = self.search
            target = d_nom + self.search
            rate_t, acc_t = dd_nom, ddd_nom
        self.delta_c_dot = rate_t + (target - self.delta_c) / tc
        di_dot = 0.0
        if ident.trusted and self.mode == "position" and ident.k_i > 0.0 and ident.contact:
            dm = ident.d_meas
            e_f = fd - ident.force(dm, ident.v_meas)
            di_dot = ident.k_i * e_f / ident.slope(dm)
            nd = self.delta_i + dt * di_dot
            if abs(nd) > self._bound:
                di_dot = 0.0
        delta_ref = self.delta_c + self.delta_i
        rate = self.delta_c_dot + di_dot
        self.delta_ref = delta_ref
        self.delta_c += dt * self.delta_c_dot
        self.delta_i += dt * di_dot
        return self.corr.solve(k, t if t_path is None else t_path, delta_ref, rate, acc_t)

    def feedforward(self, t: float, f_hat: np.ndarray) -> np.ndarray:
        """The force (3, world, N) the law feeds forward in place of the estimate ``f_hat``:
        its normal part replaced along the believed normal, or along the identifier's
        ``force_normal`` when it estimates one (an unknown surface)."""
        ident, out = self.ident, self._fh
        n = getattr(ident, "force_normal", None)  # an unknown surface's estimated normal
        if n is None:
            n = self.n
        f_hat_n = -float(f_hat @ n)
        if self.mode == "force":
            fd = self.task.force.value(t)
            g = self.force_gains
            sig = f_hat_n if self._obs_gain is not None else ident.y
            if ident.trusted and ident.feedforward == "model":
                # the identified law at the measured penetration: no observer lag
                self.w += self.dt / ident.time_constant * (1.0 - self.w)
                f_model = max(ident.force(ident.d_meas, ident.v_meas), 0.0)
                sig = self.w * f_model + (1.0 - self.w) * sig
            e = fd - sig
            f_n = fd + g.k_p * e + self.i_f
            self.i_f += self.dt * g.k_i * e
            # tangential part of the estimate, normal part from the law
            np.multiply(n, f_hat_n - f_n, out=out)
            out += f_hat
            return out
        if not ident.trusted or ident.feedforward == "estimator" or self.mode == "loop":
            return f_hat
        self.w += self.dt / ident.time_constant * (1.0 - self.w)
        f_model = max(ident.force(ident.d_meas, ident.v_meas), 0.0)
        f_n = self.w * f_model + (1.0 - self.w) * f_hat_n
        np.multiply(n, f_hat_n - f_n, out=out)
        out += f_hat
        return out
