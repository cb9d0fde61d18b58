"""Plant engines are a registry like the controllers': a user :class:`Engine` registered by
name or named by import path ``"module:Class"`` in a scenario, errors that list the choices;
the compiled loop runs the built-in pinocchio engine only."""

from __future__ import annotations

import sys
import textwrap
import types

import numpy as np
import pytest

import ttcaf_pin as tp
from ttcaf_pin.exceptions import ConfigurationError, ScenarioError
from ttcaf_pin.registry import Registry
from ttcaf_pin.scenario import Scenario, load_scenario, paper_scenario
from ttcaf_pin.sim import native
from ttcaf_pin.sim.config import SimulationConfig
from ttcaf_pin.sim.engine import (
    ENGINES,
    Engine,
    MujocoEngine,
    PinocchioEngine,
    make_plant,
    register_engine,
    resolve_engine,
)
from ttcaf_pin.sim.plant import Plant

DURATION = 0.05  # s: 50 control samples of the bundled arm
LOGGED = ("q", "v", "tau", "f", "f_hat", "p")

# a run this short does not track (and is not meant to): its warnings are not the point
pytestmark = pytest.mark.filterwarnings("ignore::ttcaf_pin.exceptions.RunWarning")


class WrappedPinocchio(PinocchioEngine):
    """The built-in plant, built by a user engine (counts the plants it built)."""

    name = "test-wrapped"
    built = 0

    def make_plant(self, *args, **kw):
        type(self).built += 1
        return super().make_plant(*args, **kw)


@pytest.fixture
def wrapped():
    register_engine(WrappedPinocchio)
    WrappedPinocchio.built = 0
    yield WrappedPinocchio
    ENGINES.pop("test-wrapped", None)


def _run(engine: str, backend: str = "python"):
    return paper_scenario(
        duration=DURATION, **{"simulation.engine": engine, "simulation.backend": backend}
    ).run()


@pytest.fixture(scope="module")
def reference():
    """The built-in pinocchio engine on the Python loop."""
    return _run("pinocchio")


def _assert_same_run(r, ref):
    assert r.metrics["engine"] == "pinocchio"  # the plant a user engine built
    for key in LOGGED:
        a, b = np.asarray(getattr(r, key)), np.asarray(getattr(ref, key))
        assert a.shape == b.shape and a.shape[0] == int(round(DURATION * 1000)) + 1
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12, err_msg=key)
    for key in ("force_error_peak_N", "force_error_rms_pct", "position_error_peak"):
        assert r.metrics[key] == pytest.approx(ref.metrics[key], rel=1e-12, abs=1e-12), key


def test_engines_are_a_registry_with_the_built_ins_in_order():
    assert isinstance(ENGINES, Registry)
    assert ENGINES.kind == "engine" and ENGINES.base is Engine
    assert list(ENGINES)[:2] == ["pinocchio", "mujoco"]
    assert ENGINES["pinocchio"] is PinocchioEngine and ENGINES["mujoco"] is MujocoEngine
    assert "pinocchio" in ENGINES and "bullet" not in ENGINES  # what the callers ask
    assert ", ".join(ENGINES).startswith("pinocchio, mujoco")
    assert PinocchioEngine.moving_surfaces and not MujocoEngine.moving_surfaces
    # the old paths and the top level are the same objects
    from ttcaf_pin import simulation
    from ttcaf_pin.sim import config

    assert config.ENGINES is ENGINES and simulation.ENGINES is ENGINES
    assert tp.register_engine is register_engine and tp.ENGINES is ENGINES
    assert tp.Engine is Engine and simulation.register_engine is register_engine
    assert {"register_engine", "Engine", "ENGINES"} <= set(tp.__all__)


def test_registered_engine_runs_like_the_built_in(wrapped, reference):
    r = _run("test-wrapped")
    assert wrapped.built == 1
    assert r.metrics["backend"] == "python"
    _assert_same_run(r, reference)


@pytest.mark.skipif(not native.available(), reason="compiled extension not built")
def test_user_engine_falls_back_to_the_python_loop_naming_it(wrapped, reference):
    assert _run("pinocchio", "auto").metrics["backend"] == "native"  # the built-in: compiled
    r = _run("test-wrapped", "auto")
    assert r.metrics["backend"] == "python"
    assert "test-wrapped" in r.metrics["backend_reason"], r.metrics["backend_reason"]
    _assert_same_run(r, reference)
    with pytest.raises(ConfigurationError, match="test-wrapped"):
        _run("test-wrapped", "native")


@pytest.mark.skipif(not native.available(), reason="compiled extension not built")
def test_a_user_class_under_the_built_in_name_is_not_compiled(reference):
    impostor = type("Impostor", (PinocchioEngine,), {"name": "pinocchio"})
    register_engine(impostor, replace=True)
    try:
        r = _run("pinocchio", "auto")
    finally:
        register_engine(PinocchioEngine, replace=True)
    assert ENGINES["pinocchio"] is PinocchioEngine
    assert r.metrics["backend"] == "python" and "pinocchio" in r.metrics["backend_reason"]
    _assert_same_run(r, reference)


