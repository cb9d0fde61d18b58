"""The local normal of an unknown surface, estimated online from the contact itself.

While the tool slides on a surface, two things point at its outward normal ``n``
(unit, world axes):

* **the contact force.** The force on the surface (N, world) is ``f = -f_n n + f_t``:
  the normal force ``f_n`` (N, pressing positive) along ``-n`` plus Coulomb friction
  ``f_t`` along the sliding velocity ``v`` (m/s, world; the friction on the tool opposes
  its motion). Removing the component along ``v_hat = v / |v|`` removes the friction
  whatever ``mu``: ``f_perp = f - (f . v_hat) v_hat`` is along ``-n``. At rest there is
  no ``v_hat`` and static friction may point anywhere inside its cone: ``f``'s own
  direction is then used with a small weight only (``rest_weight``);
* **the motion constraint.** A point that stays on the surface moves tangent to it:
  ``n . v_hat = 0``. On a straight path it fixes ``n`` in the plane normal to the path;
  the force fixes the rest.

Both are combined in an exponentially forgetting least squares over unit ``n``:

    minimise  sum_k lambda^(K-k) [ w_f |n x u_k|^2 + w_v (n . v_hat_k)^2 ]
              + w_0 |n x n_0|^2,        u_k = f_perp,k / |f_perp,k|

that is ``n^T A n`` with ``A = sum lambda^(K-k) [w_f (I - u u^T) + w_v v_hat v_hat^T] +
w_0 (I - n_0 n_0^T)``: ``n`` is the eigenvector of the 3x3 matrix ``A`` of its smallest
eigenvalue, its sign chosen along the previous estimate. ``n_0`` is the initial guess
(``w_0``: a weak prior, in samples, that only fixes unexcited directions);
``lambda = exp(-T / memory)`` per accepted sample of period ``T`` (s).

A sample is accepted only in contact (``|f| > f_min``, N); its velocity enters (both the
friction correction and the constraint) only while sliding, with a speed tangent to the
current estimate above ``v_min`` (m/s): during the approach and the force ramp the tool
moves along the normal, which the constraint must not see.
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import ConfigurationError
from ..validate import nonnegative, positive

__all__ = ["SurfaceNormalEstimator"]


class SurfaceNormalEstimator:
    """Online estimate of a surface's outward normal (module docstring).

    Args:
        normal: The initial guess ``n_0`` (any non-zero vector, normalised).
        dt: Sample period ``T`` (s).
        memory: Time constant of the forgetting (s of accepted samples; default 2).
        f_min: Smallest force magnitude that counts as contact (N; default 0.5).
        v_min: Smallest sliding speed for the friction correction and the motion
            constraint (m/s; default 5e-3).
        force_weight, motion_weight: ``w_f`` and ``w_v`` (default 1 and 1).
        rest_weight: Weight of a sample's raw force direction at rest, relative to
            ``w_f`` (default 0.02: friction makes it unreliable inside its cone).
        prior_weight: ``w_0`` (samples; default 1).

    Attributes:
        normal: The current estimate (3, unit, world), ``n_0`` before any sample.
        samples: Accepted samples so far; ``sliding``: those with a usable velocity.
    """

    def __init__(
        self,
        normal,
        dt: float,
        *,
        memory: float = 2.0,
        f_min: float = 0.5,
        v_min: float = 5e-3,
        force_weight: float = 1.0,
        motion_weight: float = 1.0,
        rest_weight: float = 0.02,
        prior_weight: float = 1.0,
    ):
        n0 = np.asarray(normal, dtype=float).reshape(3)
        norm = float(np.linalg.norm(n0))
        if not (math.isfinite(norm) and norm > 0.0):
            raise ConfigurationError(
                f"the initial normal must be a non-zero vector, got {normal!r}"
            )
        self.n0 = n0 / norm
        self.dt = positive("surface normal", "dt", dt)
        self.memory = positive("surface normal", "memory", memory)
        self.f_min = nonnegative("surface normal", "f_min", f_min)
        self.v_min = positive("surface normal", "v_min", v_min)
        self.w_f = nonnegative("surface normal", "force_weight", force_weight)
        self.w_v = nonnegative("surface normal", "motion_weight", motion_weight)
        self.w_rest = nonnegative("surface normal", "rest_weight", rest_weight)
        self.w_0 = positive("surface normal", "prior_weight", prior_weight)
        self.lam = math.exp(-self.dt / self.memory)
        self._prior = self.w_0 * (np.eye(3) - np.outer(self.n0, self.n0))
        self.reset()

    def reset(self) -> None:
        """Forget every sample: back to ``n_0``."""
        self.A = np.zeros((3, 3))
        self.normal = self.n0.copy()
        self.samples = 0
        self.sliding = 0

    def update(self, f, v) -> bool:
        """Take one sample: the force on the surface ``f`` (3, world, N) and the contact
        point's velocity ``v`` (3, world, m/s). Returns whether it was accepted."""
        f = np.asarray(f, dtype=float)
        v = np.asarray(v, dtype=float)
        fm = math.sqrt(float(f @ f))
        if not (fm > self.f_min) or not math.isfinite(fm + float(v @ v)):
            return False
        n = self.normal
        vt = v - float(v @ n) * n  # the speed tangent to the current estimate
        A = self.A
        A *= self.lam
        if math.sqrt(float(vt @ vt)) > self.v_min:
            vh = v / math.sqrt(float(v @ v))
            u = f - float(f @ vh) * vh  # friction removed
            um = math.sqrt(float(u @ u))
            if um > 1e-12:
                u /= um
                A += self.w_f * (np.eye(3) - np.outer(u, u))
            A += self.w_v * np.outer(vh, vh)
            self.sliding += 1
        else:
            u = f / fm
            A += (self.w_rest * self.w_f) * (np.eye(3) - np.outer(u, u))
        self.samples += 1
        w, V = np.linalg.eigh(A + self._prior)
        m = V[:, 0]
        self.normal = m if float(m @ n) >= 0.0 else -m
        return True

    def angle_to(self, normal) -> float:
        """The angle (degrees) between the estimate and ``normal`` (any non-zero vector)."""
        t = np.asarray(normal, dtype=float)
        c = float(self.normal @ t) / float(np.linalg.norm(t))
        return math.degrees(math.acos(min(1.0, max(-1.0, c))))
