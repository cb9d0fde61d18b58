"""Approach phase: come in along the surface normal, detect contact, ramp the force, track.

Without it a run starts on the surface, already at the desired force. With
``[task] approach = d`` (m) the reference instead

1. **approach**: starts ``d`` off the believed surface above the path start
   (along the outward normal) and moves in along ``-n``: a smooth speed-up to
   ``speed``, a cruise, a slow-down to the *contact speed* a little before the
   believed surface (``margin``), then a creep at that speed;
2. **ramp**: when the estimated normal force ``-f_hat . n`` exceeds
   ``threshold`` (the estimate of the previous sample), the reference leaves
   the line at its current depth, velocity and acceleration and reaches the
   path's starting penetration ``delta_d(0)`` with a quintic (zero velocity and
   acceleration at the end; duration below); the desired force follows the
   believed contact law along it;
3. **track**: the planned joint trajectory, with task time ``t - t_track``.

If the creep reaches ``overrun`` past the believed start penetration without a
detection, the ramp starts there (the result says so in its warnings).

**An unknown surface** (``search``, set by ``[belief] shape = "unknown"``): the believed
plane is only a guess; the surface may be anywhere from the start (``d`` off the guess)
to ``search`` (m) past it. The approach then

- cannot slow down before a surface it does not know: it comes in at the contact speed
  all along (``speed = contact_speed``, default the impact rule below without the
  ``delta_d(0) / 0.1 s`` term, which assumed the reference would go on to the believed
  start penetration);
- creeps on to ``search`` past the guessed plane (not ``overrun``);
- on detection re-anchors on the contact: the surface is taken where the believed law
  gives the threshold force, ``s_c = s - F^-1(threshold)`` (``s`` the reference depth at
  detection), and the ramp reaches ``s_c + delta_d(0)`` (not the guess's
  ``delta_d(0)``); :attr:`~ApproachReference.shift` is ``s_c``, where the controller's
  tracking starts (the surface tracker's position prior). Without a detection the
  ramp starts at the end of the search, with a warning naming ``task.contact_search``.

**Realistic signals** (``hold``): a robot's observer must measure the noise of its
signals before it can tell a contact from it. With ``[simulation] measurement =
"realistic"`` and the momentum observer's gain left to the run
(:mod:`~ttcaf_pin.realdata.probe`), the reference holds still at its start for the probe
(``hold``, :func:`~ttcaf_pin.realdata.probe.hold_seconds`: 2.5 s, at most a tenth of the
run), detection off; the probe's gain comes from the *tracking* task's force rate (the
approach's desired force is 0 until the contact). Once the gain ``K_O`` is known
(:meth:`ApproachReference.observer_gain_chosen`), a contact must keep the estimate above
the threshold for ``ceil(1 / (K_O T))`` samples, one time constant of the observer: the
noise's excursions (a stale sample and the observer's answer to it) are shorter. Exact
signals: no hold, one sample above the threshold, as before.

Default rules (derived from the arm and the task, not tuned on one case):

- ``speed = min(0.05 m/s, d / 0.5 s)``, speed-up and slow-down 0.2 s each;
- contact speed ``v_c = min(speed, 0.5 f_d(0) / sqrt(k_b Lambda_n), delta_d(0) / 0.1 s)``
  (at least 0.2 mm/s): the peak force of an undamped impact of the normal
  operational-space inertia ``Lambda_n = (n^T J M^-1 J^T n)^-1`` (at the path
  start) on the believed stiffness ``k_b`` (local, at ``delta_d(0)``) is
  ``v sqrt(k Lambda)``: half the first desired force; and a position-controlled
  arm that keeps following the reference reaches ``f_d(0)`` 0.1 s after the
  touch, time for the estimate to see it;
- ``margin = min(d / 2, max(0.5 mm, 4 delta_d(0)))``; ``threshold = 0.2 f_d(0)``;
  ``overrun = 2 delta_d(0) + 2 mm``;
- the ramp lasts ``ramp_time = 0.5 s`` at most: when the reference still moves
  in at detection, ``min(ramp_time, 2 gap / v)`` (``gap`` to ``delta_d(0)``,
  about a constant deceleration, so that it does not overshoot), 0.1 s when it
  is already past ``delta_d(0)``.

The object is a drop-in :class:`~ttcaf_pin.task.spec.TaskReference` for the
controller (``plane``, ``belief``, ``force``, ``point``, ``penetration``,
``desired_force``, ``hints``) whose time base is the run's: the desired force
is 0 during the approach. The controller asks :meth:`ApproachReference.joint_reference`
for its joint reference once per sample (this is the state machine); the
joint samples of the approach line are solved once, at construction, on a
uniform depth grid through the planned trajectory's first sample, and
evaluated by a second-order Taylor step from the nearest grid point.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..contact import HuntCrossley, KelvinVoigt, Spring
from ..exceptions import ConfigurationError, UnreachablePath
from ..robot import Robot
from .ik import inverse_kinematics
from .spec import TaskReference
from .trajectory import JointTrajectory

__all__ = ["ApproachReference", "PhasedForce", "PHASES"]

#: Phase names, in order.
PHASES = ("approach", "ramp", "track")


class PhasedForce:
    """``task.force`` seen on the run's clock: 0 before contact, the ramp, then ``f_d`` (N)."""

    def __init__(self, owner: ApproachReference):
        self._o = owner
        self.max = owner.track.force.max

    def value(self, t: float) -> float:
        return self._o._force(t)[0]

    def rate(self, t: float) -> float:
        return self._o._force(t)[1]

    def accel(self, t: float) -> float:
        return self._o._force(t)[2]


