"""Registries and plug-ins (issue 14): one registry, import paths, user classes in workers."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from ttcaf_pin import registry
from ttcaf_pin.contact import CONTACT_MODELS, Spring, register_contact_model
from ttcaf_pin.controllers import CONTROLLERS, TTCAF, Controller, register_controller
from ttcaf_pin.estimators import ESTIMATORS, NoEstimator, register_estimator
from ttcaf_pin.exceptions import ConfigurationError, ScenarioError, UnknownName
from ttcaf_pin.scenario import paper_scenario, plugins_for

ROOT = Path(__file__).resolve().parents[1]


class Tuned(TTCAF):
    """TTCAF with one extra constructor parameter (set from [controller])."""

    name = "test-tuned"

    def __init__(self, robot, task, trajectory, *, extra_gain: float = 0.0, **kw):
        super().__init__(robot, task, trajectory, **kw)
        self.extra_gain = extra_gain


@pytest.fixture
def tuned():
    register_controller(Tuned)
    yield Tuned
    CONTROLLERS.pop("test-tuned", None)


@pytest.mark.parametrize(
    ("register", "reg", "base"),
    [
        (register_controller, CONTROLLERS, Controller),
        (register_contact_model, CONTACT_MODELS, Spring),
        (register_estimator, ESTIMATORS, NoEstimator),
    ],
)
def test_registry_refuses_silent_replacement_and_wrong_types(register, reg, base):
    builtin = next(iter(reg))
    impostor = type("Impostor", (base,), {"name": builtin})
    with pytest.raises(ConfigurationError, match="already registered.*replace=True"):
        register(impostor)
    assert reg[builtin] is not impostor
    with pytest.raises(ConfigurationError, match="subclass"):
        register(type("NotOne", (), {"name": "x"}))
    original = reg[builtin]
    try:  # an explicit replace is allowed, and undone
        assert register(replace=True)(impostor) is impostor
        assert reg[builtin] is impostor
    finally:
        reg.register(original, replace=True)
    assert reg[builtin] is original


def test_import_path_names_a_class():
    assert CONTACT_MODELS["ttcaf_pin.contact:Spring"] is Spring
    with pytest.raises(UnknownName, match="cannot import module"):
        CONTACT_MODELS["no_such_module_xyz:Spring"]
    with pytest.raises(ConfigurationError, match="ContactModel subclass"):
        CONTACT_MODELS["ttcaf_pin.contact:Plane"]
    sc = paper_scenario(**{"environment.model": "ttcaf_pin.contact:Spring", "duration": 0.2})
    assert isinstance(sc.build()["contact"], Spring)
    with pytest.raises(ScenarioError, match="environment.model"):
        paper_scenario(**{"environment.model": "ttcaf_pin.contact:Nope"})


def test_controller_takes_parameters_from_the_controller_table(tuned):
    sc = paper_scenario("test-tuned", **{"controller.extra_gain": 2.5, "duration": 0.2})
    ctrl = sc.build()["controller"]
    assert type(ctrl) is Tuned and ctrl.extra_gain == 2.5
    with pytest.raises(ScenarioError, match=r"controller\.extra_gian.*did you mean 'extra_gain'"):
        paper_scenario("test-tuned", **{"controller.extra_gian": 2.5})
    with pytest.raises(ScenarioError, match="controller.extra_gain"):  # ttcaf has no such key
        paper_scenario("ttcaf", **{"controller.extra_gain": 2.5})


def test_main_classes_refused_clearly_without_cloudpickle(monkeypatch, tuned):
    monkeypatch.setattr(Tuned, "__module__", "__main__")
    d = paper_scenario("test-tuned").to_dict()
    assert plugins_for([d]) is not None  # cloudpickle is there: shipped by value
    monkeypatch.setitem(sys.modules, "cloudpickle", None)
    with pytest.raises(ConfigurationError, match="__main__.*cloudpickle.*package.module:Class"):
        plugins_for([d])
    assert plugins_for([paper_scenario().to_dict()]) is None  # built-ins need nothing


def test_install_plugins_registers_the_shipped_class():
    cls = type("Lin2", (Spring,), {"name": "test-lin2"})
    blob = registry.plugin_payload([(CONTACT_MODELS, [])])
    assert blob is None
    CONTACT_MODELS.register(cls)
    try:
        blob = plugins_for([paper_scenario(**{"environment.model": "test-lin2"}).to_dict()])
        CONTACT_MODELS.pop("test-lin2")
        from ttcaf_pin.scenario import install_plugins_in_worker

        install_plugins_in_worker(blob)
        assert CONTACT_MODELS["test-lin2"].__name__ == "Lin2"
    finally:
        CONTACT_MODELS.pop("test-lin2", None)


# A user controller and a user contact model defined in a `python -c` session,
# run by a process pool and by a Dask LocalCluster (worker processes that never
# saw them). The oracle: they equal the built-ins they copy, variant by variant.
SESSION = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    from ttcaf_pin.contact import ContactModel, register_contact_model
    from ttcaf_pin.controllers import TTCAF, register_controller
    from ttcaf_pin.sweep import run_sweep

    @register_contact_model
    class Lin(ContactModel):
        name = "lin"
        def __init__(self, stiffness, friction=None):
            super().__init__(friction=friction)
            self.k = float(stiffness)
        def normal_force(self, delta, delta_dot):
            return self.k * delta if delta > 0.0 else 0.0
        def penetration_for(self, f_n):
            return f_n / self.k

    @register_controller
    class Mine(TTCAF):
        name = "mine"
        def __init__(self, robot, task, trajectory, *, scale=1.0, **kw):
            super().__init__(robot, task, trajectory, **kw)
            self.scale = scale
        def step(self, t, q, v, f_measured=None, **kw):
            return self.scale * super().step(t, q, v, f_measured, **kw)

    spec = {
        "base": "paper", "mode": "zip",
        "set": {"duration": 0.6, "window": [0.3, 0.6]},
        "axes": {"controller.type": ["ttcaf", "mine"], "environment.model": ["spring", "lin"]},
    }
    out = {}
    for ex in sys.argv[1:]:
        table = run_sweep(spec, ex, workers=1)
        out[ex] = [(r["controller.type"], r["error"], r.get("force_error_peak_pct"))
                   for r in table]
    print(json.dumps(out))
    """
)


@pytest.mark.slow
def test_session_classes_run_in_process_pool_and_dask():
    """The workers compute what this process computes (the "serial" executor runs the
    same tasks here), and "mine" on "lin" equals "ttcaf" on "spring": the variant of
    another controller keeps the base's estimator settings when it uses the same
    estimator (the paper's adaptation gain; dropping it gave 45.9 % against 58.6 %)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    proc = subprocess.run(
        [sys.executable, "-c", SESSION, "serial", "process", "dask"],
        capture_output=True,
        text=True,
        env=env,
        timeout=240,
        cwd=str(ROOT),
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    for ex in ("serial", "process", "dask"):
        (c0, err0, peak0), (c1, err1, peak1) = out[ex]
        assert (c0, c1) == ("ttcaf", "mine")
        assert err0 is None and err1 is None, (ex, err0, err1)
        # Same law, other code path: equal up to the round-off the rho r term
        # amplifies (2.4e-7 relative after 0.6 s; the dropped gain was 22 % off).
        assert np.isfinite(peak0) and abs(peak1 - peak0) <= 1e-5 * peak0
        # A worker process is this process: same tasks, same numbers.
        assert [p for *_, p in out[ex]] == pytest.approx(
            [p for *_, p in out["serial"]], rel=1e-12
        ), ex
