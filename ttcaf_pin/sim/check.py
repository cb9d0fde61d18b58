"""Before a run: is the sampled closed loop stable, and is the task inside the arm?

:func:`check_built` looks at a built scenario (``Scenario.build()``) without
simulating it:

* the **start pose** of the contact frame, the **reach margin** (smallest
  singular value along the reference of the task Jacobian, the linear 3 x nv
  one, or the full 6 x nv one when the reference is a 6-D task: 0 at a
  singularity, wrist singularities included) and the **joint-limit margin** (closest approach of the
  reference to a joint limit, rad or m, with the joint and the time);
* the **tuned gains** (controller and estimator, with what they were derived
  from) and the **plant step** (the chosen step, the largest stable one);
* the **loop stability margin**: at a few points along the path the sampled
  closed loop (controller with its estimator, zero-order hold, plant and the
  true contact, integrated exactly as the simulation does) is linearised
  around the contact operating point by central finite differences of its
  one-period map ``x_k -> x_{k+1}``, with ``x = (q, v, controller state,
  estimator state)``; the largest eigenvalue modulus of that map must be
  below 1.

With an approach (``task.approach``) each phase is linearised where it runs,
with that phase's reference: the approach in free space, the force ramp and
tracking on its own clock (:mod:`ttcaf_pin.sim.check_phases`). Before any
linearisation a contact ringing above the sampling's Nyquist frequency
(``omega_c T > pi``, ``omega_c = sqrt(k / Lambda_c)``) is refused from that
frequency alone, naming ``environment.stiffness``.

Operating point at sample ``k``: the arm on its reference ``(q_d, v_d)`` (so
the penetration is the reference penetration), the estimator converged (the
fuzzy consequents hold the believed force law at the rule centres, the
momentum observer holds the true external torque, a sensor the true force),
the last torque the one the law gives there. The ``rho r`` term is left out: it
is a saturated (bounded) torque, switched off near ``r = 0``, so it has no
linearisation there. Eigenvalues within ``1e-6`` of exactly 1 are *neutral*
modes (for the fuzzy estimator the consequent combinations that the current
input does not fire: they neither move nor act) and are reported apart.

When the loop is unstable the check names the gain to lower: with the
estimate frozen at the true force the loop is the inner tracking law alone;
if that is unstable too, either the contact is too stiff for the control rate
(its oscillation on the arm, ``sqrt(k / Lambda_c)``, takes a radian or more per
control period: no inner gain damps it, the check names
``environment.stiffness`` and ``simulation.control_rate``) or the inner gain is
(``controller.kappa``, or ``controller.K`` when the file sets ``K``). If the
inner law alone is stable and the controller adapts TTCA's compliance
(``c_hat' = -gamma fd_dot e_f``), the loop is measured again with that
adaptation off: stable then, ``controller.gamma`` is at fault (the adaptation
and the force loop's integrator exchange through the regressor ``fd_dot``: an
oscillation at ``sqrt(gamma k) |fd_dot|`` rad/s where the desired force changes
fastest, undamped by the estimator's and the inner law's lag; in a run it is a
limit cycle that the projection ``c_hat >= c_min`` bounds). Otherwise the
estimator's gain is the culprit (``estimator.gain``). A gain that was a
default is halved until the loop is stable (at most 8 times) and the run goes
on with a warning; a gain the file set is refused with :class:`~ttcaf_pin.exceptions.GainRefused`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..control.force_loop import ForceLoop
from ..control.gains import Gains
from ..control.law import Controller
from ..control.presets import make_controller
from ..estimation.base import ForceEstimator, make_estimator
from ..estimation.fuzzy import FuzzyEstimator
from ..estimation.momentum import MomentumObserver
from ..estimation.sensor import SensorEstimator
from ..exceptions import GainRefused
from .check_contact import CONTACT_OMEGA_T_MAX, CONTACT_OMEGA_T_NYQUIST, contact_beyond_nyquist
from .check_phases import frozen_phases, is_phased
from .check_saturation import point_saturation, reference_torque_need, saturation_warning, unclipped
from .plant import Plant
from .step_plan import plan_plant_step

__all__ = [
    "LoopPoint",
    "CheckReport",
    "contact_inertia",
    "loop_spectrum",
    "spectral_radius",
    "check_built",
    "NEUTRAL_TOL",
    "AMPLIFICATION_WARN",
    "CONTACT_OMEGA_T_MAX",
    "CONTACT_OMEGA_T_NYQUIST",
]

#: Eigenvalues closer than this to exactly 1 are neutral modes (not counted).
NEUTRAL_TOL = 1e-6
#: ``check`` warns when the contact is this many times stiffer than the inner law.
AMPLIFICATION_WARN = 10.0
_MAX_HALVINGS = 8


def contact_inertia(robot, q, normal) -> float:
    """Operational-space inertia along the normal, ``Lambda_c = 1 / (n^T J M^-1 J^T n)`` (kg).

    ``J`` is the linear contact Jacobian (world axes) at ``q``; ``inf`` when the
    arm cannot move along ``n`` at ``q``.
    """
    M = robot.compute(q, np.zeros(robot.nv)).M
    J = robot.terms.J
    n = np.asarray(normal, dtype=float)
    Jn = J.T @ n
    w = float(Jn @ np.linalg.solve(0.5 * (M + M.T), Jn))
    return 1.0 / w if w > 1e-12 else math.inf


@dataclass
class LoopPoint:
    """The linearised sampled loop at one time of the path.

    Attributes:
        t: Time (s).
        radius: Largest eigenvalue modulus of the one-period map, neutral modes excluded.
        inner_radius: The same with the estimate frozen (inner law alone), or ``None``.
        neutral: Number of neutral modes (eigenvalue 1 within :data:`NEUTRAL_TOL`).
        states: Size of the linearised state.
    """

    t: float
    radius: float
    inner_radius: float | None
    neutral: int
    states: int
    phase: str = ""
    case: object = field(default=None, repr=False, compare=False)
    #: ``"joint x ratio"`` when the reference's torque there exceeds an effort
    #: limit (the point is linearised unclipped: :mod:`~ttcaf_pin.sim.check_saturation`)
    saturated: str = ""

    @property
    def stable(self) -> bool:
        return self.radius < 1.0


@dataclass
class CheckReport:
    """What :func:`check_built` found (see the module docstring)."""

    start_position: list
    start_rotation: list
    reach_margin: float
    reach_margin_t: float
    limit_margin: float
    limit_margin_joint: str
    limit_margin_t: float
    plant_step: float
    plant_step_max: float
    substeps: int
    contact_inertia: float
    gains: dict
    points: list = field(default_factory=list)
    lowered: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    amplification: float = math.nan
    tool_axis: list = field(default_factory=lambda: [0.0, 0.0, 1.0])

    @property
    def radius(self) -> float:
        return max(p.radius for p in self.points) if self.points else math.nan

    @property
    def stable(self) -> bool:
        return all(p.stable for p in self.points)

    def to_dict(self) -> dict:
        return {
            "loop_radius": self.radius,
            "loop_points": [
                {
                    "t": p.t,
                    "radius": p.radius,
                    "inner_radius": p.inner_radius,
                    "neutral": p.neutral,
                    **({"phase": p.phase} if p.phase else {}),
                    **({"saturated": p.saturated} if p.saturated else {}),
                }
                for p in self.points  # fmt: skip
            ],
            "start_position": self.start_position,
            "reach_margin": self.reach_margin,
            "limit_margin": self.limit_margin,
            "limit_margin_joint": self.limit_margin_joint,
            "plant_step_s": self.plant_step,
            "plant_step_max_s": self.plant_step_max,
            "contact_inertia_kg": self.contact_inertia,
            "amplification": self.amplification,
            "lowered": dict(self.lowered),
        }

    def format(self) -> str:
        """The human-readable report ``ttcaf-pin check`` prints."""
        p = np.round(self.start_position, 4).tolist()
        R = np.asarray(self.start_rotation)
        a = np.asarray(self.tool_axis, dtype=float)
        hot = np.flatnonzero(np.abs(a) > 1e-12)
        name = (("-" if a[hot[0]] < 0 else "") + "xyz"[hot[0]]) if hot.size == 1 else a.tolist()
        lines = [
            f"start pose of the contact frame: position {p} m, approach axis (the frame's "
            f"{name}) {np.round(R @ a, 3).tolist()}",
            f"reach margin: smallest singular value of the task Jacobian along the path "
            f"{self.reach_margin:.3g} m/rad (at t = {self.reach_margin_t:.2f} s)",
            f"joint-limit margin: {self.limit_margin:.3g} (joint {self.limit_margin_joint!r} "
            f"at t = {self.limit_margin_t:.2f} s)",
            f"contact inertia along the normal: {self.contact_inertia:.3g} kg; estimate error "
            f"to force error: x {self.amplification:.3g} (believed stiffness over the inner "
            "law's along the normal)",
            f"plant step: {self.plant_step:.3g} s ({self.substeps} per control period); "
            f"largest stable step {self.plant_step_max:.3g} s",
            "tuned gains:",
        ]
        for k, v in self.gains.items():
            lines.append(f"  {k} = {_short(v)}")
        for pt in self.points:
            inner = "" if pt.inner_radius is None else f", inner law alone {pt.inner_radius:.6f}"
            ph = f" ({pt.phase})" if pt.phase else ""
            ph += f" (saturates {pt.saturated}: linearised unclipped)" * bool(pt.saturated)
            lines.append(
                f"loop at t = {pt.t:.2f} s{ph}: largest eigenvalue modulus {pt.radius:.6f}"
                f"{inner} ({pt.states} states, {pt.neutral} neutral)"
            )
        for k, (old, new) in self.lowered.items():
            lines.append(f"lowered default {k} from {old:.4g} to {new:.4g}")
        verdict = "stable" if self.stable else "UNSTABLE"
        lines.append(f"sampled loop: {verdict}, largest eigenvalue modulus {self.radius:.6f}")
        return "\n".join(lines)


def _short(v):
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list | tuple) and len(v) > 8:
        return "[" + ", ".join(_short(x) for x in v[:8]) + ", ...]"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(str(_short(x)) for x in v) + "]"
    return v


# --------------------------------------------------------------- one period
class _Held(ForceEstimator):
    """A frozen estimate (the inner law alone, with the force compensated exactly)."""

    name = "held"

    def __init__(self, f):
        super().__init__()
        self._f = np.array(f, dtype=float)

    def reset(self, robot, plane, dt, q, v, hints=None) -> None:
        super().reset(robot, plane, dt, q, v, hints)
        self.f_hat[:] = self._f

    def update(self, t, terms, v, r, tau_prev, f_measured):
        self.f_hat[:] = self._f
        return self.f_hat


def _reference_at(ctrl: Controller, t: float):
    """``(q_d, v_d, a_d)`` the controller follows at ``t``: its planned trajectory, or the
    reference of a phased task (:mod:`ttcaf_pin.sim.check_phases`) in its current phase."""
    if is_phased(ctrl.task):
        q, v, a = ctrl.task.joint_reference(t, 0.0)
        ctrl.task.reset()  # (a frozen view: back to its phase)
        return np.array(q, dtype=float), np.array(v, dtype=float), np.array(a, dtype=float)
    k = int(round(t / ctrl.dt))
    return ctrl.traj.q[k].copy(), ctrl.traj.v[k].copy(), ctrl.traj.a[k].copy()


def _set_operating_state(ctrl: Controller, plant: Plant, t: float, q, v, f, a) -> None:
    """Controller and estimator state of the converged loop at ``(t, q, v)``, ``a`` the
    reference acceleration."""
    robot, est = ctrl.robot, ctrl.estimator
    ctrl.reset(0.0, q, v)
    terms = robot.compute(q, v)
    if isinstance(est, FuzzyEstimator):
        belief = ctrl.task.belief
        sys_ = est.system
        cd = sys_.inputs[0].centers
        cv = sys_.inputs[1].centers
        phi = np.array([[belief.normal_force(a, b) if a > 0 else 0.0 for b in cv] for a in cd])
        x = est.get_state()
        x[: phi.size] = phi.ravel()
        est.set_state(x)
    elif isinstance(est, MomentumObserver):
        tau_ext = -(robot.terms.J.T @ f)
        beta = terms.h - terms.Mdot @ v
        Mv = terms.M @ v
        est.set_state(np.concatenate([Mv - tau_ext / est.gain, tau_ext, beta]))
    elif isinstance(est, SensorEstimator):
        est.set_state(f)
    # the torque the law applies on the reference with the force compensated
    terms = robot.compute(q, v)
    tau = terms.M @ a + terms.h + f @ terms.J
    x = ctrl.get_state()
    x[: robot.nv] = tau
    ctrl.set_state(x)


def _one_period(ctrl, plant, t, q, v, s, sub, h, integ, out_q0):
    """``x_{k+1}`` from ``x_k = (q, v, s)``; returns ``(dq from out_q0, v, s)`` flattened."""
    robot = ctrl.robot
    ctrl.set_state(s)
    f, _, _, _ = plant.contact_force(q, v)
    tau = ctrl.step(t, q, v, f).copy()
    lim = ctrl.effort_limit.limit
    np.clip(tau, -lim, lim, out=tau)
    for _ in range(sub):
        q, v = plant.step(q, v, tau, h, integ)
    return np.concatenate([robot.difference(out_q0, q), v, ctrl.get_state()])


def loop_spectrum(ctrl: Controller, plant: Plant, t: float, sub: int, h: float, integ: str):
    """Eigenvalues of the linearised one-period map at sample time ``t`` (see module doc).

    The operating point is the reference ``(q_d(t), v_d(t))`` with the controller
    and estimator set to their converged state. Returns ``(eigenvalues, n_states)``.
    """
    robot = ctrl.robot
    q0, v0, a0 = _reference_at(ctrl, t)
    f0, _, _, _ = plant.contact_force(q0, v0)
    _set_operating_state(ctrl, plant, t, q0, v0, f0, a0)
    s0 = ctrl.get_state()
    nv = robot.nv
    n = 2 * nv + s0.size
    # the reference point of the output: the unperturbed successor
    base_q = _step_q(ctrl, plant, t, q0, v0, s0, sub, h, integ)
    A = np.zeros((n, n))
    # Perturbations must not cross the contact boundary: the contact point moves
    # by at most 1 % of the penetration (the law is not smooth at delta = 0).
    delta = plant.plane.penetration(plant.data.oMf[plant.fid].translation)
    J = robot.frame_jacobian(q0)
    reach = float(np.abs(J).sum(axis=0).max())
    qs = min(1e-6, 0.01 * delta / reach) if delta > 0 and reach > 0 else 1e-6
    vs = min(1e-5, qs / ctrl.dt)
    x_scale = np.concatenate([np.full(nv, qs), np.full(nv, vs), 1e-6 * np.maximum(1.0, np.abs(s0))])
    for j in range(n):
        eps = x_scale[j]
        cols = []
        for sgn in (1.0, -1.0):
            dq = np.zeros(nv)
            v = v0.copy()
            s = s0.copy()
            if j < nv:
                dq[j] = sgn * eps
            elif j < 2 * nv:
                v[j - nv] += sgn * eps
            else:
                s[j - 2 * nv] += sgn * eps
            q = robot.integrate(q0, dq)
            cols.append(_one_period(ctrl, plant, t, q, v, s, sub, h, integ, base_q))
        A[:, j] = (cols[0] - cols[1]) / (2.0 * eps)
    return np.linalg.eigvals(A), n


def _step_q(ctrl, plant, t, q, v, s, sub, h, integ):
    ctrl.set_state(s)
    f, _, _, _ = plant.contact_force(q, v)
    tau = ctrl.step(t, q, v, f).copy()
    np.clip(tau, -ctrl.effort_limit.limit, ctrl.effort_limit.limit, out=tau)
    for _ in range(sub):
        q, v = plant.step(q, v, tau, h, integ)
    return q


def spectral_radius(eig) -> tuple[float, int]:
    """``(largest modulus among non-neutral eigenvalues, number of neutral ones)``."""
    neutral = np.abs(eig - 1.0) < NEUTRAL_TOL
    rest = np.abs(eig[~neutral])
    return (float(rest.max()) if rest.size else 0.0), int(np.count_nonzero(neutral))


# ------------------------------------------------------------------ rebuild
def _with(
    ctrl: Controller,
    *,
    estimator: ForceEstimator | None = None,
    gains: Gains | None = None,
    rho: bool | None = None,
    gamma: float | None = None,
    task=None,
) -> Controller:
    """A new controller of the same kind on the same reference, with parts replaced."""
    g = gains if gains is not None else ctrl.gains
    if rho is not None:
        g = Gains(**{**g.__dict__, "rho": rho})
    if estimator is None:
        e = ctrl.estimator
        estimator = make_estimator(e.name, **e.params())
    loop = None
    if ctrl.force_loop is not None:
        fl = ctrl.force_loop
        loop = ForceLoop(fl.kind, fl.c0, fl.k_f, fl.gamma or 1.0, fl.c_hat0)
        loop.gamma = fl.gamma if gamma is None else float(gamma)  # 0: adaptation off
    return make_controller(
        ctrl.name,
        ctrl.robot,
        ctrl.task if task is None else task,
        ctrl.traj,
        estimator=estimator,
        gains=g,
        force_loop=loop,
    )


def _path_times(ctrl: Controller, duration: float) -> list[float]:
    """A few sample times: 0, T/4, T/2, 3T/4 and the time of the largest desired force."""
    T = duration
    ts = np.linspace(0.0, T, 401)
    fd = np.array([ctrl.task.force.value(t) for t in ts])
    times = {0.0, T / 4.0, T / 2.0, 3.0 * T / 4.0, float(ts[int(np.argmax(fd))])}
    dt = ctrl.dt
    return sorted({round(t / dt) * dt for t in times if t <= T})


def _adapts_compliance(ctrl: Controller) -> bool:
    """Whether the controller has TTCA's adaptive compliance (``c_hat' = -gamma fd_dot e_f``)."""
    fl = getattr(ctrl, "force_loop", None)
    return fl is not None and fl.kind == "ttca" and fl.gamma > 0.0


def _cases(ctrl: Controller, duration: float) -> list[tuple]:
    """``(controller, t on its clock, t on the run's clock, phase)`` of each point: the
    path's points, or with an approach the points of each phase
    (:mod:`~ttcaf_pin.sim.check_phases`)."""
    if not is_phased(ctrl.task):
        return [(ctrl, t, t, "") for t in _path_times(ctrl, duration)]
    views, t_track = frozen_phases(ctrl.task)
    out = [(_with(ctrl, task=v.task), v.t, v.t, v.phase) for v in views if v.t <= duration]
    track = _with(ctrl, task=ctrl.task.track)
    if duration > t_track:
        out += [(track, t, t_track + t, "track") for t in _path_times(track, duration - t_track)]
    return out


def _points(ctrl, plant, duration, sub, h, integ, inner: bool) -> list[LoopPoint]:
    out = []
    for c, t, t_run, phase in _cases(ctrl, duration):
        sat = point_saturation(c.robot, plant, *_reference_at(c, t))
        lin = unclipped(_with(c, rho=False), sat)
        eig, n = loop_spectrum(lin, plant, t, sub, h, integ)
        r, neutral = spectral_radius(eig)
        ri = None
        if inner:
            q, v, _ = _reference_at(lin, t)
            f0, _, _, _ = plant.contact_force(q, v)
            held = unclipped(_with(lin, estimator=_Held(f0)), sat)
            ri = spectral_radius(loop_spectrum(held, plant, t, sub, h, integ)[0])[0]
        out.append(LoopPoint(t=t_run, radius=r, inner_radius=ri, neutral=neutral, states=n,
                             phase=phase, case=(c, t), saturated=sat))  # fmt: skip
    return out


# -------------------------------------------------------------------- check
def _margins(robot, traj) -> dict:
    nv = robot.nv
    smin, smin_k = math.inf, 0
    lim, lim_j, lim_k = math.inf, "", 0
    step = max(1, len(traj) // 200)
    for k in range(0, len(traj), step):
        q = traj.q[k]
        J = robot.frame_jacobian(q)
        if nv >= 6:  # the reference is a 6-D task: a wrist singularity counts
            J = pin.computeFrameJacobian(
                robot.model, robot.data, q, robot.frame_id, pin.LOCAL_WORLD_ALIGNED
            )
        s = float(np.linalg.svd(J, compute_uv=False)[-1 if nv >= 3 else -1])
        if s < smin:
            smin, smin_k = s, k
        a = robot.angles_from_q(q)
        m = np.minimum(a - robot.lower, robot.upper - a)
        j = int(np.argmin(m))
        if m[j] < lim:
            lim, lim_j, lim_k = float(m[j]), robot.joint_names[j], k
    return dict(
        reach_margin=smin,
        reach_margin_t=smin_k * traj.dt,
        limit_margin=lim,
        limit_margin_joint=lim_j,
        limit_margin_t=lim_k * traj.dt,
    )


def _gain_table(ctrl: Controller) -> dict:
    out = {f"controller.{k}": v for k, v in ctrl.params().items()}
    tuned = ctrl.estimator.tuned()
    for k, v in ctrl.estimator.params().items():
        out[f"estimator.{k}"] = v
    for k, v in tuned.items():
        out[f"estimator.{k}"] = v
    return out


def check_built(
    built: dict,
    duration: float,
    *,
    user_set: set | frozenset = frozenset(),
    auto_lower: bool = True,
    inner: bool = True,
) -> CheckReport:
    """Check a built scenario (the dict of ``Scenario.build()``); see the module doc.

    Args:
        built: ``robot``, ``plane``, ``contact``, ``controller``, ``config``, ``q0``.
        duration: Length of the run (s): the points are taken along it.
        user_set: Dotted keys the scenario file set (``"estimator.gain"``,
            ``"controller.kappa"``, ``"controller.K"``): those are refused, not lowered.
        auto_lower: Lower an unstable default gain (else refuse it too).
        inner: Also report the inner law alone at every point (``False``: only
            when the loop is unstable, where it decides the gain to blame; half
            the cost of a stable check).

    Returns:
        The report; ``built["controller"]`` is replaced when a default was lowered.

    Raises:
        GainRefused: The loop is unstable and the gain to lower was set by the file
            (or ``auto_lower`` is false); the message names it.
    """
    robot, ctrl, config = built["robot"], built["controller"], built["config"]
    plant = Plant(
        robot,
        built["plane"],
        built["contact"],
        model=built.get("plant_model"),
        friction=built.get("friction"),
    )
    # raises UnstableStep first for a step the contact cannot take (else the loop
    # check would blame K)
    step = plan_plant_step(robot, built["plane"], built["contact"], ctrl.task, config,
                           built["q0"], plant=plant)  # fmt: skip
    sub, h, integ = step.substeps, step.h, config.integrator
    ctrl.reset(0.0, built["q0"], np.zeros(robot.nv))  # resolve the tuned values
    pose = robot.frame_pose(built["q0"])
    k_mid = len(ctrl.traj) // 2
    report = CheckReport(
        start_position=pose.translation.tolist(),
        start_rotation=pose.rotation.tolist(),
        plant_step=h,
        plant_step_max=step.h_max,
        substeps=sub,
        contact_inertia=contact_inertia(robot, ctrl.traj.q[k_mid], built["plane"].normal),
        tool_axis=np.asarray(getattr(robot, "tool_axis", (0.0, 0.0, 1.0)), dtype=float).tolist(),
        gains=_gain_table(ctrl),
        **_margins(robot, ctrl.traj),
    )
    # a contact ringing above the controller's Nyquist frequency: refused from its
    # frequency alone, before any linearisation (whose plant steps it would make tiny)
    beyond = contact_beyond_nyquist(built["contact"], step, report.contact_inertia, ctrl.dt)
    if beyond is not None:
        raise GainRefused("environment.stiffness", beyond, what="setting")
    report.amplification = _amplification(ctrl)
    if report.amplification > AMPLIFICATION_WARN:
        report.warnings.append(
            f"check: the contact (believed stiffness {ctrl.last_hints.stiffness:.3g} N/m) is "
            f"{report.amplification:.3g} times stiffer than the inner law along the normal "
            f"(kappa lam Lambda_c): any error of the force estimate reaches the contact force "
            f"multiplied by that; raise controller.kappa / controller.lam or use a sensor"
        )
    warn = saturation_warning(reference_torque_need(robot, plant, ctrl.traj), ctrl.task)
    report.warnings += [warn] if warn else []
    report.points = _points(ctrl, plant, duration, sub, h, integ, inner=inner)
    if report.stable:
        return report
    if not inner:
        report.points = _points(ctrl, plant, duration, sub, h, integ, inner=True)
    inner_bad = any(p.inner_radius is not None and p.inner_radius >= 1.0 for p in report.points)
    worst = max(report.points, key=lambda p: p.radius)
    why = (
        f"the sampled closed loop is unstable (largest eigenvalue modulus "
        f"{report.radius:.4f} >= 1 at t = {worst.t:.2f} s"
        + (f", {worst.phase} phase)" if worst.phase else ")")
    )
    if inner_bad:
        stiff = _contact_too_stiff(*worst.case, plant)
        if stiff is not None:  # no inner gain helps: the contact outruns the sampling
            raise GainRefused("environment.stiffness", f"{why}; {stiff}", what="setting")
    if getattr(ctrl, "force_loop", None) is not None and "controller.k_f" in user_set:
        key = "controller.k_f"  # an outer force loop the file tunes: its gain first
    elif inner_bad:
        key = "controller.K" if "controller.K" in user_set else "controller.kappa"
    elif _adapts_compliance(ctrl) and all(
        p.stable for p in _points(_with(ctrl, gamma=0.0), plant, duration, sub, h, integ, False)
    ):
        # TTCA's compliance adaptation: c_hat and delta_c exchange through the
        # regressor fd_dot, an oscillation at sqrt(gamma k) |fd_dot| rad/s that the
        # estimator's and the inner law's lag undamp where the force changes fastest
        key = "controller.gamma"
    else:
        key = "estimator.gain"
    if key in user_set or not auto_lower or key == "controller.K":
        raise GainRefused(key, f"{why}; lower {key}")

    def halved(c):
        if key == "estimator.gain":
            e = c.estimator
            params = {**e.params(), "gain": 0.5 * _current_gain(e)}
            c = _with(c, estimator=make_estimator(e.name, **params))
        elif key == "controller.gamma":
            c = _with(c, gamma=0.5 * c.force_loop.gamma)
        else:
            g = c.gains  # rho's bound follows K (it is a share of its damping)
            c = _with(c, gains=Gains(**{**g.__dict__, "K": 0.5 * g.K,
                                        "rho_gain_max": 0.5 * g.rho_gain_max}))  # fmt: skip
        c.reset(0.0, built["q0"], np.zeros(robot.nv))
        return c

    ctrl_new = ctrl
    for _ in range(_MAX_HALVINGS):
        ctrl_new = halved(ctrl_new)
        pts = _points(ctrl_new, plant, duration, sub, h, integ, inner=False)
        if all(p.stable for p in pts):
            break
    else:
        # not "lower it": it was lowered; the gain alone is not the cause
        radius = max(p.radius for p in pts)
        raise GainRefused(
            key,
            f"{why}; the default {key} halved {_MAX_HALVINGS} times leaves it unstable "
            f"(modulus {radius:.4f}), so that gain alone is not the cause: look at the "
            "contact (environment.stiffness, environment.damping) and simulation.control_rate, "
            "or set simulation.check = false to simulate the loop as it is",
        )
    ctrl_new = halved(ctrl_new)  # a factor 2 of margin
    pts = _points(ctrl_new, plant, duration, sub, h, integ, inner=False)
    if key == "estimator.gain":
        first, now = _current_gain(ctrl.estimator), _current_gain(ctrl_new.estimator)
    elif key == "controller.gamma":
        first, now = ctrl.force_loop.gamma, ctrl_new.force_loop.gamma
    else:  # the scale of K (kappa when K = kappa M)
        first = float(ctrl.last_hints.loop_rate)
        now = first * float(ctrl_new.gains.K[0, 0] / ctrl.gains.K[0, 0])
    report.lowered[key] = (first, now)
    report.points = pts
    report.gains = _gain_table(ctrl_new)
    report.warnings.append(
        f"check: {why} with the default {key} = {first:.4g}; lowered to {now:.4g} "
        f"(largest eigenvalue modulus now {report.radius:.4f})"
    )
    built["controller"] = ctrl_new
    return report


def _contact_too_stiff(ctrl: Controller, t: float, plant: Plant) -> str | None:
    """Why the contact, not an inner gain, makes the sampled loop unstable, or ``None``.

    The contact's tangent stiffness ``k`` at the operating penetration, on the
    arm's inertia ``Lambda_c`` along the normal, oscillates at
    ``omega_c = sqrt(k / Lambda_c)``; the zero-order-hold law cannot damp it
    when ``omega_c T`` approaches 1 (whatever ``K``).
    """
    q, v, _ = _reference_at(ctrl, t)
    _, delta, delta_dot, _ = plant.contact_force(q, v)
    if not delta > 0:
        return None
    try:
        k = float(plant.contact.stiffness(delta))
    except Exception:  # a plug-in law without a stiffness
        return None
    lam_c = contact_inertia(ctrl.robot, q, ctrl.task.plane.normal)
    if not (k > 0 and math.isfinite(lam_c) and lam_c > 0):
        return None
    T = ctrl.dt
    w = math.sqrt(k / lam_c)
    if w * T < CONTACT_OMEGA_T_MAX:
        return None
    k_ok = lam_c * (0.5 * CONTACT_OMEGA_T_MAX / T) ** 2
    rate_ok = 2.0 * w / CONTACT_OMEGA_T_MAX
    return (
        f"the contact is too stiff for the control rate: its stiffness {k:.3g} N/m on the "
        f"arm's {lam_c:.3g} kg along the normal oscillates at {w:.3g} rad/s, "
        f"{w * T:.3g} rad per control period (no inner gain damps that): lower "
        f"environment.stiffness (below about {k_ok:.3g} N/m here) or raise "
        f"simulation.control_rate (above about {rate_ok:.3g} Hz)"
    )


def _amplification(ctrl: Controller) -> float:
    """``A = k / (kappa_c lam_c Lambda_c)``: estimate error to force error (docs/tuning.md)."""
    h = ctrl.last_hints
    den = h.loop_rate * h.lam * h.contact_inertia
    return h.stiffness / den if den > 0 and math.isfinite(den) else math.inf


def _current_gain(e: ForceEstimator) -> float:
    g = e.params().get("gain")
    if g is None:
        g = e.tuned().get("gain")
    if g is None:
        raise GainRefused("estimator.gain", f"estimator {e.name!r} has no gain to lower")
    return float(g)
