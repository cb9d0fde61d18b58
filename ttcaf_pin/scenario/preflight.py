"""Checks made before the first simulated sample, and the warnings of a run.

A run can fail late for reasons that are known at the start: an output folder
that cannot be written, a log that does not fit in memory, a path that never
touches the surface. The functions here find those early:

* :func:`check_output_dir`: the ``--out`` folder can be created and written
  (not under a file, not read-only, not in ``/proc``); nothing is left behind.
* :func:`estimate_run` / :func:`check_memory`: bytes of the joint reference and
  of the log from the duration, the control rate, the arm's ``nq``/``nv`` and
  ``log_every``; a run above the limit (half of the available memory, or
  ``TTCAF_MEMORY_LIMIT_MB``) is refused with the limit and how to get under it.
* :func:`estimate_seconds`: a rough CPU time (within a factor of about two),
  from a short timing of the arm's dynamics on this machine.
* :func:`scenario_warnings`: geometric sanity (contact along the path, the
  normal's side, contact stiffness against the control period).

Warnings are plain strings. :func:`add_warning` appends one to
``metrics["warnings"]`` (a list, created when missing); :func:`print_warnings`
writes them as ``warning: ...`` lines on stderr. Any module may call both.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import ConfigurationError, ResourceLimit

__all__ = [
    "start_rotation_warning",
    "add_warning",
    "print_warnings",
    "check_output_dir",
    "RunEstimate",
    "estimate_run",
    "memory_limit",
    "check_memory",
    "estimate_seconds",
    "format_bytes",
    "scenario_warnings",
    "progress_bar",
    "MEMORY_LIMIT_ENV",
]

#: Environment variable that sets the memory limit of one run, in MB.
MEMORY_LIMIT_ENV = "TTCAF_MEMORY_LIMIT_MB"

_PSEUDO_FS = ("/proc", "/sys", "/dev")


# ------------------------------------------------------------------ warnings
def add_warning(metrics: dict, message: str) -> None:
    """Append ``message`` to ``metrics["warnings"]`` (created when missing; no duplicates)."""
    lst = metrics.setdefault("warnings", [])
    if message not in lst:
        lst.append(message)


def print_warnings(messages, file=None) -> None:
    """Write each message as one ``warning: ...`` line (stderr by default)."""
    file = sys.stderr if file is None else file
    for m in messages:
        print(f"warning: {m}", file=file, flush=True)


# ------------------------------------------------------------------ output folder
def check_output_dir(path, what: str = "--out") -> Path:
    """Raise :class:`ConfigurationError` unless ``path`` can hold a run's files.

    The folder need not exist: its nearest existing parent must be a folder
    where a file can be created (tried with a temporary folder, removed at
    once). Nothing is created when the check fails or succeeds.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ConfigurationError(f"{what} {p} exists and is not a folder")
    anc = p.absolute()
    while not anc.exists() and anc.parent != anc:
        anc = anc.parent
    if not anc.is_dir():
        raise ConfigurationError(f"{what} {p} is not writable: {anc} is a file, not a folder")
    real = os.path.realpath(anc)
    for fs in _PSEUDO_FS:
        if real == fs or real.startswith(fs + "/"):
            raise ConfigurationError(
                f"{what} {p} is not writable: {fs} is a virtual file system, not storage"
            )
    try:
        probe = tempfile.mkdtemp(prefix=".ttcaf-probe-", dir=anc)
        os.rmdir(probe)
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ConfigurationError(f"{what} {p} is not writable ({anc}: {reason})") from None
    return p


# ------------------------------------------------------------------ memory
@dataclass(frozen=True)
class RunEstimate:
    """Size of one run, before it starts.

    Attributes:
        samples: Control samples (``round(duration * rate) + 1``).
        log_samples: Samples kept in the log (every ``log_every``-th).
        reference_bytes: Joint reference (q, v, a, p at every control sample).
        log_bytes: The log, its derived arrays and the temporaries that build them.
    """

    samples: int
    log_samples: int
    reference_bytes: float
    log_bytes: float

    @property
    def total_bytes(self) -> float:
        return self.reference_bytes + self.log_bytes


