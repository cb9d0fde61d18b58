"""The public surface (issue 14): top level, picklable errors, a safe Controller.step."""

from __future__ import annotations

import inspect
import pickle

import numpy as np
import pytest

import ttcaf_pin
from ttcaf_pin import exceptions, make_controller, paper_scenario
from ttcaf_pin.exceptions import InvalidSample, NotReady
from ttcaf_pin.scenario import ScenarioUnreachablePath, ScenarioURDFError


def test_top_level_exposes_the_curated_names():
    for name in ttcaf_pin.__all__:
        assert hasattr(ttcaf_pin, name), name
    for name in ("load_robot", "Robot", "Scenario", "paper_scenario", "simulate", "Result",
                 "SimulationConfig", "make_controller", "Gains", "Plane", "Spring",
                 "MomentumObserver", "register_controller", "register_contact_model",
                 "register_estimator", "TTCAFError", "InvalidSample"):  # fmt: skip
        assert name in ttcaf_pin.__all__, name
    assert ttcaf_pin.Plane is ttcaf_pin.contact.Plane


# One instance of every error class, built as the library builds them.
ERRORS = [
    exceptions.TTCAFError("boom"),
    exceptions.UnknownName("controller", "ttcaff", ["ttcaf", "spr"]),
    exceptions.RobotNotFound("ur55", ["ur5", "panda"]),
    exceptions.FrameNotFound("tool9", ["tool0", "base"], robot="ur5"),
    exceptions.URDFError("arm.urdf: no robot tag"),
    exceptions.ConfigurationError("negative stiffness"),
    exceptions.ScenarioError("must be > 0", key="environment.stiffness", file="a.toml"),
    exceptions.UnreachablePath("out of reach at t = 1 s"),
    exceptions.UnstableStep("plant step too large"),
    exceptions.SimulationDiverged(1.25, "the state became non-finite"),
    exceptions.InvalidSample("non-finite q"),
    exceptions.ReferenceEnded("t = 3 s is outside the joint reference"),
    exceptions.NotReady("step before reset"),
    exceptions.ResourceLimit("the run needs 830 TiB"),
    exceptions.GainRefused("estimator.gain", "spectral radius 1.2"),
    ScenarioUnreachablePath("out of reach", key="task", file="b.toml"),
    ScenarioURDFError("bad mesh", key="robot.urdf", file="c.toml"),
]


def test_every_error_class_is_covered():
    covered = {type(e) for e in ERRORS}
    for _, cls in inspect.getmembers(exceptions, inspect.isclass):
        if issubclass(cls, exceptions.TTCAFError):
            assert cls in covered, cls


@pytest.mark.parametrize("exc", ERRORS, ids=lambda e: type(e).__name__)
def test_errors_survive_pickling(exc):
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is type(exc)
    assert str(back) == str(exc)
    assert vars(back) == vars(exc)  # kind, name, valid, key, file, time, reason, ...
    assert back.args == exc.args


# ---------------------------------------------------------------- step safety
@pytest.fixture(scope="module")
def parts():
    b = paper_scenario(duration=0.05).build()
    return b


def _fresh(parts, estimator="fuzzy"):
    c = parts["controller"]
    return make_controller(
        "ttcaf", parts["robot"], parts["task"], parts["trajectory"], gains=c.gains,
        estimator=estimator,
    )  # fmt: skip


def _samples(parts, n=6):
    """A short, deterministic sequence of states near the reference."""
    traj = parts["trajectory"]
    rng = np.random.default_rng(3)
    return [
        (k * traj.dt, traj.q[k] + 1e-3 * rng.standard_normal(2), traj.v[k] + rng.standard_normal(2))
        for k in range(n)
    ]


def test_nan_sample_raises_once_and_leaves_the_controller_usable(parts):
    q0 = parts["q0"]
    ref, hit = _fresh(parts), _fresh(parts)
    for c in (ref, hit):
        c.reset(0.0, q0, np.zeros(2))
    samples = _samples(parts)
    taus_ref = [ref.step(t, q, v).copy() for t, q, v in samples]
    taus_hit = []
    for k, (t, q, v) in enumerate(samples):
        if k == 3:
            with pytest.raises(InvalidSample, match="non-finite q"):
                hit.step(t, np.array([np.nan, q[1]]), v)
            with pytest.raises(InvalidSample, match="non-finite v"):
                hit.step(t, q, np.array([v[0], np.inf]))
        taus_hit.append(hit.step(t, q, v).copy())
    assert np.all(np.isfinite(taus_hit))
    # Bit for bit the run without the bad samples: nothing was advanced by them.
    np.testing.assert_array_equal(np.array(taus_hit), np.array(taus_ref))


def test_step_input_errors_are_clear(parts):
    c = _fresh(parts)
    q0 = parts["q0"]
    with pytest.raises(NotReady, match="before reset"):
        c.step(0.0, q0, np.zeros(2))
    c.reset(0.0, q0, np.zeros(2))
    with pytest.raises(InvalidSample, match="size 2"):
        c.step(0.0, np.zeros(3), np.zeros(2))
    with pytest.raises(InvalidSample, match="sequence of numbers"):
        c.step(0.0, ["a", "b"], np.zeros(2))
    with pytest.raises(InvalidSample, match="control period"):
        c.step(0.0, q0, np.zeros(2), dt=2e-3)
    tau_list = c.step(0.0, list(q0), [0.0, 0.0], dt=1e-3)  # a list works; dt matches
    d = _fresh(parts)
    d.reset(0.0, q0, np.zeros(2))
    np.testing.assert_array_equal(tau_list, d.step(0.0, q0, np.zeros(2)))


def test_tau_measured_feeds_the_momentum_observer(parts):
    q0 = parts["q0"]
    a, b, c = (_fresh(parts, "momentum") for _ in range(3))
    for x in (a, b, c):
        x.reset(0.0, q0, np.zeros(2))
    s = _samples(parts, 3)
    for x in (a, b, c):
        x.step(*s[0])
    tau_cmd = a.tau_prev.copy()
    a.step(*s[1])
    b.step(*s[1], tau_measured=tau_cmd)  # the commanded torque, measured: the same
    c.step(*s[1], tau_measured=tau_cmd + np.array([0.5, 0.0]))
    np.testing.assert_allclose(b.f_hat, a.f_hat, rtol=0, atol=1e-12)
    assert np.max(np.abs(c.f_hat - a.f_hat)) > 1e-3
    with pytest.raises(InvalidSample, match="tau_measured"):
        c.step(*s[2], tau_measured=[np.nan, 0.0])
