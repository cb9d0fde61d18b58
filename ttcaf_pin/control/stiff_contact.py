"""The stiff-contact force law's gains: the arm and the contact along the surface normal.

:func:`normal_axis` (the inner law seen along ``n``: kg, N s/m, N/m), :func:`force_law_gains`
(the PI gains of the identified force law, checked on the sampled normal loop) and the
closed-loop matrix they are checked on (:func:`normal_loop_matrix`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import ConfigurationError
from ..robot import Robot
from .gains import Gains

__all__ = ["NormalForceGains", "normal_axis", "normal_loop_matrix", "force_law_gains", "expm"]


@dataclass
class NormalForceGains:
    """The arm and contact along the surface normal, and the stiff-contact PI gains.

    Attributes:
        mass: Operational-space inertia along ``n``, ``Lambda_c = 1 / (n^T J M^-1 J^T n)`` (kg).
        damping: Damping of the inner law along ``n``, ``1 / (n^T J K^-1 J^T n)`` (N s/m).
        position_stiffness: Stiffness of the inner law along ``n``,
            ``1 / (n^T J (K Lambda)^-1 J^T n)`` (N/m).
        stiffness: Contact stiffness the gains are sized for (N/m).
        contact_damping: Contact damping (N s/m).
        observer_gain: Bandwidth of the force signal (1/s).
        k_p: Proportional gain on the force error (dimensionless).
        k_i: Integral gain on the force error (1/s).
        spectral_radius: Largest closed-loop eigenvalue modulus of the sampled normal loop.
    """

    mass: float
    damping: float
    position_stiffness: float
    stiffness: float
    contact_damping: float
    observer_gain: float
    k_p: float
    k_i: float
    spectral_radius: float


def expm(A: np.ndarray) -> np.ndarray:
    """Matrix exponential (scaling and squaring, Taylor to 18 terms): small matrices."""
    nrm = float(np.abs(A).sum(axis=1).max())
    s = max(0, int(math.ceil(math.log2(nrm))) + 1) if nrm > 0.5 else 0
    X = A / (2.0**s)
    E = np.eye(A.shape[0])
    term = np.eye(A.shape[0])
    for i in range(1, 19):
        term = term @ X / i
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


def normal_axis(robot: Robot, q, normal, K: np.ndarray, Lambda: np.ndarray) -> tuple:
    """``(Lambda_c, damping, position_stiffness)`` of the inner law along ``normal`` at ``q``.

    ``Lambda_c = 1 / (n^T J M^-1 J^T n)`` (kg); the inner law
    ``(0.5 Mdot + K)(e_dot + Lambda e)`` seen along ``n`` is a damper
    ``1 / (n^T J K^-1 J^T n)`` (N s/m) and a spring ``1 / (n^T J (K Lambda)^-1 J^T n)``
    (N/m).
    """
    t = robot.compute(q, np.zeros(robot.nv))
    n = np.asarray(normal, dtype=float)
    Jn = t.J.T @ n
    mass = 1.0 / float(Jn @ np.linalg.solve(t.M, Jn))
    damp = 1.0 / float(Jn @ np.linalg.solve(K, Jn))
    KL = K @ Lambda
    stiff = 1.0 / float(Jn @ np.linalg.solve(0.5 * (KL + KL.T), Jn))
    return mass, damp, stiff


def normal_loop_matrix(g: NormalForceGains, dt: float, position: bool = True) -> np.ndarray:
    """Closed-loop matrix of the sampled normal axis under the stiff-contact force law.

    States ``[x, x_dot, f_hat, I]``: the arm along ``n`` (mass ``Lambda_c``) on the
    contact ``k x + b x_dot``, driven over each period by the held
    ``u_k = f_d + k_p (f_d - f_hat_k) + I_k - c x_dot_k - s x_k`` (the inner law's
    sampled damper ``c`` and spring ``s``); the force signal
    ``f_hat_k = a f_hat_{k-1} + (1 - a) f_k`` (``a = 1 - K_O T``); the integrator
    ``I_{k+1} = I_k + T k_i (f_d - f_hat_k)``. Exact ZOH discretisation of the
    mechanics; ``f_d = 0`` (the matrix of the error dynamics).
    """
    m, k, b = g.mass, g.stiffness, g.contact_damping
    Ac = np.array([[0.0, 1.0], [-k / m, -b / m]])
    aug = np.zeros((3, 3))
    aug[:2, :2] = Ac * dt
    aug[1, 2] = dt / m
    E = expm(aug)
    Phi, Gam = E[:2, :2], E[:2, 2]
    a = max(0.0, 1.0 - g.observer_gain * dt)
    s = g.position_stiffness if position else 0.0
    # f_hat_k depends on x_k (current) -> write the update for z_k = [x, xd, fh_{k-1}, I]
    # fh_k = a fh_{k-1} + (1-a)(k x_k + b xd_k)
    fh = np.array([(1 - a) * k, (1 - a) * b, a, 0.0])
    u = -g.k_p * fh + np.array([-s, -g.damping, 0.0, 1.0])
    M = np.zeros((4, 4))
    M[:2, :2] = Phi
    M[:2, :] += np.outer(Gam, u)
    M[2] = fh
    M[3] = np.array([0.0, 0.0, 0.0, 1.0]) - dt * g.k_i * fh
    return M


def force_law_gains(
    robot: Robot,
    q,
    normal,
    gains: Gains,
    stiffness: float,
    contact_damping: float,
    observer_gain: float,
    dt: float,
) -> NormalForceGains:
    """PI gains of the stiff-contact force law, checked on the sampled loop.

    The contact along ``n`` is a mass-spring-damper: ``omega_n = sqrt(k / Lambda_c)``,
    ``zeta = (b + c) / (2 sqrt(k Lambda_c))`` (``c`` the inner law's damping along
    ``n``). The integral gain on the force error is
    ``k_i = min(K_O, 2 zeta omega_n) / 4`` (a crossover a quarter of the slower of
    the force signal's bandwidth and the contact's resonance half-width, so the
    resonance peak ``1 / (2 zeta)`` stays below one), ``k_p = 0``; it is halved
    until the closed-loop matrix of the sampled normal axis
    (:func:`normal_loop_matrix`) has a spectral radius below 0.999.

    Raises:
        ConfigurationError: The loop is unstable even without the integral (the
            sampled damping of the inner law on this contact: stiffness too high
            for the control period, ``omega_n T`` of order one).
    """
    m, c, s = normal_axis(robot, q, normal, gains.K, gains.Lambda)
    k, b = float(stiffness), float(contact_damping)
    wn = math.sqrt(k / m)
    zeta = (b + c) / (2.0 * math.sqrt(k * m))
    k_i = min(observer_gain, 2.0 * zeta * wn) / 4.0
    g = NormalForceGains(m, c, s, k, b, observer_gain, 0.0, k_i, 0.0)
    for _ in range(30):
        rad = float(np.max(np.abs(np.linalg.eigvals(normal_loop_matrix(g, dt)))))
        g.spectral_radius = rad
        if rad < 0.999:
            return g
        g.k_i *= 0.5
    g.k_i = 0.0
    rad = float(np.max(np.abs(np.linalg.eigvals(normal_loop_matrix(g, dt)))))
    g.spectral_radius = rad
    if rad >= 1.0:
        raise ConfigurationError(
            f"stiff-contact force law: the sampled normal loop is unstable on a {k:.3g} N/m "
            f"contact (Lambda_c = {m:.3g} kg, omega_n T = {wn * dt:.3g}, spectral radius "
            f"{rad:.4f}): raise control_rate or lower the gains K"
        )
    return g