def _reference_bytes_per_sample(nq: int, nv: int) -> float:
    # q, v, a, p, the angles checked against the limits
    return 8.0 * (nq + 3 * nv + 3)


def _log_bytes_per_sample(nq: int, nv: int) -> float:
    # filled in the loop: q, q_d (nq); v, tau, v_d, e, edot (nv); p, f, f_hat; delta; saturated
    loop = 8.0 * (2 * nq + 5 * nv + 10) + 1.0
    # derived: q_angles, q_d_angles (nv); f_d, p_ref (3); f_n, f_hat_n, f_d_n
    derived = 8.0 * (2 * nv + 9)
    # temporaries: the lists of small arrays that build the derived arrays (~112 B each)
    temps = 2.0 * (112.0 + 8.0 * nv) + 2.0 * (112.0 + 24.0)
    return loop + derived + temps


def estimate_run(duration: float, control_rate: float, nq: int, nv: int, log_every: int = 1):
    """Memory of a run (:class:`RunEstimate`), from its size alone (nothing is allocated)."""
    n = float(round(duration * control_rate)) + 1.0
    n_log = math.floor((n - 1.0) / max(int(log_every), 1)) + 1.0
    return RunEstimate(
        samples=int(n) if n < 2**62 else 2**62,
        log_samples=int(n_log) if n_log < 2**62 else 2**62,
        reference_bytes=n * _reference_bytes_per_sample(nq, nv),
        log_bytes=n_log * _log_bytes_per_sample(nq, nv),
    )


def _available_memory() -> int | None:
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def memory_limit() -> tuple[float, str]:
    """``(bytes, how it was set)``: ``TTCAF_MEMORY_LIMIT_MB`` or half of the available memory."""
    env = os.environ.get(MEMORY_LIMIT_ENV)
    if env:
        try:
            mb = float(env)
        except ValueError:
            raise ConfigurationError(
                f"{MEMORY_LIMIT_ENV} must be a number of MB, got {env!r}"
            ) from None
        if not mb > 0:
            raise ConfigurationError(f"{MEMORY_LIMIT_ENV} must be > 0, got {env!r}")
        return mb * 1e6, f"{MEMORY_LIMIT_ENV}={env}"
    avail = _available_memory()
    if avail is None:
        return math.inf, "unknown available memory"
    return 0.5 * avail, f"half of the available memory; {MEMORY_LIMIT_ENV} sets it"


