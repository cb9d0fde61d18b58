"""The local normal of an unknown surface, estimated online from the contact itself.

While the tool slides on a surface, two things point at its outward normal ``n``
(unit, world axes):

* **the contact force.** The force on the surface (N, world) is ``f = -f_n n + f_t``:
  the normal force ``f_n`` (N, pressing positive) along ``-n`` plus Coulomb friction
  ``f_t`` along the sliding direction ``t`` (the friction on the tool opposes its
  motion). Whatever ``mu``, ``f`` lies in the plane of ``n`` and ``t``: ``n`` is normal
  to ``b = f x t / |f x t|``, ``(n . b)^2 = 0``. That fixes ``n`` about the sliding
  direction only: a tilt of ``n`` towards ``t`` changes nothing in it (the friction's
  size is unknown). ``t = v_t / |v_t|`` is the direction of the velocity ``v`` in the
  plane tangent to the current estimate: a tilt of the estimate towards ``t`` tilts
  ``t`` in the same plane and leaves ``b`` as it is. (Removing ``f``'s part along ``t``,
  or along ``v / |v|``, and taking the rest as ``-n`` instead would either confirm the
  current estimate whatever it is, or, with a penetration rate in ``v``, take part of
  the normal force out with the friction.)
  At rest there is no sliding direction and static friction may point anywhere inside
  its cone: ``f``'s own direction, ``|n x f / |f||^2``, enters with a small weight
  (``rest_weight``), and only until the first sliding sample: it is the only
  information while the force ramps up at rest, and fades out after it (over
  ``rest_memory``, default a quarter of ``memory``: long enough to carry the estimate
  through the first slow sliding samples, whose motion says little, short enough not
  to bias it), for it is biased by the friction: pressing along the guess on a tilted
  surface, static friction holds the tangential part and the force points along the
  push, the guess, not the normal (and at the strokes' ends the friction points
  anywhere);
* **the motion constraint.** A point that stays on the surface moves tangent to it:
  ``n . v_hat = 0``. It fixes the tilt towards the sliding direction the force leaves
  free. ``v`` must be the velocity of the contact point *on* the surface: a penetration
  rate ``delta'`` left in it reads as a tilt of ``atan(delta' / |v_t|)`` (the caller
  removes it: :mod:`~ttcaf_pin.estimation.tracking`).

Both are combined in an exponentially forgetting least squares over unit ``n``:

    minimise  sum_k lambda^(K-k) [ w_f (n . b_k)^2 + w_v,k (n . v_hat_k)^2 ]
              + w_0 |n x n_0|^2 + w_rest w_f sum_rest mu_k |n x u_k|^2

(rest samples before the first sliding one only; ``mu_k`` their forgetting, faster once
sliding: ``rest_memory``)

that is ``n^T A n`` with a 3x3 matrix ``A`` (``u = f / |f|``; ``w_0 (I - n_0 n_0^T)``
the prior): ``n`` is the eigenvector of ``A`` of its smallest eigenvalue. ``n_0`` is the
initial guess (``w_0``: a weak prior, in samples, that only fixes unexcited
directions); ``lambda = exp(-T / memory)`` per accepted sample of period ``T`` (s).

**Sign.** The cost fixes ``n`` up to its sign; the sign is chosen along the guess,
``n . n_0 > 0``: the arm comes in along ``-n_0`` and touches the surface's outer side, so
its outward normal is less than 90 degrees from ``n_0``. (Along the previous estimate
instead, one estimate that passed near 90 degrees would stay flipped for good.)

**Weight of the motion.** What is left of the normal velocity in ``v`` (``v_error``,
m/s: the part of the penetration rate the caller may not have removed) tilts a sample's
constraint by ``v_error / |v_t|``: slow sliding says little. A sliding sample's
constraint is weighted ``w_v,k = w_v |v_t|^2 / (|v_t|^2 + v_1^2)``, ``v_1 = v_error /
tan 1 deg``: full where that tilt is below a degree, as ``|v_t|^2`` below (an inverse
variance). The first slow samples of a stroke then cannot swing the estimate.

A sample is accepted only in contact (``|f| > f_min``, N); it counts as *at rest* below
a tenth of ``v_min`` (the whole velocity), as *sliding* with a speed tangent to the
*guess* above ``v_min`` (m/s) **and** larger than the speed along it (``|v . n_0| <
|v - (v . n_0) n_0|``: the motion less than 45 degrees off the guessed plane). During
the approach, the force ramp and an impact's rebound the tool moves along the guessed
normal, which the constraint must not see: such a motion, with the small tangent part
the guess's tilt gives it, would otherwise enter as a sliding direction and pull the
estimate towards the tangent plane. The test is on the guess, not on the current
estimate: an estimate that went wrong would otherwise refuse the very sliding that
corrects it (the truth must be within 45 degrees of the guess). A sample that is
neither (moving, but slowly or along the normal) brings nothing: slow sliding has
kinetic friction in the force, ``atan(mu)`` off the normal, along a direction ``v``
does not give reliably.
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
        rest_weight: Weight of a sample's raw force direction at rest (before the first
            sliding sample), relative to ``w_f`` (default 0.02: friction makes it
            unreliable inside its cone).
        prior_weight: ``w_0`` (samples; default 1e-3: it only fixes directions no sample
            excites, and must not pull the estimate to the guess, which is off by the tilt).
        rest_memory: Time constant (s) over which the rest samples fade out once the
            tool slides (default ``memory / 4``).
        v_error: The normal velocity that may be left in ``v`` (m/s; default 0): a
            sliding sample's motion constraint is weighted ``w_v |v_t|^2 / (|v_t|^2 +
            (v_error / tan 1 deg)^2)``, full only where that velocity tilts it by less
            than 1 degree (module docstring).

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
        prior_weight: float = 1e-3,
        v_error: float = 0.0,
        rest_memory: float | None = None,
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
        self.v_error = nonnegative("surface normal", "v_error", v_error)
        self._v_full2 = (self.v_error / math.tan(math.radians(1.0))) ** 2
        self.lam = math.exp(-self.dt / self.memory)
        self.rest_memory = (
            0.25 * self.memory
            if rest_memory is None
            else positive("surface normal", "rest_memory", rest_memory)
        )
        self._lam_rest = math.exp(-self.dt / self.rest_memory)
        self._v_rest2 = (0.1 * self.v_min) ** 2
        self._prior = self.w_0 * (np.eye(3) - np.outer(self.n0, self.n0))
        self.reset()

    def reset(self) -> None:
        """Forget every sample: back to ``n_0``."""
        self.A = np.zeros((3, 3))
        self.A_rest = np.zeros((3, 3))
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
        vtm = math.sqrt(float(vt @ vt))
        g = float(v @ self.n0)  # along the guess: the approach's and the ramp's motion
        gt = math.sqrt(max(float(v @ v) - g * g, 0.0))
        A = self.A
        A *= self.lam
        if gt > self.v_min and abs(g) < gt and vtm > 1e-9:  # sliding (module docstring)
            vh = v / math.sqrt(float(v @ v))
            th = vt / vtm  # the sliding direction in the estimated tangent plane
            b = np.cross(f, th)  # n lies in span(f, th), whatever the friction
            bm = math.sqrt(float(b @ b))
            if bm > 1e-12:
                b /= bm
                A += self.w_f * np.outer(b, b)
            A += (self.w_v * vtm * vtm / (vtm * vtm + self._v_full2)) * np.outer(vh, vh)
            self.sliding += 1
        elif self.sliding == 0 and float(v @ v) < self._v_rest2:
            # at rest, before any sliding: the force's own direction
            u = f / fm
            R = self.A_rest
            R *= self.lam
            R += (self.w_rest * self.w_f) * (np.eye(3) - np.outer(u, u))
        self.samples += 1
        if self.sliding > 0:  # the rest samples fade out (module docstring)
            self.A_rest *= self._lam_rest
        M = A + self._prior + self.A_rest
        w, V = np.linalg.eigh(M)
        m = V[:, 0]
        self.normal = m if float(m @ self.n0) >= 0.0 else -m  # the outer side (docstring)
        return True

    def native_state(self) -> dict:
        """Settings and state for the compiled tracker (``src/tracking.hpp``)."""
        return {
            "n0": np.array(self.n0, dtype=float),
            "normal": np.array(self.normal, dtype=float),
            "f_min": float(self.f_min),
            "v_min": float(self.v_min),
            "w_f": float(self.w_f),
            "w_v": float(self.w_v),
            "w_rest": float(self.w_rest),
            "v_full2": float(self._v_full2),
            "lam": float(self.lam),
            "lam_rest": float(self._lam_rest),
            "v_rest2": float(self._v_rest2),
            "prior": np.array(self._prior, dtype=float),
            "A": np.array(self.A, dtype=float),
            "A_rest": np.array(self.A_rest, dtype=float),
            "samples": int(self.samples),
            "sliding": int(self.sliding),
        }

    def native_write_back(self, state: dict) -> None:
        """Take the compiled tracker's state (its ``ne_*`` entries)."""
        self.A[:], self.A_rest[:] = state["ne_A"], state["ne_A_rest"]
        self.normal = np.array(state["ne_normal"], dtype=float)
        self.samples, self.sliding = int(state["ne_samples"]), int(state["ne_sliding"])

    def angle_to(self, normal) -> float:
        """The angle (degrees) between the estimate and ``normal`` (any non-zero vector)."""
        t = np.asarray(normal, dtype=float)
        c = float(self.normal @ t) / float(np.linalg.norm(t))
        return math.degrees(math.acos(min(1.0, max(-1.0, c))))