#: The old private name (``ttcaf_pin.approach._PhasedForce``), kept for its importers.
_PhasedForce = PhasedForce


def _quintic(s0, v0, a0, s1, T):
    """Coefficients of s(tau) on [0, T] from (s0, v0, a0) to (s1, 0, 0)."""
    A = np.array(
        [[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4], [6 * T, 12 * T**2, 20 * T**3]]
    )
    b = np.array([s1 - s0 - v0 * T - 0.5 * a0 * T * T, -v0 - a0 * T, -a0])
    c3, c4, c5 = np.linalg.solve(A, b)
    return (s0, v0, 0.5 * a0, c3, c4, c5)


class ApproachReference:
    """A task reference with an approach, a contact detection and a force ramp in front.

    Args:
        robot: The arm.
        task: The tracking task (its time 0 is the start of tracking).
        trajectory: The planned joint trajectory of ``task``.
        distance: Start this far off the believed surface (m, > 0).
        speed: Largest approach speed (m/s); default ``min(0.05, distance / 0.5)``.
        contact_speed: Speed at the believed surface (m/s); default derived (module doc).
        threshold: Estimated normal force that means contact (N); default ``0.2 f_d(0)``.
        ramp_time: Duration of the force ramp (s); default 0.5.
        search: An unknown surface: creep this far past the believed plane (m, > 0) and
            re-anchor on the detected contact (module docstring); ``None``: the
            believed plane is the surface.
        hold: Stay still at the start this long (s, >= 0) before moving in, contact
            detection off meanwhile: the time a robot's observer takes to measure the
            noise of its signals before it can tell a contact from it (module doc).

    Attributes (after a run): ``t_contact`` (detection time, s), ``t_track``
    (tracking start, s), ``detected`` (``False`` when the creep ran out),
    ``phase`` (current phase name), ``p_ref`` (current reference point), ``shift``
    (the detected surface's depth below the believed plane, m; 0 unless ``search``).
    """

    def __init__(
        self,
        robot: Robot,
        task: TaskReference,
        trajectory: JointTrajectory,
        distance: float,
        *,
        speed: float | None = None,
        contact_speed: float | None = None,
        threshold: float | None = None,
        ramp_time: float = 0.5,
        search: float | None = None,
        hold: float = 0.0,
    ):
        if not (math.isfinite(hold) and hold >= 0):
            raise ConfigurationError(f"approach hold must be >= 0 s, got {hold!r}")
        self.hold = float(hold)
        self.confirm_samples = 1  # :meth:`observer_gain_chosen`
        if search is not None and not (math.isfinite(search) and search > 0):
            raise ConfigurationError(f"contact_search must be > 0, got {search!r}")
        self.search = None if search is None else float(search)
        for name, val in (("approach", distance), ("approach ramp_time", ramp_time)):
            if not (math.isfinite(val) and val > 0):
                raise ConfigurationError(f"{name} must be > 0, got {val!r}")
        self.robot, self.track, self.traj = robot, task, trajectory
        self.plane, self.path, self.belief = task.plane, task.path, task.belief
        # on a curved surface the controller reads the local normal (normal(t)) each sample
        self.curved = bool(getattr(task, "curved", False))
        self.force = PhasedForce(self)
        self.dt = trajectory.dt
        self.distance = float(distance)
        n = task.plane.normal
        self._n = n
        self.s0 = float(task.penetration(0.0)[0])  # depth of the tracking start (m)
        f0 = float(task.force.value(0.0))
        self.f0 = f0
        self.speed = float(speed) if speed is not None else min(0.05, self.distance / 0.5)
        self.lambda_n = self._normal_inertia(trajectory.q[0])
        if contact_speed is None:
            k_b = float(task.belief.stiffness(max(self.s0, 1e-9)))
            v_c = 0.5 * f0 / math.sqrt(max(k_b, 1e-12) * self.lambda_n) if f0 > 0 else self.speed
            if self.s0 > 0 and self.search is None:
                v_c = min(v_c, self.s0 / 0.1)
            contact_speed = min(self.speed, max(v_c, 2e-4))
        self.contact_speed = float(contact_speed)
        if self.search is not None and speed is None:  # no slow-down before an unknown surface
            self.speed = self.contact_speed
        self.threshold = float(threshold) if threshold is not None else 0.2 * f0
        self.ramp_time = float(ramp_time)
        for name, val in (
            ("approach_speed", self.speed),
            ("contact_speed", self.contact_speed),
            ("contact_threshold", self.threshold),
        ):
            if not (math.isfinite(val) and val > 0):
                raise ConfigurationError(f"{name} must be > 0, got {val!r}")
        self.margin = min(0.5 * self.distance, max(5e-4, 4.0 * self.s0))
        self.overrun = 2.0 * self.s0 + 2e-3 if self.search is None else self.search - self.s0
        self.shift = 0.0
        self._profile()
        self._line()
        self.reset()

    # ------------------------------------------------------------ planning
    def _normal_inertia(self, q) -> float:
        """``Lambda_n = (n^T J M^-1 J^T n)^-1`` (kg) at ``q``."""
        t = self.robot.compute(q, np.zeros(self.robot.nv))
        Jn = self._n @ t.J
        return 1.0 / float(Jn @ np.linalg.solve(t.M, Jn))

    def _profile(self) -> None:
        """Depth ``s(t)`` of the approach (m below the believed surface), sampled at dt."""
        dt, d, m = self.dt, self.distance, self.margin
        vmax, vc, T = self.speed, max(min(self.contact_speed, self.speed), 0.0), 0.2
        # Distance of speed-up + slow-down at vmax; lower vmax when d - m is shorter.
        free = d - m
        need = 0.5 * vmax * T + 0.5 * (vmax + vc) * T
        if need > free:
            vmax = max(vc, (free - 0.5 * vc * T) / T)
        cruise = max(0.0, free - 0.5 * vmax * T - 0.5 * (vmax + vc) * T) / vmax
        t1, t2, t3 = T, T + cruise, 2 * T + cruise
        s_end = self.s0 + self.overrun
        creep = (s_end + m) / vc if vc > 0 else 0.0
        n = int(math.ceil((t3 + creep) / dt)) + 2
        t = np.arange(n) * dt
        v = np.where(
            t < t1,
            vmax * 0.5 * (1 - np.cos(np.pi * np.clip(t / t1, 0, 1))),
            np.where(
                t < t2,
                vmax,
                np.where(
                    t < t3,
                    vc + (vmax - vc) * 0.5 * (1 + np.cos(np.pi * np.clip((t - t2) / T, 0, 1))),
                    vc,
                ),
            ),
        )
        s = -d + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
        keep = np.nonzero(s <= s_end)[0]
        last = int(keep[-1]) + 1 if keep.size else 1
        s, v = s[:last], v[:last]
        a = np.gradient(v, dt) if last > 2 else np.zeros(last)
        # the hold: the start repeated, detection off until its end (``hold_samples``)
        self.hold_samples = h = int(round(self.hold / dt))
        if h:
            s = np.concatenate([np.full(h, s[0]), s])
            v = np.concatenate([np.zeros(h), v])
            a = np.concatenate([np.zeros(h), a])
            last += h
        self._S, self._Sd, self._Sdd = s, v, a
        self.approach_duration = float((last - 1) * dt)

    def _line(self) -> None:
        """Joint samples along the approach line on a uniform depth grid.

        The grid passes through ``s0`` with ``q = trajectory.q[0]``; each point is
        solved by Newton from its neighbour at the track's orientation.
        """
        robot, n = self.robot, self._n
        dim = 6 if robot.nv >= 6 else 3
        p0 = self.path.position(0.0)
        q0 = self.traj.q[0]
        R = robot.frame_pose(q0).rotation if dim == 6 else None
        s_min, s_max = -self.distance - 1e-3, self.s0 + self.overrun + 1e-3
        if self.search is not None:  # the ramp re-anchored at the end of the search
            s_max += max(self.s0, 0.0)
        ds = min(5e-4, self.distance / 50.0)
        j_lo = int(math.floor((s_min - self.s0) / ds))
        j_hi = int(math.ceil((s_max - self.s0) / ds))
        count = j_hi - j_lo + 1
        Q = np.zeros((count, robot.nq))
        dQ = np.zeros((count, robot.nv))
        col = np.zeros(dim)
        col[:3] = -n
        i0 = -j_lo
        Q[i0] = q0
        for rng in (range(i0 - 1, -1, -1), range(i0 + 1, count)):
            q = q0
            for i in rng:
                s = self.s0 + (i + j_lo) * ds
                try:
                    q = inverse_kinematics(
                        robot, p0 - n * s, R, q, tol=1e-11, max_iter=30, wrap=False
                    )
                except UnreachablePath as exc:
                    raise UnreachablePath(f"approach line at {s * 1e3:.1f} mm: {exc}") from None
                Q[i] = q
        for i in range(count):
            J = pin.computeFrameJacobian(
                robot.model, robot.data, Q[i], robot.frame_id, pin.LOCAL_WORLD_ALIGNED
            )[:dim]
            dQ[i] = np.linalg.pinv(J, rcond=1e-10) @ col
        ang = np.array([robot.angles_from_q(x) for x in Q])
        bad = (ang < robot.lower - 1e-9) | (ang > robot.upper + 1e-9)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise UnreachablePath(
                f"approach line leaves the joint limits {(self.s0 + (i + j_lo) * ds) * 1e3:.1f} mm "
                f"below the surface: joint {robot.joint_names[j]!r} = {ang[i, j]:.4f}"
            )
        self._Q, self._dQ = Q, dQ
        self._ddQ = np.gradient(dQ, ds, axis=0) if count > 2 else np.zeros_like(dQ)
        self._ds, self._s_lo = ds, self.s0 + j_lo * ds
        self._count = count

    @property
    def q_start(self) -> np.ndarray:
        """Configuration at the start of the approach (``distance`` off the surface)."""
        return self._q_at(self._S[0])

    # ------------------------------------------------------------ run state
    def reset(self) -> None:
        """Back to the start of the approach (called by ``Controller.reset``)."""
        self.phase = "approach"
        self._above = 0  # consecutive samples above the threshold
        self.t_contact = math.inf
        self.t_track = math.inf
        self.detected = False
        self._ramp = None
        self._ramp_T = self.ramp_time
        self.shift = 0.0
        self.p_ref = self.path.position(0.0) - self._n * self._S[0]

    def observer_gain_chosen(self, gain: float) -> None:
        """The observer's gain (1/s) is known (a probe chose it at the end of the hold): a
        contact must then hold the estimate above the threshold for one of its time
        constants, ``ceil(1 / (gain T))`` samples, where the noise's excursions (stale
        samples, the observer's response to them) last less."""
        self.confirm_samples = max(1, math.ceil(1.0 / (float(gain) * self.dt)))

    @property
    def tracking(self) -> bool:
        return self.phase == "track"

    def _q_at(self, s: float) -> np.ndarray:
        i = int(round((s - self._s_lo) / self._ds))
        i = 0 if i < 0 else (self._count - 1 if i >= self._count else i)
        h = s - (self._s_lo + i * self._ds)
        return self.robot.integrate(self._Q[i], self._dQ[i] * h + 0.5 * self._ddQ[i] * h * h)

    def _joint_at(self, s: float, sd: float, sdd: float):
        i = int(round((s - self._s_lo) / self._ds))
        i = 0 if i < 0 else (self._count - 1 if i >= self._count else i)
        h = s - (self._s_lo + i * self._ds)
        dq = self._dQ[i] + self._ddQ[i] * h
        q = self.robot.integrate(self._Q[i], self._dQ[i] * h + 0.5 * self._ddQ[i] * h * h)
        return q, dq * sd, self._ddQ[i] * (sd * sd) + dq * sdd

    def depth(self, t: float) -> tuple[float, float, float]:
        """``(s, s_dot, s_ddot)`` before tracking (m below the believed surface, m/s, m/s^2)."""
        if t >= self.t_contact:
            c = self._ramp
            tau = min(t - self.t_contact, self._ramp_T)
            s = c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))))
            sd = c[1] + tau * (2 * c[2] + tau * (3 * c[3] + tau * (4 * c[4] + tau * 5 * c[5])))
            sdd = 2 * c[2] + tau * (6 * c[3] + tau * (12 * c[4] + tau * 20 * c[5]))
            return s, sd, sdd
        k = int(t / self.dt + 0.5)
        k = min(max(k, 0), len(self._S) - 1)
        return float(self._S[k]), float(self._Sd[k]), float(self._Sdd[k])

    def joint_reference(self, t: float, f_n_hat: float):
        """``(q_d, v_d, a_d)`` at ``t``; advances the phase on the estimated normal force (N)."""
        if self.phase == "approach":
            k = int(t / self.dt + 0.5)
            ran_out = k >= len(self._S) - 1
            self._above = self._above + 1 if f_n_hat > self.threshold else 0
            if (self._above >= self.confirm_samples and k >= self.hold_samples) or ran_out:
                s, sd, sdd = self.depth(t)
                self.detected = not ran_out
                target = self.s0
                if self.search is not None:  # re-anchored on the contact (module docstring)
                    self.shift = s - float(self.belief.penetration_for(self.threshold))
                    target += self.shift
                gap = target - s
                T = self.ramp_time
                if gap > 0 and sd > 0:  # no overshoot: about a constant deceleration
                    T = min(T, max(2.0 * gap / sd, 0.02))
                elif sd > 0:  # already past the target: stop and come back, quickly
                    T = min(T, 0.1)
                self.t_contact = t
                self.t_track = t + T
                self._ramp = _quintic(s, sd, sdd, target, T)
                self._ramp_T = T
                self.phase = "ramp"
        if self.phase == "ramp" and t >= self.t_track - 1e-12:
            self.phase = "track"
        if self.phase == "track":
            k = int((t - self.t_track) / self.dt + 0.5)
            k = min(max(k, 0), len(self.traj) - 1)
            self.p_ref = self.traj.p[k]
            return self.traj.q[k], self.traj.v[k], self.traj.a[k]
        s, sd, sdd = self.depth(t)
        self.p_ref = self.path.position(0.0) - self._n * s
        return self._joint_at(s, sd, sdd)

    # ------------------------------------------------- TaskReference view
    def _force(self, t: float) -> tuple[float, float, float]:
        if t >= self.t_track:
            tt = t - self.t_track
            f = self.track.force
            return f.value(tt), f.rate(tt), f.accel(tt)
        if t < self.t_contact:
            return 0.0, 0.0, 0.0
        s, sd, sdd = self.depth(t)
        s -= self.shift
        if s <= 0.0:
            return 0.0, 0.0, 0.0
        b = self.belief
        k = float(b.stiffness(s))
        return float(b.normal_force(s, 0.0)), k * sd, k * sdd

    def penetration(self, t: float) -> tuple[float, float, float]:
        if t >= self.t_track:
            return self.track.penetration(t - self.t_track)
        return self.depth(t)

    def point(self, t: float):
        if t >= self.t_track:
            return self.track.point(t - self.t_track)
        s, sd, sdd = self.depth(t)
        n = self._n
        return self.path.position(0.0) - n * s, -n * sd, -n * sdd

    def desired_force(self, t: float) -> np.ndarray:
        return -self.normal(t) * self._force(t)[0]

    def normal(self, t: float) -> np.ndarray:
        """The outward normal the desired force acts along at ``t`` (3,): the approach's
        (the believed normal at the path's start) before tracking, the tracking task's
        (on a curved surface the local one at its point) from ``t_track`` on."""
        if t >= self.t_track:
            return self.track.normal(t - self.t_track)
        return self._n

    def normals(self, ts: ArrayLike) -> np.ndarray:
        """:meth:`normal` at every time of ``ts`` (s), ``(len(ts), 3)``."""
        ts = np.asarray(ts, dtype=float).reshape(-1)
        out = np.tile(np.asarray(self._n, dtype=float), (len(ts), 1))
        late = ts >= self.t_track
        if np.any(late):
            out[late] = self.track.normals(ts[late] - self.t_track)
        return out

    def hints(self, duration: float, samples: int = 2001):
        return self.track.hints(duration, samples)

    # ------------------------------------------------------- compiled form
    #: The believed contact laws the compiled ramp force computes (exact types).
    NATIVE_BELIEFS = {Spring: 0, KelvinVoigt: 1, HuntCrossley: 2}

    def native_support(self) -> str | None:
        """``None`` when ``simulate``'s compiled loop runs this state machine, else why not
        (a subclass, a belief other than the built-in spring, Kelvin-Voigt and Hunt-Crossley
        laws, a ramp shorter than 1 ns; the tracking task itself is checked by the
        controller)."""
        if type(self) is not ApproachReference or type(self.force) is not PhasedForce:
            return f"task {type(self).__name__} (a subclass of the approach phase)"
        if type(self.belief) not in self.NATIVE_BELIEFS:
            return f"an approach phase with the belief {type(self.belief).__name__}"
        if not self.ramp_time >= 1e-9:  # (the hand-over to tracking comes a sample later)
            return "an approach phase with a ramp shorter than 1 ns"
        return None

    def native_spec(self) -> dict:
        """What the compiled state machine reads after :meth:`reset`: the approach profile
        per sample, the approach line's joint samples, the rules' values, the belief and the
        current state (phase, detection, ramp, reference point, the re-anchoring's shift;
        with ``search`` the penetration of the threshold force, ``search_pen``)."""
        b = self.belief
        ramp = np.zeros(6) if self._ramp is None else np.array(self._ramp, dtype=float)
        out = {} if self.search is None else {  # the re-anchoring (an unknown surface)
            "search_pen": float(b.penetration_for(self.threshold))
        }  # fmt: skip
        return {
            **out,
            "shift": float(self.shift),
            "S": np.asarray(self._S, dtype=float),
            "Sd": np.asarray(self._Sd, dtype=float),
            "Sdd": np.asarray(self._Sdd, dtype=float),
            "line_q": self._Q,
            "line_dq": self._dQ,
            "line_ddq": self._ddQ,
            "ds": float(self._ds),
            "s_lo": float(self._s_lo),
            "s0": self.s0,
            "dt": float(self.dt),
            "threshold": self.threshold,
            "hold_samples": int(self.hold_samples),
            "confirm_samples": int(self.confirm_samples),
            "above": int(self._above),
            "ramp_time": self.ramp_time,
            "p0": np.asarray(self.path.position(0.0), dtype=float),
            "normal": np.asarray(self._n, dtype=float),
            "belief_kind": self.NATIVE_BELIEFS[type(b)],
            "belief_k": float(b.k),
            "belief_b": float(getattr(b, "b", 0.0)),
            "belief_c15": 1.5 * float(getattr(b, "c", 0.0)),
            "belief_exponent": float(getattr(b, "n", 1.0)),
            "phase": PHASES.index(self.phase),
            "t_contact": float(self.t_contact),
            "t_track": float(self.t_track),
            "detected": bool(self.detected),
            "ramp": ramp,
            "ramp_T": float(self._ramp_T),
            "p_ref": np.asarray(self.p_ref, dtype=float),
        }

    def native_write_back(self, state: dict) -> None:
        """Leave the state machine as the Python loop would after its last sample
        (``state``: the compiled loop's ``approach`` entry)."""
        self.phase = PHASES[int(state["phase"])]
        self.t_contact, self.t_track = float(state["t_contact"]), float(state["t_track"])
        self.detected = bool(state["detected"])
        self._above = int(state["above"])
        if math.isfinite(self.t_contact):
            self._ramp = tuple(float(x) for x in state["ramp"])
        self._ramp_T = float(state["ramp_T"])
        self.p_ref = np.array(state["p_ref"], dtype=float)
        self.shift = float(state["shift"])

    # ------------------------------------------------------------- results
    def phase_metrics(self, log: dict, window) -> tuple[tuple[float, float], dict, list[str]]:
        """Metrics window (clipped to the tracking phase), impact metrics, warnings."""
        t, f_n = log["t"], log["f_n"]
        f_hat_n = log["f_hat_n"]
        warnings = []
        w0, w1 = float(window[0]), float(window[1])
        if w0 < self.t_track:
            if math.isfinite(self.t_track) and self.t_track < w1:
                warnings.append(
                    f"metrics window starts at {w0:g} s, before tracking starts at "
                    f"{self.t_track:.3f} s: it starts there instead"
                )
                w0 = self.t_track
            else:
                warnings.append("tracking never started: no metrics window")
        if not self.detected and math.isfinite(self.t_contact) and self.search is not None:
            warnings.append(
                f"no contact detected within {self.search * 1e3:.3g} mm past the guessed plane "
                f"(estimated normal force never above {self.threshold:.3g} N; the search "
                f"distance is task.contact_search): the force ramp started at "
                f"{self.t_contact:.3f} s in free space"
            )
        elif not self.detected and math.isfinite(self.t_contact):
            warnings.append(
                f"no contact detected during the approach (estimated normal force never above "
                f"{self.threshold:.3g} N): the force ramp started at {self.t_contact:.3f} s anyway"
            )
        touch = np.nonzero(log["delta"] > 0.0)[0]
        t_touch = float(t[touch[0]]) if touch.size else math.nan
        end = self.t_track if math.isfinite(self.t_track) else t[-1]
        sel = (t >= (t_touch if touch.size else end)) & (t <= end)
        out = {
            "approach": {
                "distance_m": self.distance,
                "speed_m_s": self.speed,
                "contact_speed_m_s": self.contact_speed,
                "threshold_N": self.threshold,
                "hold_s": self.hold,
                "confirm_samples": self.confirm_samples,
                "ramp_time_s": self.ramp_time,
                "normal_inertia_kg": self.lambda_n,
            },
            "first_contact_s": t_touch,
            "contact_detected_s": self.t_contact if self.detected else math.nan,
            "tracking_start_s": self.t_track,
            "impact_peak_force_N": float(f_n[sel].max()) if sel.any() else math.nan,
            "impact_peak_force_estimate_N": float(np.abs(f_hat_n[sel]).max())
            if sel.any()
            else math.nan,
            "tracking_start_force_N": self.f0,
        }
        if self.search is not None:  # an unknown surface: where the contact was found
            out["approach"]["search_m"] = self.search
            out["surface_found_m"] = self.shift if self.detected else math.nan
        return (w0, w1), out, warnings