def format_bytes(n: float) -> str:
    """``1536 -> '1.5 KiB'`` (binary units)."""
    if not math.isfinite(n):
        return str(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024.0 or unit == "PiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{n:.0f} B"
        n /= 1024.0
    return f"{n:.3g} EiB"  # pragma: no cover


def check_memory(est: RunEstimate, nq: int, nv: int, log_every: int = 1, limit=None) -> None:
    """Raise :class:`ResourceLimit` when ``est`` does not fit under the memory limit.

    The message gives the need, the limit and the ways under it: a shorter
    ``duration``, a lower ``simulation.control_rate`` or, when the reference
    alone fits, the ``simulation.log_every`` that makes the log fit.
    """
    lim, how = memory_limit() if limit is None else (float(limit), "given")
    if est.total_bytes <= lim:
        return
    msg = (
        f"the run needs about {format_bytes(est.total_bytes)} of memory "
        f"({est.samples:.3g} control samples: reference {format_bytes(est.reference_bytes)}, "
        f"log {format_bytes(est.log_bytes)}), above the limit of {format_bytes(lim)} ({how}); "
        "shorten duration or lower simulation.control_rate"
    )
    room = lim - est.reference_bytes
    if room > 0:
        per = _log_bytes_per_sample(nq, nv)
        need = math.ceil((est.samples - 1) / max(room / per - 1.0, 1.0))
        if need > log_every:
            msg += f", or keep every N-th sample of the log: simulation.log_every = {need}"
    raise ResourceLimit(msg)


# ------------------------------------------------------------------ time
_UNIT_CACHE: dict[str, float] = {}


def _unit_seconds(robot) -> float:
    """CPU seconds of one :meth:`Robot.compute` on this machine (median of 5 x 20 calls)."""
    key = f"{robot.name}:{robot.nv}"
    if key not in _UNIT_CACHE:
        q, v = robot.posture, np.zeros(robot.nv)
        robot.compute(q, v)
        runs = []
        for _ in range(5):
            t = time.process_time()
            for _ in range(20):
                robot.compute(q, v)
            runs.append((time.process_time() - t) / 20)
        _UNIT_CACHE[key] = float(np.median(runs))
    return _UNIT_CACHE[key]


def estimate_seconds(robot, samples: int, substeps: int = 1) -> tuple[float, float]:
    """Rough CPU seconds ``(planning, simulation)`` of a run of ``samples`` control samples.

    In units of one ``Robot.compute`` timed here: about 22 per reference
    sample in Python (inverse kinematics; 0.8 on the compiled planner, used
    whenever the extension is available: 0.4-1.3 measured on the paper's arm
    and the UR5, short runs the most per sample) and ``16 + 12 substeps`` per
    control step (the controller and its estimator, then RK4 with four dynamics
    calls per substep), measured on the UR5 and the paper's arm (22-27 and
    24-32 units); good to a factor of about two.
    """
    from ..sim import native

    u = _unit_seconds(robot)
    plan = 0.8 if native.available() else 22.0
    return plan * u * samples, (16.0 + 12.0 * max(int(substeps), 1)) * u * samples


# ------------------------------------------------------------------ geometry
def _side_of_arm(robot, q0, n) -> np.ndarray:
    """Signed distances along ``n`` (m) from the contact point to the joints of its
    chain (those at least 1 cm away from it), at ``q0``."""
    import pinocchio as pin

    m, d = robot.model, robot.data
    pin.framesForwardKinematics(m, d, q0)
    p = d.oMf[robot.frame_id].translation
    out = []
    j = m.frames[robot.frame_id].parentJoint
    while j > 0:
        x = d.oMi[j].translation - p
        if float(np.linalg.norm(x)) >= 0.01:
            out.append(float(x @ n))
        j = m.parents[j]
    return np.array(out)


def scenario_warnings(
    robot, plane, task, q0, *, duration, control_rate, m_eff, k_contact
) -> list[str]:
    """What looks wrong in a built scenario, as warning strings (empty: nothing).

    * the reference point never (or only partly) presses into the surface:
      the path is off the surface by more than the reference penetration;
    * the surface normal points away from the arm: at ``q0`` the joints of the
      contact frame's chain lie on the inner side of the surface (median
      distance over 2 cm);
    * the contact is too stiff for the control period: ``omega dt > 1`` with
      ``omega = sqrt(k / m_eff)`` (``k`` the contact stiffness the task reaches,
      N/m; ``m_eff`` the mass the contact sees, kg): the sampled force loop
      cannot follow a contact that rings faster than it samples.
    """
    out = []
    missing = list(getattr(robot, "missing_meshes", None) or [])
    if missing:
        shown = ", ".join(missing[:5])
        if len(missing) > 5:
            shown += f", ... ({len(missing) - 5} more)"
        out.append(
            f"{len(missing)} mesh file(s) of {robot.name} not found (the animation draws "
            f"what it can without them): {shown}; give robot.package_dirs"
        )
    n = plane.normal
    T = min(float(duration), float(getattr(task.path, "period", duration)))
    ts = np.linspace(0.0, T, 201)
    if getattr(task, "curved", False):  # the path is projected onto the surface: on it
        height = np.zeros_like(ts)
    else:
        height = np.array([float((task.path.position(t) - plane.point) @ n) for t in ts])
    pen = np.array([task.penetration(t)[0] for t in ts])
    f = np.array([task.force.value(t) for t in ts])
    want = f > 0
    miss = want & (pen - height <= 0.0)
    if want.any() and miss.all():
        out.append(
            f"no contact along the path: it runs {100 * float(height.min()):.3g} cm or more "
            f"above the surface, farther than the reference penetration "
            f"({1000 * float(pen.max()):.3g} mm); put task.start and task.end on the surface"
        )
    elif miss.any():
        out.append(
            f"no contact along {100 * miss.mean():.0f} % of the path: it runs up to "
            f"{100 * float(height.max()):.3g} cm above the surface"
        )
    side = _side_of_arm(robot, q0, n)
    if side.size and float(np.median(side)) < -0.02:
        inner = int(np.count_nonzero(side < 0.0))
        out.append(
            f"the surface normal {np.round(n, 3).tolist()} points away from the arm: at the "
            f"start, {inner} of its {side.size} joints lie on the inner side of the surface "
            f"(median {100 * float(np.median(side)):.3g} cm); surface.normal must point out "
            "of the surface, towards the robot"
        )
    if m_eff > 0 and math.isfinite(m_eff) and k_contact > 0:
        omega = math.sqrt(k_contact / m_eff)
        dt = 1.0 / control_rate
        if omega * dt > 1.0:
            out.append(
                f"contact too stiff for the control step: stiffness {k_contact:.3g} N/m on an "
                f"effective mass of {m_eff:.3g} kg rings at {omega:.3g} rad/s, "
                f"{omega * dt:.3g} rad per control period; the sampled force loop needs well "
                f"under 1: raise simulation.control_rate above {2.0 * omega:.3g} Hz or "
                "soften the contact"
            )
    return out


def start_rotation_warning(robot, q0, q_ref0, limit_deg: float = 2.0) -> str | None:
    """A warning when ``robot.q0`` holds the contact frame more than ``limit_deg`` off the
    rotation of the reference's first sample (``task.orientation = "normal"`` turns the
    tool onto the surface normal; with ``q0`` and no ``seed`` the run starts at ``q0``):
    the inner law then closes that rotation in a few of its time constants, which asks
    far more torque than the task (the xarm7 on a 45 degree plane: 175 samples at the
    effort limit, or a divergence). ``None`` when the start is on the reference."""
    R0 = robot.frame_pose(q0).rotation
    R1 = robot.frame_pose(q_ref0).rotation
    c = 0.5 * (float(np.trace(R0.T @ R1)) - 1.0)
    angle = math.degrees(math.acos(min(1.0, max(-1.0, c))))
    if angle <= limit_deg:
        return None
    return (
        f"robot.q0 holds the contact frame {angle:.3g} degrees off the rotation the reference "
        'starts with (task.orientation = "normal": the tool along the surface normal); the '
        "first samples close that rotation at the inner law's rate and may saturate the "
        "joints: give robot.seed instead of robot.q0 (the run then starts on the reference), "
        'or set task.orientation = "keep" (the rotation at q0)'
    )


# ------------------------------------------------------------------ progress
class _Bar:
    def __init__(self, bar):
        self._bar = bar

    def update_to(self, k: int, total: int | None = None) -> None:
        self._bar.update(k - self._bar.n)

    def update(self, n: int = 1) -> None:
        self._bar.update(n)

    def close(self) -> None:
        self._bar.close()


def progress_bar(total: int, desc: str, enabled, unit: str = "sample"):
    """A tqdm bar on stderr, or ``None``.

    ``enabled``: False (none), True (only when stderr is a terminal, shown
    after a second) or ``"always"`` (also into a file or pipe). The object has
    ``update(n)``, ``update_to(k)`` and ``close()``.
    """
    if not enabled or (enabled != "always" and not sys.stderr.isatty()):
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        return None
    delay = 0.0 if enabled == "always" else 1.0
    return _Bar(
        tqdm(
            total=total,
            desc=desc,
            unit=unit,
            delay=delay,
            mininterval=0.5,
            leave=False,
            file=sys.stderr,
        )  # fmt: skip
    )
