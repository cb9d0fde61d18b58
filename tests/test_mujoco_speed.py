"""MuJoCo runs on compiled code (issue "speed everywhere").

A run with ``[simulation] engine = "mujoco"`` runs on the compiled loop with MuJoCo as
its plant (``src/mujoco_plant.hpp``) when the extension has MuJoCo's headers and the
plant needs no Python per sample (``MujocoPlant.native_support``); otherwise on the
Python loop, whose controller steps compiled (``Controller.compiled_step``) under
``backend = "auto"``. Oracles: the pure-Python run (``backend = "python"``), sample by
sample, over a run short enough that ``rho r`` has not amplified round-off yet; the
plant's pieces (contact force, steps) against the Python plant's on a twin plant; and
``metrics.json``'s ``backend`` / ``backend_reason`` saying where each part runs.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("mujoco")

from ttcaf_pin import compiled, native  # noqa: E402
from ttcaf_pin.scenario import paper_scenario  # noqa: E402

pytestmark = pytest.mark.skipif(not native.available(), reason="no compiled extension")
_MJ_LOOP = native.available() and hasattr(compiled.load(), "MUJOCO_HEADER_VERSION")
needs_mujoco_loop = pytest.mark.skipif(not _MJ_LOOP, reason="extension without MuJoCo")

_KEYS = ("q", "v", "tau", "f", "f_hat", "e", "edot", "p", "delta")


def _pair(duration: float, **over):
    out = {}
    for backend in ("python", "auto"):
        sc = paper_scenario(
            duration=duration,
            **{"simulation.engine": "mujoco", "simulation.backend": backend, **over},
        )
        out[backend] = sc.run(check=False)
    return out["python"], out["auto"]


def _same_logs(py, fast, tol: float) -> None:
    for key in _KEYS:
        a, b = getattr(py, key), getattr(fast, key)
        assert a.shape == b.shape
        scale = max(float(np.abs(a).max()), 1e-9)
        for k in range(len(a)):
            err = float(np.linalg.norm(np.atleast_1d(a[k] - b[k])))
            assert err <= tol * scale, (key, k, err)
    assert np.array_equal(py.saturated, fast.saturated)


def _user_law_pair(duration: float, **over):
    """The paper preset on MuJoCo's ``law`` contact with a user's subclass of its law
    (not compiled: the Python loop), on both backends."""
    import copy

    from ttcaf_pin.simulation import simulate

    out = {}
    for backend in ("python", "auto"):
        sc = paper_scenario(
            duration=duration,
            **{"simulation.engine": "mujoco", "simulation.mujoco_contact": "law", **over},
        )
        b = sc.build()
        law = copy.copy(b["contact"])
        law.__class__ = type("UserLaw", (type(law),), {})  # the same law, a plug-in
        cfg = replace(b["config"], backend=backend)
        out[backend] = simulate(b["robot"], b["plane"], law, b["controller"], cfg, b["q0"])
    return out["python"], out["auto"]


@pytest.mark.parametrize(
    ("over", "duration"),
    [
        # the momentum observer amplifies round-off faster (so does the own plant's
        # compiled loop): 100 samples
        ({"estimator": {"type": "momentum"}}, 0.1),
        ({}, 0.15),
    ],
)
def test_python_loop_steps_the_controller_compiled(over, duration):
    py, fast = _user_law_pair(duration, **over)
    assert py.metrics["engine"] == fast.metrics["engine"] == "mujoco"
    assert py.metrics["backend"] == fast.metrics["backend"] == "python"  # the loop
    why = fast.metrics["backend_reason"]
    assert "not covered by the compiled loop" in why, why
    assert "controller steps compiled" in why, why
    assert py.metrics["backend_reason"] == "backend = 'python'"
    assert np.abs(py.f).max() > 0.1  # in contact
    # the compiled step equals the Python step per step to 1e-12; the closed loop grows
    # round-off (1e-9 over 100-150 samples, as the own plant's compiled loop, test_native)
    _same_logs(py, fast, 1e-9)


@needs_mujoco_loop
@pytest.mark.parametrize(
    ("over", "duration"),
    [
        ({}, 0.15),  # calibrated (Kelvin-Voigt) contact, fuzzy estimator
        ({"controller.type": "ttca", "estimator": {"type": "momentum"}}, 0.1),
        # condim 3: the measured force's friction (stick-slip) grows round-off faster
        ({"environment.friction": 0.3, "estimator": {"type": "sensor"}}, 0.08),
        ({"simulation.mujoco_contact": "native", "simulation.substeps": 3}, 0.1),
        # the scenario's law applied at every MuJoCo stage (a passive-force callback)
        ({"simulation.mujoco_contact": "law", "estimator": {"type": "momentum"}}, 0.1),
        ({"simulation.mujoco_contact": "law", "environment.friction": 0.3}, 0.15),
    ],
)
def test_mujoco_run_on_the_compiled_loop(over, duration):
    py, fast = _pair(duration, **over)
    assert fast.metrics["engine"] == "mujoco"
    assert fast.metrics["backend"] == "native" and "backend_reason" not in fast.metrics
    assert np.abs(py.f).max() > 0.1  # in contact
    _same_logs(py, fast, 1e-9)


def _kinova_sphere(**over):
    """The Kinova (three continuous joints: a joint map) on the sphere case."""
    import sys
    from pathlib import Path

    from ttcaf_pin.scenario import Scenario

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from surface_cases import case

    d = case("kinova", "sphere", "circle", 0.15)
    d["task"]["orientation"] = "keep"  # (the tool axis cannot follow the normal)
    return Scenario.from_dict(d).replace(**over)


@needs_mujoco_loop
@pytest.mark.parametrize("mode", ["calibrated", "law", "kinova"])
def test_compiled_mujoco_plant_pieces_match_the_python_plant(mode):
    """Contact force and steps, on twin plants (MuJoCo warm-starts from its MjData)."""
    from ttcaf_pin.sim.engine import make_plant

    over = {"simulation.engine": "mujoco"}
    if mode == "kinova":
        b = _kinova_sphere(**over).build()
        assert not make_plant(
            b["robot"], b["plane"], b["contact"], b["config"], b["controller"].task, b["q0"]
        )._identity
    else:
        over["simulation.mujoco_contact"] = mode
        b = paper_scenario(**over, **{"environment.friction": 0.3}).build()
    args = (b["robot"], b["plane"], b["contact"], b["config"], b["controller"].task, b["q0"])
    py, twin = make_plant(*args), make_plant(*args)
    b["controller"].reset(0.0, b["q0"], np.zeros(b["robot"].nv))
    nat = native.NativeLoop(b["controller"], twin, 10)
    rng = np.random.default_rng(3)
    q, v = b["q0"].copy(), np.zeros(b["robot"].nv)
    touched = 0
    for i in range(40):
        tau = rng.normal(0.0, 2.0, b["robot"].nv)
        f, delta, _, _ = py.contact_force(q, v)
        fn, dn, pn = nat.contact_force(q, v)
        touched += delta > 0
        assert np.abs(f - fn).max() <= 1e-12 * max(np.abs(f).max(), 1.0), i
        assert abs(delta - dn) <= 1e-15 and np.array_equal(py.point, pn)
        qp, vp = py.advance(q, v, tau, 1e-3 / 3, 3, "rk4")
        qn, vn = nat.advance(q, v, tau, 1e-3 / 3, 3, "rk4")
        assert np.abs(qp - qn).max() <= 1e-13 and np.abs(vp - vn).max() <= 1e-11, i
        q, v = qp, vp + rng.normal(0.0, 0.05, len(v))
    assert touched > 5


@needs_mujoco_loop
@pytest.mark.parametrize("shape", ["plane", "sphere", "mesh"])
def test_ur5_hunt_crossley_relinearised_on_the_compiled_loop(shape):
    """The calibrated Hunt-Crossley law re-linearised at every sample (solref and the
    surface geom moved in place; a smooth mesh's geom along its local normal, by the
    smooth surface's height over the facets) on the compiled loop: as the Python loop."""
    import sys
    from pathlib import Path

    from ttcaf_pin.scenario import Scenario

    here = Path(__file__).resolve().parent
    if shape == "plane":
        sc = Scenario.from_toml(here.parent / "examples" / "ur5_table.toml").replace(duration=0.15)
    else:
        sys.path.insert(0, str(here))
        from surface_cases import case

        sc = Scenario.from_dict(case("ur5", shape, "circle", 0.15))
    out = {}
    for backend in ("python", "auto"):
        over = {"simulation.engine": "mujoco", "simulation.backend": backend}
        out[backend] = sc.replace(**over).run(check=False)
    py, fast = out["python"], out["auto"]
    assert py.metrics["contact_model"] == "hunt-crossley"
    assert fast.metrics["backend"] == "native", fast.metrics.get("backend_reason")
    assert np.abs(py.f).max() > 0.1
    _same_logs(py, fast, 1e-9)


def test_python_loop_with_an_uncovered_controller_says_so():
    """On the Python loop, a controller the compiled step does not cover (online
    identification) steps in Python: ``backend_reason`` says why."""
    over = {"controller.type": "ttca", "estimator": {"type": "momentum"}}
    _, fast = _user_law_pair(0.05, **over, identification={"model": "linear"})
    why = fast.metrics["backend_reason"]
    assert "identification" in why and "controller steps in Python too" in why, why


@needs_mujoco_loop
def test_mujoco_loop_needs_the_headers_of_the_installed_version(monkeypatch):
    """An extension built without MuJoCo's headers, or for another MuJoCo: the Python
    loop, and ``backend_reason`` says why."""
    import ttcaf_pin.sim.native as sim_native

    sc = paper_scenario(duration=0.02, **{"simulation.engine": "mujoco"})
    header = compiled.load().MUJOCO_HEADER_VERSION
    monkeypatch.setattr(sim_native, "_mujoco_version", lambda: header + 1)
    m = sc.run(check=False).metrics
    assert m["backend"] == "python"
    assert f"the extension was built for {header}" in m["backend_reason"], m["backend_reason"]
    monkeypatch.undo()

    class WithoutHeaders:  # the module as a build without MuJoCo's headers has it
        def __getattr__(self, name):
            if name == "MUJOCO_HEADER_VERSION":
                raise AttributeError(name)
            return getattr(compiled.load(), name)

    monkeypatch.setattr(sim_native, "_load", WithoutHeaders)
    m = sc.run(check=False).metrics
    assert m["backend"] == "python" and "without MuJoCo's headers" in m["backend_reason"]
    assert "controller steps compiled" in m["backend_reason"]


@needs_mujoco_loop
def test_kinova_joint_map_on_the_compiled_loop_diverges_as_the_python_loop():
    """The Kinova's sphere case runs away on MuJoCo within 0.02 s (both loops): the
    compiled loop, through the joint map, stops at the same sample with the same
    message."""
    from ttcaf_pin.exceptions import SimulationDiverged

    msgs = {}
    for backend in ("python", "native"):
        sc = _kinova_sphere(**{"simulation.engine": "mujoco", "simulation.backend": backend})
        with pytest.raises(SimulationDiverged) as exc:
            sc.run(check=False)
        msgs[backend] = str(exc.value)
    assert msgs["python"] == msgs["native"], msgs


@needs_mujoco_loop
def test_a_mujoco_error_in_the_compiled_plant_is_an_exception():
    """MuJoCo's default error handler exits the process; around the compiled calls it
    raises instead (the Python bindings raise ``FatalError``), and the law's callback
    is uninstalled."""
    import mujoco

    from ttcaf_pin.sim.engine import make_plant

    b = paper_scenario(
        **{"simulation.engine": "mujoco", "simulation.mujoco_contact": "law"}
    ).build()
    args = (b["robot"], b["plane"], b["contact"], b["config"], b["controller"].task, b["q0"])
    plant = make_plant(*args)
    b["controller"].reset(0.0, b["q0"], np.zeros(b["robot"].nv))
    nat = native.NativeLoop(b["controller"], plant, 10)
    q, v, tau = b["q0"], np.zeros(b["robot"].nv), np.zeros(b["robot"].nv)
    plant.m.opt.integrator = 99  # mj_step: "invalid integrator" (mju_error)
    with pytest.raises(mujoco.FatalError, match="invalid integrator"):
        plant.advance(q, v, tau, 1e-3, 1, "rk4")
    with pytest.raises(RuntimeError, match="MuJoCo error: mj_step: invalid integrator"):
        nat.advance(q, v, tau, 1e-3, 1, "rk4")
    assert mujoco.get_mjcb_passive() is None
    plant.m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    qn, vn = nat.advance(q, v, tau, 1e-3, 1, "rk4")  # and it steps again
    assert np.all(np.isfinite(qn)) and np.all(np.isfinite(vn))
