"""Running a scenario: build, pre-run checks, stability check, calibration, simulation, metrics.

:func:`run` chains the steps of one simulated run: :func:`~ttcaf_pin.scenario.build.build`,
:func:`preflight_warnings` (plant step, time estimates, warnings),
:func:`check_built` (the stability check of :mod:`ttcaf_pin.check`), a
calibration (a recorded one, ``robot.calibration``, or the free-space phase of
``task.calibrate``) that rebuilds the controller on the identified model, the
simulation, and the merge of what each step found into the metrics.
"""

from __future__ import annotations

import dataclasses

from ..control.law import Controller
from ..control.presets import default_estimator_of
from ..exceptions import ConfigurationError, RunWarning
from ..sim.loop import simulate
from ..sim.result import Result
from ..sim.step_plan import plan_plant_step
from . import preflight
from .build import Built, build, build_controller, resolve_path
from .calibration import Calibration, calibrate
from .validate import (
    calibration_config,
    identification_settings,
    scenario_error,
    unknown_surface,
)

__all__ = ["user_gains", "check_built", "preflight_warnings", "run", "run_calibration"]


def user_gains(sc) -> set[str]:
    """Dotted keys of the gains this scenario sets (the check refuses, never lowers, them)."""
    out = {"estimator.gain"} if {"gain", "gain_ratio"} & set(sc.estimator) else set()
    out |= {f"controller.{k}" for k in ("K", "kappa", "k_f", "gamma") if k in sc.controller}
    return out


def check_built(sc, built: Built, *, auto_lower: bool = True, inner: bool = True):
    """The pre-run check of :mod:`ttcaf_pin.check` on the objects of
    :func:`~ttcaf_pin.scenario.build.build`."""
    from ..sim.check import check_built as check_objects

    view = built
    if unknown_surface(sc):  # the check sees the surface where it is first believed
        view = dataclasses.replace(built, plane=built.task.plane)
    report = check_objects(
        view, sc.duration, user_set=user_gains(sc), auto_lower=auto_lower, inner=inner
    )
    built.controller = view.controller  # (a lowered default gain)
    return report


def preflight_warnings(sc, b: Built, on_note=None) -> list[str]:
    """Checks of built objects (:func:`~ttcaf_pin.scenario.build.build`) before the first
    sample: the plant step (raises :class:`~ttcaf_pin.exceptions.UnstableStep`), a time
    estimate for ``on_note`` when the run looks long, and the warnings of
    :func:`~ttcaf_pin.scenario.preflight.scenario_warnings` (returned)."""
    config = b["config"]
    sp = plan_plant_step(b["robot"], b["plane"], b["contact"], b["task"], config, b["q0"])
    if on_note is not None:
        n = int(round(sc.duration * config.control_rate)) + 1
        _, t_sim = preflight.estimate_seconds(b["robot"], n, sp.substeps)
        if t_sim > 60.0:
            on_note(
                f"simulating {n:,} control steps x {sp.substeps} plant substeps: about "
                f"{t_sim / 60:.2g} min (rough)"
            )
    out = preflight.scenario_warnings(
        b["robot"],
        b["plane"],
        b["task"],
        b["q0"],
        duration=sc.duration,
        control_rate=b["config"].control_rate,
        m_eff=sp.m_eff,
        k_contact=sp.k_probe,
    )
    ctype = sc.controller.get("type", "ttcaf")
    etype = sc.estimator.get("type")
    identified = identification_settings(sc).get("model", "none") != "none"
    if (
        etype
        and etype != "sensor"
        and not identified  # sensorless on purpose: the identified law closes the loop
        and default_estimator_of(ctype) == "sensor"
    ):
        out.append(
            f"controller.type = {ctype!r} is built on a force sensor, but estimator.type "
            f"= {etype!r} replaces the sensor: this run measures no force (it feeds "
            f"{etype!r} estimates to the {ctype!r} law); remove [estimator] type for the "
            "sensor, or use a sensorless controller (ttcaf, ttcaf-fb)"
        )
    task = b["task"]
    note = getattr(getattr(task, "track", task), "planning_note", None)
    out += [note] if note else []
    r, traj = sc.robot, b["trajectory"]
    if "q0" in r and "seed" not in r and sc.task.get("orientation", "normal") != "keep":
        q_ref0 = traj.q[0] if hasattr(traj, "q") else traj.sample(0)[0]
        w = preflight.start_rotation_warning(b["robot"], b["q0"], q_ref0)
        out += [w] if w else []
    return out


