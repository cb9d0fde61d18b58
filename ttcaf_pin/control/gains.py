"""The gain rules of the built-in laws: :class:`Gains` of the inner law and the ``rho r`` term.

Gains in SI units: ``K`` N m s/rad, ``Lambda`` 1/s, ``K_delta`` ~1/N^2; the default rule
(:meth:`Gains.default_for`) scales ``K`` by the arm's inertia at the start and by the control
period (``docs/tuning.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import ConfigurationError
from ..robot import Robot

__all__ = ["KAPPA_T", "LAM_RATIO", "LAM_T_MAX", "Gains", "gain_matrix", "is_diagonal"]


def gain_matrix(x, n: int, what: str) -> np.ndarray:
    """``x`` as a finite positive definite ``n x n`` matrix (a scalar or ``n`` values: a diagonal).

    Raises:
        ConfigurationError: Wrong size, not finite, or not positive definite (names ``what``).
    """
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.ndim == 1:
        if a.size != n:
            raise ConfigurationError(f"{what} needs {n} diagonal values, got {a.size}")
        a = np.diag(a)
    if a.shape != (n, n) or not np.all(np.isfinite(a)):
        raise ConfigurationError(f"{what} must be a finite {n}x{n} matrix or {n} diagonal values")
    if np.any(np.linalg.eigvalsh(0.5 * (a + a.T)) <= 0):
        raise ConfigurationError(f"{what} must be positive definite")
    return a


def is_diagonal(a: np.ndarray) -> bool:
    """True when the matrix ``a`` has no off-diagonal entry."""
    return bool(np.count_nonzero(a - np.diag(np.diag(a))) == 0)


#: Default ``kappa T`` of :meth:`Gains.default_for` (dimensionless).
KAPPA_T = 0.1
#: Default ``lam / kappa`` of :meth:`Gains.default_for` (dimensionless).
LAM_RATIO = 1.0
#: Largest ``lam T`` :meth:`Gains.default_for` raises ``lam`` to on a stiff contact.
LAM_T_MAX = 0.5


@dataclass
class Gains:
    """Gains of the inner tracking law and of the ``rho r`` term.

    Attributes:
        K: (nv x nv) positive definite, N m s/rad.
        Lambda: (nv x nv) positive definite, 1/s.
        K_delta: (3 x 3) weight of ``Delta_f`` in the ``rho`` term, 1/N^2-ish.
        W: Bound ``W >= r^T J^T w`` of Theorem 2.2 (N m rad/s); 0 by default.
        rho: Enable the ``rho r`` term (the paper uses it; off for the ablation).
        rho_max: Saturation of ``||rho r||`` (N m), Remark 2.3.
        rho_bound_force_error: Also bound ``||rho r||`` by ``||J^T (f_d - f_hat)||``,
            the torque of the force error the term is meant to dominate.
        rho_r_min: ``rho r`` is switched off for ``||r|| <`` this (rad/s).
        rho_gain_max: Bound on the scalar ``|rho|`` (N m s/rad); ``inf``: none
            (the paper's). A negative ``rho`` removes damping along ``r``: with
            ``|rho| <= rho_gain_max < lambda_min(K)`` the sum ``K + rho I`` stays
            positive definite, so the term can never turn the inner loop unstable
            (on arms with light wrists ``rho_max`` alone cannot ensure that).
    """

    K: np.ndarray
    Lambda: np.ndarray
    K_delta: np.ndarray
    W: float = 0.0
    rho: bool = True
    rho_max: float = 1.0
    rho_r_min: float = 1e-6
    rho_bound_force_error: bool = True
    rho_gain_max: float = math.inf

    @classmethod
    def paper(cls, **overrides) -> Gains:
        """The paper's gains for the 2-link arm: K = diag(100, 80), Lambda = K_Delta = I."""
        base = dict(K=np.diag([100.0, 80.0]), Lambda=np.eye(2), K_delta=np.eye(3))
        base.update(overrides)
        return cls.make(2, **base)

    @classmethod
    def default_for(
        cls,
        robot: Robot,
        q,
        *,
        kappa: float | None = None,
        lam: float | None = None,
        dt: float = 1e-3,
        stiffness: float | None = None,
        normal=None,
        **overrides,
    ):
        """Default gains for any arm, scaled by its inertia at ``q`` and by the control period.

        ``K = kappa M(q)`` (``kappa`` 1/s: the rate at which ``r`` decays,
        ``M r' = -K r``, the same in every direction at ``q``; a *diagonal*
        ``kappa diag(M)`` is not enough on arms with strongly coupled light
        wrists, where ``M^-1 K`` then has eigenvalues far above ``kappa`` and the
        1 kHz loop goes unstable), ``Lambda = lam I`` (1/s), ``K_Delta = I``.
        Defaults (``docs/tuning.md``): ``kappa = KAPPA_T / dt`` (``kappa T = 0.1``:
        100 1/s at 1 kHz, a tenth of the sampling rate, far inside the sampled
        inner loop's limit ``kappa T < 2``) and ``lam = LAM_RATIO * kappa`` (``= kappa``:
        ``e`` and ``r`` decay at the same rate). Along the contact normal the inner
        law is a spring ``kappa lam Lambda_c`` (N/m) in parallel with the contact:
        every error of the force estimate moves the contact force by
        ``k / (kappa lam Lambda_c)`` times itself, so a stiff inner loop is what
        makes a sensorless estimate usable on a light arm. Hence, given the
        believed contact ``stiffness`` (N/m) and the surface ``normal``, ``lam``
        (when not given) is raised to ``k / (kappa Lambda_c)`` where that is larger
        (the inner law at least as stiff as the contact along the normal), at most
        ``LAM_T_MAX / dt`` (``lam T = 0.5``).
        ``rho_max`` is 1 % of the smallest effort limit (1 N m if unlimited) and
        ``rho_gain_max = lambda_min(K) / 2``: the ``rho r`` term removes at most
        half of the damping ``K`` in any direction (without that bound it spun
        the xarm7's last joint, inertia 1e-4 kg m^2, past 30 rad/s in 0.4 s).
        """
        if not (math.isfinite(dt) and dt > 0):
            raise ConfigurationError(f"control period dt must be > 0 s, got {dt!r}")
        kappa = KAPPA_T / dt if kappa is None else kappa
        M = robot.compute(q, np.zeros(robot.nv)).M
        if lam is None:
            lam = LAM_RATIO * kappa
            if stiffness is not None and normal is not None and stiffness > 0 and kappa > 0:
                Jn = robot.frame_jacobian(q).T @ np.asarray(normal, dtype=float)
                w = float(Jn @ np.linalg.solve(0.5 * (M + M.T), Jn))  # 1 / Lambda_c
                if w > 1e-12:
                    lam = min(max(lam, stiffness * w / kappa), max(lam, LAM_T_MAX / dt))
        eff = robot.effort_limit[np.isfinite(robot.effort_limit)]
        K = kappa * 0.5 * (M + M.T)
        base = dict(
            K=K,
            Lambda=lam * np.eye(robot.nv),
            K_delta=np.eye(3),
            rho_max=0.01 * float(eff.min()) if eff.size else 1.0,
        )
        if "K" not in overrides:
            base["rho_gain_max"] = 0.5 * float(np.linalg.eigvalsh(K).min())
        base.update(overrides)
        return cls.make(robot.nv, **base)

    @classmethod
    def make(cls, nv: int, **kw) -> Gains:
        """Checked gains for an arm of ``nv`` joints (matrices or diagonal values)."""
        kw["K"] = gain_matrix(kw["K"], nv, "gain K")
        kw["Lambda"] = gain_matrix(kw["Lambda"], nv, "gain Lambda")
        kw["K_delta"] = gain_matrix(kw.get("K_delta", np.eye(3)), 3, "gain K_delta")
        for k in ("W", "rho_max", "rho_r_min", "rho_gain_max"):
            if k in kw and not (math.isfinite(kw[k]) and kw[k] >= 0):
                raise ConfigurationError(f"gain {k} must be finite and >= 0, got {kw[k]!r}")
        return cls(**kw)
