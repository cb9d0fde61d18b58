"""Online robot-model correction in contact: the ``"momentum-corrected"`` estimator.

What no contact force can explain is model error.

The momentum observer's residual ``r`` estimates every external torque; in
contact with a frictionless surface of normal ``n`` it is

    r = J^T n f_n  +  Y_g(q) dtheta_g + F(v) dtheta_f       (model error)

(``f = -n f_n`` is the force the tool applies, so ``-J^T f = J^T n f_n``).
The contact can only produce torques along ``w = J^T n``; the component of
``r`` orthogonal to ``w`` (``nv - 1`` equations per sample) is model error
alone. :class:`CorrectedMomentumObserver` fits the parameter errors on that
component by exponentially weighted least squares, then subtracts the
*whole* fitted model-error torque (its normal part included) from ``r``
before mapping it to a force. This separates a mass error from a contact
force as long as the error's torque has a part orthogonal to ``w``; a part
that stays along ``w`` over the whole memory is indistinguishable from
contact force (and so from a surface offset) and is left uncorrected (the
ridge keeps it at zero). See ``docs/model_error.md``.

Columns: ``Y_g(q)``, the gravity part of Pinocchio's joint torque regressor
(``computeJointTorqueRegressor`` at zero velocity and acceleration: the
columns of each body's mass and first moment, i.e. link mass errors and an
unknown payload; Pinocchio's ``computeStaticRegressor`` is the regressor of
the centre of mass, not of the gravity torque) and, optionally,
per-joint Coulomb ``tanh(v / v_eps)`` and viscous ``v`` friction. Inertia
errors (acceleration terms) are not modelled: at contact-task accelerations
they are small next to gravity. The regressor is passed through the same
first-order response as the observer (``a = 1 - K_O T``), so the observer's
lag is not read as model error.

Assumes a frictionless surface: surface friction is a tangential contact
force and would be read as model error.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
import pinocchio as pin

from ..sim.plant_model import FRICTION_V_EPS
from ..validate import nonnegative, positive
from .base import register_estimator
from .momentum import MomentumObserver

__all__ = ["CorrectedMomentumObserver"]


@register_estimator
class CorrectedMomentumObserver(MomentumObserver):
    """Momentum observer with an online fit of gravity and joint-friction errors.

    Args:
        gain: Observer gain ``K_O`` (1/s), as
            :class:`~ttcaf_pin.estimation.momentum.MomentumObserver` (default 100; ``None``:
            ``bandwidth / T``).
        bandwidth: ``K_O T`` when ``gain`` is ``None``.
        damping: Damping of the force pseudo-inverse (m^2).
        memory: Time constant of the exponential forgetting (s); the robot
            parameters are constant, so a long memory is safe.
        payload: Fit the mass and first moment of the contact frame's body
            (an unknown tool) instead of only its mass scale.
        friction: Also fit per-joint Coulomb and viscous friction. Off by
            default: on slow contact tasks ``tanh(v / v_eps)`` is nearly
            constant between reversals and the fit confuses it with gravity
            (paper preset, 8 s: 10 % peak with it, 1.7 % without).
        v_eps: Coulomb regularisation velocity (rad/s).
        ridge: Relative ridge weight (on the Jacobi-normalised normal
            equations): directions excited less than this fraction stay at 0.
        warmup: Time (s) before the correction may be applied (the fit needs data).
        trust: The correction is blended in (over 0.3 s) while the predicted
            standard deviation of its normal force, ``sqrt(s2 g^T A^-1 g)``
            (``s2`` the fit's residual variance), is below ``trust`` times the
            peak desired force, and out again otherwise.

    After each update: ``theta`` (the fitted parameter errors: mass and first moment
    per body, then Coulomb, then viscous per joint), ``correction`` (the torque removed,
    nv), ``model_torque`` (the fitted model error's torque at this sample, which a
    controller adds to its law: ``Controller.step`` does), ``trusted``, ``weight``
    (0-1 blend) and ``std_normal`` (N).
    """

    name: ClassVar[str] = "momentum-corrected"

    def __init__(
        self,
        gain: float | None = 100.0,
        bandwidth: float = 0.5,
        damping: float = 1e-6,
        memory: float = 10.0,
        payload: bool = True,
        friction: bool = False,
        v_eps: float = FRICTION_V_EPS,
        ridge: float = 1e-6,
        warmup: float = 0.5,
        trust: float = 0.002,
    ):
        # gain 100 1/s (not the plain observer's bandwidth / T default): the
        # setting the correction's gates were measured at; gain=None follows bandwidth
        super().__init__(gain=gain, bandwidth=bandwidth, damping=damping)
        self.memory = positive("momentum-corrected", "memory", memory)
        self.payload = bool(payload)
        self.friction = bool(friction)
        self.v_eps = positive("momentum-corrected", "v_eps", v_eps)
        self.ridge = positive("momentum-corrected", "ridge", ridge)
        self.warmup = nonnegative("momentum-corrected", "warmup", warmup)
        self.trust = positive("momentum-corrected", "trust", trust)

    def reset(self, robot, plane, dt, q, v, hints=None) -> None:
        super().reset(robot, plane, dt, q, v, hints)
        m = robot.model
        self._data = m.createData()
        nv = robot.nv
        # gravity error model: one mass-scale column per body (its URDF gravity
        # torque), and with `payload` the 4 raw columns (mass, first moment) of
        # the body carrying the contact frame, which take any added load there
        nb = m.njoints - 1
        j_tool = m.frames[robot.frame_id].parentJoint
        self._scale_bodies = [j for j in range(1, m.njoints) if not (self.payload and j == j_tool)]
        self._theta_urdf = np.concatenate(
            [m.inertias[j].toDynamicParameters()[:4] for j in range(1, m.njoints)]
        ).reshape(nb, 4)
        self._tool_cols = (
            np.arange(10 * (j_tool - 1), 10 * (j_tool - 1) + 4) if self.payload else None
        )
        self._n_g = len(self._scale_bodies) + (4 if self.payload else 0)
        p = self._n_g + (2 * nv if self.friction else 0)
        self._p = p
        self._Y = np.zeros((nv, p))
        self._Y_prev = None
        self._Yf = np.zeros((nv, p))
        self._AA = np.zeros((p, p))
        self._bb = np.zeros(p)
        self.theta = np.zeros(p)
        self.correction = np.zeros(nv)
        self.model_torque = np.zeros(nv)
        self._lam = math.exp(-self.dt / self.memory)
        self._a = 1.0 - self.gain * self.dt
        self._k = 0
        self._idx = np.arange(nv)
        self._n = np.asarray(plane.normal, dtype=float)
        self._res_c = np.zeros(nv)
        self._zero = np.zeros(nv)
        self._s2 = 0.0
        self.std_normal = math.inf
        self.trusted = False
        self.weight = 0.0

    def _solve(self, J, Yf) -> None:
        """Jacobi-normalised ridge solve, and the trust test on the normal correction."""
        A, b = self._AA, self._bb
        d = np.sqrt(np.diag(A))
        live = d > 1e-12 * max(float(d.max()), 1e-300)
        th = np.zeros(self._p)
        if not live.any():
            return
        dl = d[live]
        An = A[np.ix_(live, live)] / np.outer(dl, dl)
        An[np.diag_indices_from(An)] += self.ridge
        # normal force of the correction, f_n = g^T theta (g = -(n^T B J Yf)^T)
        B = np.linalg.inv(J @ J.T + self.damping * np.eye(3))
        g = -(self._n @ B @ J @ Yf)[live] / dl
        sol = np.linalg.solve(An, np.column_stack([b[live] / dl, g]))
        th[live] = sol[:, 0] / dl
        self.theta = th
        # with the residual variance per equation s2 (nv - 1 equations a sample)
        s2 = self._s2 / max(1, self.robot.nv - 1)
        self.std_normal = math.sqrt(max(0.0, s2 * float(g @ sol[:, 1])))
        f_ref = self.hints.f_max if self.hints is not None and self.hints.f_max > 0 else 1.0
        self.trusted = self._k * self.dt >= self.warmup and self.std_normal < self.trust * f_ref

    def _regressor(self, q, v) -> np.ndarray:
        Y = self._Y
        m = self.robot.model
        full = pin.computeJointTorqueRegressor(m, self._data, q, self._zero, self._zero)
        for c, j in enumerate(self._scale_bodies):
            Y[:, c] = full[:, 10 * (j - 1) : 10 * (j - 1) + 4] @ self._theta_urdf[j - 1]
        if self._tool_cols is not None:
            Y[:, len(self._scale_bodies) : self._n_g] = full[:, self._tool_cols]
        if self.friction:
            nv, i, g = len(v), self._idx, self._n_g
            Y[i, g + i] = np.tanh(v / self.v_eps)
            Y[i, g + nv + i] = v
        return Y

    def update(self, t, terms, v, r, tau_prev, f_measured):
        super().update(t, terms, v, r, tau_prev, f_measured)
        res = self.residual
        # matched filter: r_k responds to the torque over [k-1, k] like this
        Yf = self._Yf
        if self._Y_prev is not None:
            Yf *= self._a
            Yf += (1.0 - self._a) * self._Y_prev
        self._Y_prev = self._regressor(terms.q, v).copy()
        # the part of r that no normal contact force can produce
        w = self._n @ terms.J  # J^T n
        ww = float(w @ w)
        if ww > 1e-12:
            PY = Yf - np.outer(w, (w @ Yf) / ww)
            Pr = res - w * (float(w @ res) / ww)
        else:
            PY, Pr = Yf, res
        A, b = self._AA, self._bb
        A *= self._lam
        A += PY.T @ PY
        b *= self._lam
        b += PY.T @ Pr
        e = Pr - PY @ self.theta  # a-posteriori residual of the fit
        self._s2 = self._lam * self._s2 + (1.0 - self._lam) * float(e @ e)
        self._k += 1
        if self._k % 10 == 0:
            self._solve(terms.J, Yf)
        # trust: blend the correction in (0.3 s) while its predicted normal-force
        # std is below `trust` x the peak desired force, out otherwise
        step = self.dt / 0.3
        target = 1.0 if self.trusted else 0.0
        self.weight += max(-step, min(step, target - self.weight))
        np.dot(Yf, self.theta, out=self.correction)
        self.correction *= self.weight
        # the controller compensates the fitted model error (no filter lag there)
        np.dot(self._Y_prev, self.theta, out=self.model_torque)
        self.model_torque *= -self.weight
        if self.weight == 0.0:
            return self.f_hat
        np.subtract(res, self.correction, out=self._res_c)
        J = terms.J
        A3 = J @ J.T
        A3.flat[::4] += self.damping
        Jr = J @ self._res_c
        if self.damping > 0.0:
            self.f_hat[:] = -np.linalg.solve(A3, Jr)
        else:
            self.f_hat[:] = -np.linalg.lstsq(A3, Jr, rcond=None)[0]
        return self.f_hat

    def native_spec(self) -> dict:
        """What ``simulate``'s compiled loop reads after :meth:`reset`: the fit's layout (the
        mass-scale bodies, the URDF's mass and first moments, the tool's regressor columns),
        its settings and its carried state (``theta``, the normal equations ``AA``, ``bb``,
        the filtered regressor, the sample count, the residual variance, the blend)."""
        return {
            "p": int(self._p),
            "n_g": int(self._n_g),
            "scale_bodies": [int(j) for j in self._scale_bodies],
            "theta_urdf": np.ascontiguousarray(self._theta_urdf),
            "tool_col": -1 if self._tool_cols is None else int(self._tool_cols[0]),
            "friction": self.friction,
            "v_eps": float(self.v_eps),
            "ridge": float(self.ridge),
            "warmup": float(self.warmup),
            "trust": float(self.trust),
            "f_ref": self.hints.f_max if self.hints is not None and self.hints.f_max > 0 else 1.0,
            "lam": float(self._lam),
            "a": float(self._a),
            "dt": float(self.dt),
            "damping": float(self.damping),
            "normal": np.asarray(self._n, dtype=float),
            "theta": np.asarray(self.theta, dtype=float),
            "AA": self._AA,
            "bb": self._bb,
            "Yf": self._Yf,
            "Y_prev": self._Y_prev,
            "k": int(self._k),
            "s2": float(self._s2),
            "weight": float(self.weight),
            "trusted": bool(self.trusted),
            "std_normal": float(self.std_normal),
        }

    def native_write_back(self, state: dict) -> None:
        """Leave the fit as :meth:`update` would after the compiled loop's last sample
        (``state``: the loop's export of :meth:`native_spec`'s carried state)."""
        s = state
        self.theta = np.asarray(s["theta"], dtype=float)
        self.correction[:] = s["correction"]
        self.model_torque[:] = s["model_torque"]
        self._AA[...] = s["AA"]
        self._bb[:] = s["bb"]
        self._Yf[...] = s["Yf"]
        self._Y_prev = None if s["Y_prev"] is None else np.array(s["Y_prev"], dtype=float)
        self._k, self._s2 = int(s["k"]), float(s["s2"])
        self.weight, self.trusted = float(s["weight"]), bool(s["trusted"])
        self.std_normal = float(s["std_normal"])

    def params(self) -> dict:
        return {
            **super().params(),
            "memory": self.memory,
            "payload": self.payload,
            "friction": self.friction,
            "v_eps": self.v_eps,
            "ridge": self.ridge,
            "warmup": self.warmup,
            "trust": self.trust,
        }
