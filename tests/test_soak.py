"""Soak: 10 minutes simulated on the UR5 with contact lost and regained every 30 s.

The base is ``examples/ur5_table.toml`` (tool pressing on a rubber-padded table
while sliding 20 cm back and forth, f_d = 5 + 2 sin(pi t) N), run at 250 Hz to
fit the CPU budget. Every 30 s, at t = 15 s + 30 k, the reference lifts the
tool 1 cm off the table (raised-cosine ramps of 1 s, 1 s hold) and puts it
back: the contact is lost for about a second and regained. The lift is a
test-local :class:`~ttcaf_pin.reference.TaskReference` whose ``point`` adds
``n lift(t)``; the desired force is left as it is (the controller keeps
asking for it, as a real task would).

The path (10 s), the force (2 s) and the lift (30 s) make the task periodic
in 30 s, so the joint reference is planned for one period and repeated: the
planner is deterministic and converges to 1e-11 m at every sample, so the
repeated reference equals the planned one to that tolerance (checked at the
period's end). Planning 600 s directly would cost 20 times the 30 s period
(about 5 s of CPU here, against 84 s for the simulation); so would the
streaming reference (:class:`~ttcaf_pin.reference.StreamingTrajectory`), which
solves each of the 150 001 samples inside the loop: with a periodic task,
planning one period and repeating it is the cheaper bounded-memory reference.

The run happens in a child process, so that its peak RSS is its own. Checks:
* the contact is really lost (f = 0 in every lifted window) and regained;
* memory: the RSS growth from before the planning to the peak stays under
  the pre-flight estimate (+ 30 MB); the log's pages fill as it is written,
  so RSS grows over the run, but no faster than the log (a leak of 1 kB per
  control step would add 150 MB);
* no drift: the per-minute RMS and peak force error of the in-contact
  windows do not grow from the first minutes to the last.
Figures (peak RSS, errors per minute) are printed: run with ``-s`` to see them.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DURATION = 600.0  # s
RATE = 250.0  # Hz
LOG_EVERY = 2
PERIOD = 30.0  # s: lift every 30 s
LIFT_AT, HEIGHT, RAMP, HOLD = 15.0, 0.01, 1.0, 1.0  # s, m, s, s
SETTLE = 3.0  # s after touchdown excluded from the in-contact windows
SKIP = 5.0  # s at the start excluded (approach transient)


def lift(t: float) -> tuple[float, float, float]:
    """Height of the reference above the path (m) and its two derivatives."""
    s = (t % PERIOD) - LIFT_AT
    w = math.pi / RAMP
    if 0.0 <= s < RAMP:
        return (
            HEIGHT * (1 - math.cos(w * s)) / 2,
            HEIGHT * w * math.sin(w * s) / 2,
            (HEIGHT * w * w * math.cos(w * s) / 2),
        )
    if RAMP <= s < RAMP + HOLD:
        return HEIGHT, 0.0, 0.0
    if RAMP + HOLD <= s < 2 * RAMP + HOLD:
        u = s - RAMP - HOLD
        return (
            HEIGHT * (1 + math.cos(w * u)) / 2,
            -HEIGHT * w * math.sin(w * u) / 2,
            (-HEIGHT * w * w * math.cos(w * u) / 2),
        )
    return 0.0, 0.0, 0.0


def _rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        import os

        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


def soak(duration: float = DURATION) -> dict:
    """The soak run (in this process); returns its figures."""
    import dataclasses
    import threading
    import time

    from ttcaf_pin import preflight
    from ttcaf_pin.controllers import make_controller
    from ttcaf_pin.reference import JointTrajectory, TaskReference, plan_joint_reference
    from ttcaf_pin.scenario import Scenario
    from ttcaf_pin.simulation import simulate

    class LiftingTask(TaskReference):
        def point(self, t):
            p, v, a = super().point(t)
            h, hd, hdd = lift(t)
            n = self.plane.normal
            return p + n * h, v + n * hd, a + n * hdd

    c0 = time.process_time()
    sc = Scenario.from_toml(ROOT / "examples" / "ur5_table.toml").replace(
        duration=duration,
        **{"simulation.control_rate": RATE, "simulation.log_every": LOG_EVERY},
    )
    base = sc.replace(duration=0.01).build()  # objects only: the reference is planned below
    robot, plane, contact, q0 = base["robot"], base["plane"], base["contact"], base["q0"]
    tk = base["task"]
    task = LiftingTask(plane=tk.plane, path=tk.path, force=tk.force, belief=tk.belief)
    rss0 = _rss_mb()

    t0 = time.process_time()
    one = plan_joint_reference(robot, task, PERIOD, RATE, q0)
    plan_cpu = time.process_time() - t0
    m = int(round(PERIOD * RATE))
    closure = float(np.abs(one.q[m] - one.q[0]).max())
    n = int(round(duration * RATE)) + 1
    idx = np.arange(n) % m
    traj = JointTrajectory(dt=1.0 / RATE, q=one.q[idx], v=one.v[idx], a=one.a[idx], p=one.p[idx])
    del one
    ctrl0 = base["controller"]
    # the scenario's controller and estimator (fuzzy, gain 5e4), on the repeated reference
    ctrl = make_controller(
        ctrl0.name, robot, task, traj, estimator=ctrl0.estimator, gains=ctrl0.gains
    )
    config = dataclasses.replace(base["config"], duration=duration)  # rate, log_every: sc's
    est = preflight.estimate_run(duration, RATE, robot.nq, robot.nv, LOG_EVERY)

    samples = []  # (wall s, RSS MB) while simulating
    stop = threading.Event()

    def sampler():
        w0 = time.perf_counter()
        while not stop.wait(0.5):
            samples.append((time.perf_counter() - w0, _rss_mb()))

    th = threading.Thread(target=sampler, daemon=True)
    t0 = time.process_time()
    th.start()
    try:
        r = simulate(robot, plane, contact, ctrl, config, q0, window=(SKIP, duration))
    finally:
        stop.set()
        th.join()
    sim_cpu = time.process_time() - t0

    t, fn, fd = r.t, r.f_n, r.f_d_n
    e = fd - fn
    s = (t % PERIOD) - LIFT_AT
    lifted = (s >= RAMP) & (s < RAMP + HOLD)
    in_contact = ((s < 0) | (s >= 2 * RAMP + HOLD + SETTLE)) & (t >= SKIP)
    minutes = []
    for k in range(int(math.ceil(duration / 60.0))):
        sel = in_contact & (t >= 60.0 * k) & (t < 60.0 * (k + 1))
        minutes.append(
            {
                "minute": k,
                "rms_pct": 100 * float(np.sqrt(np.mean(e[sel] ** 2) / np.mean(fd[sel] ** 2))),
                "peak_pct": 100 * float(np.abs(e[sel]).max() / fd[sel].max()),
                "estimate_rms_N": float(np.sqrt(np.mean(np.sum((r.f_hat - r.f)[sel] ** 2, 1)))),
            }
        )
    cycles = int(duration // PERIOD)
    regain = []
    for c in range(cycles):
        t_down = c * PERIOD + LIFT_AT + 2 * RAMP + HOLD
        sel = (t >= t_down) & (t < t_down + SETTLE)
        if sel.any():
            regain.append(float(np.abs(e[sel]).max()))
    third = len(samples) // 5
    return {
        "duration": duration,
        "control_rate": RATE,
        "log_every": LOG_EVERY,
        "periodic_closure_rad": closure,
        "plan_cpu_s": plan_cpu,
        "sim_cpu_s": sim_cpu,
        "total_cpu_s": time.process_time() - c0,
        # the sampled RSS, not ru_maxrss: a child's ru_maxrss keeps the high-water mark
        # of the parent it was forked from (a long pytest session: 700 MB), not its own
        "peak_rss_mb": max([rss0, _rss_mb(), *(m for _, m in samples)]),
        "rss_before_mb": rss0,
        "rss_after_fifth_mb": samples[third][1] if samples else math.nan,
        "rss_end_mb": samples[-1][1] if samples else math.nan,
        "estimate_mb": est.total_bytes / 1e6,
        "lifted_max_force_N": float(fn[lifted].max()),
        "lifted_min_gap_mm": float(-1000 * r.delta[lifted].max()),
        "contact_cycles": cycles,
        "regain_peak_error_N": regain,
        "minutes": minutes,
    }


@pytest.mark.slow
def test_soak_ten_minutes_contact_lost_and_regained_every_30_s():
    r = subprocess.run(
        [sys.executable, __file__, str(DURATION)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads(r.stdout.strip().splitlines()[-1])
    print("\nsoak:", json.dumps({k: v for k, v in res.items() if k != "minutes"}, indent=1))
    for row in res["minutes"]:
        print("  minute {minute}: RMS {rms_pct:.3f} %, peak {peak_pct:.3f} %, "
              "f_hat RMS error {estimate_rms_N:.4f} N".format(**row))  # fmt: skip

    assert res["periodic_closure_rad"] < 1e-9  # the repeated reference is the planned one
    # contact lost in every lifted window, regained after each
    assert res["lifted_max_force_N"] == 0.0 and res["lifted_min_gap_mm"] > 3.0
    assert len(res["regain_peak_error_N"]) == res["contact_cycles"] == 20
    assert max(res["regain_peak_error_N"]) < 2.0  # N, of f_d = 3 ... 7 N
    # memory: bounded by the pre-flight estimate; over the last 4/5 no faster than the log
    assert res["peak_rss_mb"] - res["rss_before_mb"] < res["estimate_mb"] + 30.0
    assert res["rss_end_mb"] - res["rss_after_fifth_mb"] < 0.8 * res["estimate_mb"] + 20.0
    # no drift: the last minutes are no worse than the first ones
    rms = [row["rms_pct"] for row in res["minutes"]]
    peak = [row["peak_pct"] for row in res["minutes"]]
    early, late = slice(1, 4), slice(-3, None)
    assert max(rms[late]) <= 1.2 * max(rms[early]) + 0.02, rms
    assert max(peak[late]) <= 1.2 * max(peak[early]) + 0.1, peak
    slope = np.polyfit(np.arange(1, len(rms)), rms[1:], 1)[0]  # % per minute
    # drift is growth: a falling error (negative slope) is not one
    assert slope * (len(rms) - 1) < 0.2 * np.mean(rms[1:]) + 0.02, rms


if __name__ == "__main__":
    print(json.dumps(soak(float(sys.argv[1]) if len(sys.argv) > 1 else DURATION)))