def test_scenario_file_names_an_engine_by_import_path(tmp_path, monkeypatch, reference):
    """A plug-in engine next to the scenario file, named by import path in
    ``[simulation] engine``: the run uses it (no PYTHONPATH needed)."""
    (tmp_path / "engine_plugin_beside.py").write_text(
        textwrap.dedent(
            """
            from ttcaf_pin.sim.engine import PinocchioEngine

            class Beside(PinocchioEngine):
                name = "test-beside"
                built = 0

                def make_plant(self, *args, **kw):
                    type(self).built += 1
                    return super().make_plant(*args, **kw)
            """
        )
    )
    text = paper_scenario(duration=DURATION, **{"simulation.backend": "python"}).to_toml()
    assert "\n[simulation]\n" in text
    line = 'engine = "engine_plugin_beside:Beside"'
    text = text.replace("\n[simulation]\n", f"\n[simulation]\n{line}\n")
    path = tmp_path / "engine.toml"
    path.write_text(text)
    monkeypatch.chdir("/")
    try:
        sc = load_scenario(str(path))
        assert sc.simulation["engine"] == "engine_plugin_beside:Beside"
        r = sc.run()
        beside = sys.modules["engine_plugin_beside"].Beside
        assert beside.built == 1 and "test-beside" not in ENGINES  # looked up, not added
        _assert_same_run(r, reference)
    finally:
        sys.modules.pop("engine_plugin_beside", None)


def test_unknown_engine_names_the_valid_choices(tmp_path):
    choices = "unknown engine 'bullet'; valid: pinocchio, mujoco"
    with pytest.raises(ConfigurationError, match=f"^{choices}"):
        SimulationConfig(duration=1.0, engine="bullet")
    with pytest.raises(ScenarioError) as err:
        paper_scenario(**{"simulation.engine": "bullet"})
    msg = str(err.value)
    assert "simulation.engine" in msg and choices in msg
    with pytest.raises(ConfigurationError, match="cannot import module"):
        SimulationConfig(duration=1.0, engine="no_such_module_xyz:Engine")
    with pytest.raises(ScenarioError, match="simulation.engine.*has no"):
        paper_scenario(**{"simulation.engine": "ttcaf_pin.sim.engine:Nope"})
    with pytest.raises(ConfigurationError, match="Engine subclass"):
        resolve_engine("ttcaf_pin.sim.plant:Plant")
    assert resolve_engine("ttcaf_pin.sim.engine:PinocchioEngine") is PinocchioEngine


def test_registration_is_checked_like_the_other_families(wrapped):
    with pytest.raises(ConfigurationError, match="Engine subclass"):
        register_engine(type("NotOne", (), {"name": "test-not"}))
    with pytest.raises(ConfigurationError, match="Engine subclass"):
        tp.register_engine(Plant)
    with pytest.raises(ConfigurationError, match="abstract"):
        register_engine(type("Abstract", (Engine,), {"name": "test-abstract"}))
    impostor = type("Impostor", (WrappedPinocchio,), {"name": "mujoco"})
    with pytest.raises(ConfigurationError, match="already registered.*replace=True"):
        register_engine(impostor)
    assert ENGINES["mujoco"] is MujocoEngine
    other = type("Other", (WrappedPinocchio,), {})
    with pytest.raises(ConfigurationError, match="'test-wrapped' is already registered"):
        tp.register_engine(other)
    assert register_engine(replace=True)(other) is other and ENGINES["test-wrapped"] is other
    assert register_engine(WrappedPinocchio, replace=True) is WrappedPinocchio


def test_make_plant_refuses_what_the_engine_cannot_run(wrapped):
    sc = paper_scenario(duration=DURATION)
    b = sc.build()
    robot, plane, contact = b["robot"], b["plane"], b["contact"]

    class Static(Engine):
        name = "test-static"

        def make_plant(self, robot, surface, contact, config, task=None, q0=None, **kw):
            return Plant(robot, surface, contact)

    class Broken(Engine):
        name = "test-broken"

        def make_plant(self, *args, **kw):
            return object()

    register_engine(Static)
    register_engine(Broken)
    try:
        moving = types.SimpleNamespace(set_time=lambda t: None)  # what marks a moving surface
        cfg = SimulationConfig(duration=DURATION, engine="test-static")
        with pytest.raises(ConfigurationError, match="moving surface.*'test-static'"):
            make_plant(robot, moving, contact, cfg)
        cfg_mj = SimulationConfig(duration=DURATION, engine="mujoco")
        only = 'moving surface runs on engine = "pinocchio" only'
        with pytest.raises(ConfigurationError, match=only):
            make_plant(robot, moving, contact, cfg_mj)
        assert type(make_plant(robot, plane, contact, cfg)) is Plant
        broken = SimulationConfig(duration=DURATION, engine="test-broken")
        with pytest.raises(ConfigurationError, match="'test-broken' built a object, not a BasePl"):
            make_plant(robot, plane, contact, broken)
        # the scenario refuses [surface.motion] on an engine without moving surfaces
        with pytest.raises(ScenarioError, match="surface.motion.*'test-static'"):
            d = paper_scenario(duration=DURATION).to_dict()
            d["surface"]["motion"] = {"amplitude": [0.0, 0.0, 0.001], "frequency": 0.5}
            d.setdefault("simulation", {})["engine"] = "test-static"
            Scenario.from_dict(d).build()
    finally:
        ENGINES.pop("test-static", None)
        ENGINES.pop("test-broken", None)


def test_a_registered_engine_reaches_sweep_workers(wrapped):
    from ttcaf_pin.scenario import install_plugins_in_worker, plugins_for

    d = paper_scenario(duration=DURATION, **{"simulation.engine": "test-wrapped"}).to_dict()
    blob = plugins_for([d])
    assert blob is not None  # a user registration: shipped with each task
    assert plugins_for([paper_scenario(duration=DURATION).to_dict()]) is None
    ENGINES.pop("test-wrapped")
    install_plugins_in_worker(blob)
    assert ENGINES["test-wrapped"] is WrappedPinocchio