def run(
    sc,
    *,
    progress: bool = False,
    on_warning=None,
    on_note=None,
    check: bool = True,
    stacklevel: int = 2,
) -> Result:
    """Build, check and simulate; returns a :class:`~ttcaf_pin.simulation.Result`.

    The stability check of :mod:`ttcaf_pin.check` runs first unless ``check=False``
    (or ``simulation.check = false``): what it found is in ``metrics["check"]``, a
    default gain it lowered in ``metrics["warnings"]``; it raises
    :class:`~ttcaf_pin.exceptions.GainRefused` for an unstable gain the file sets.

    The warnings of :func:`preflight_warnings` go to ``on_warning(message)`` before
    the simulation starts (when given) and into ``metrics["warnings"]``.
    Without ``on_warning``, every warning of the finished run (those and the
    run's own, e.g. "the run does not track") is also issued as a
    :class:`~ttcaf_pin.exceptions.RunWarning` through :mod:`warnings`.
    ``on_note(message)`` receives time estimates of long runs. ``stacklevel``: that of
    the :class:`~ttcaf_pin.exceptions.RunWarning` (2: the caller of this function).
    """
    b = build(sc, progress=progress, on_note=on_note)
    warns = preflight_warnings(sc, b, on_note=on_note)
    if on_warning is not None:  # before the check, which may refuse the run
        for w in warns:
            on_warning(w)
    check = check and sc.simulation.get("check", True)
    if check and not isinstance(b["controller"], Controller):
        # the check linearises the built-in law: a controller on the bare protocol has none
        check = False
        warns = [
            *warns,
            f"check: skipped for controller {b['controller'].name!r} (the "
            "stability check covers the built-in laws only)",
        ]
    report = check_built(sc, b, inner=False) if check else None
    if report is not None:
        if on_warning is not None:
            for w in report.warnings:
                on_warning(w)
        warns = [*warns, *report.warnings]
    window = tuple(sc.window) if sc.window else None
    cal = None
    if sc.robot.get("calibration"):  # a calibration from a recorded log (issue 27)
        from ..realdata.store import load_calibration

        path = resolve_path(sc, sc.robot["calibration"])
        try:
            rid, fr, _, _ = load_calibration(path, b["robot"])
        except ConfigurationError as exc:
            raise scenario_error(sc, str(exc), "robot.calibration") from None
        b["controller"] = build_controller(
            sc,  # the sensor's offsets stay out of the law
            b["robot"],
            b["task"],
            b["trajectory"],
            b["q0"],
            rid,
            fr.without_offset(),
        )
    if sc.task.get("calibrate", False):
        cal = run_calibration(sc, b)
        b["controller"] = build_controller(
            sc, b["robot"], b["task"], b["trajectory"], b["q0"], cal.robot, cal.friction
        )
    result = simulate(
        b["robot"],
        b["plane"],
        b["contact"],
        b["controller"],
        b["config"],
        b["q0"],
        name=sc.name,
        window=window,
        progress=progress,
        plant_model=b["plant_model"],
        friction=b["friction"],
    )
    if b["plant_error"] is not None:
        result.metrics["plant"] = b["plant_error"].params()
    if cal is not None:
        result.metrics["calibration"] = cal.info
        result.extra_logs["calibration"] = cal.log
    if report is not None:
        result.metrics["check"] = report.to_dict()
    after = result.metrics.get("warnings", [])  # the run's own, after the pre-run ones
    result.metrics["warnings"] = []
    for w in [*warns, *after]:
        preflight.add_warning(result.metrics, w)
    if on_warning is None:  # a Python user sees them too, not only metrics.json
        import warnings as _w

        for w in result.metrics["warnings"]:
            _w.warn(w, RunWarning, stacklevel=stacklevel)
    return result


def run_calibration(sc, built: Built | None = None) -> Calibration:
    """The free-space calibration phase before ``t = 0`` on this scenario's plant.

    :func:`~ttcaf_pin.scenario.calibration.calibrate` about the start pose; returns
    its :class:`~ttcaf_pin.scenario.calibration.Calibration`.
    """
    b = built or build(sc)
    cfg = b["config"]
    return calibrate(
        b["robot"],
        b["contact"],
        b["q0"],
        dt=cfg.dt,
        config=calibration_config(sc),
        plant_model=b["plant_model"],
        friction=b["friction"],
        integrator=cfg.integrator,
        q_noise=cfg.q_noise,
        v_noise=cfg.v_noise,
        seed=cfg.seed,
        backend=cfg.backend,
    )
