"""Free-space calibration: the identified model reproduces the perturbed plant."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from ttcaf_pin import load_robot
from ttcaf_pin.calibration import CalibrationConfig, calibrate, excitation
from ttcaf_pin.contact import make_contact_model
from ttcaf_pin.exceptions import ScenarioError
from ttcaf_pin.plant_model import JointFriction, PlantError
from ttcaf_pin.scenario import paper_scenario


@pytest.fixture(scope="module")
def arm():
    return load_robot("planar-2link")


@pytest.fixture(scope="module")
def calibrated(arm):
    perr = PlantError(link_mass_scale={"link1": 1.03, "link2": 0.98}, coulomb=0.1, viscous=0.05)
    q_c = np.array([0.3, 1.2])
    cal = calibrate(
        arm,
        make_contact_model("spring", stiffness=86.9),
        q_c,
        dt=1e-3,
        config=CalibrationConfig(duration=2.0),
        plant_model=perr.model(arm),
        friction=perr.friction(arm.nv),
    )
    return perr, cal


def test_excitation_starts_at_rest_and_is_consistent(arm):
    q_c = np.array([0.3, 1.2])
    t, ang, vel, acc = excitation(arm, q_c, 2.0, 1e-3, 0.3)
    np.testing.assert_allclose(ang[0], q_c, atol=0)
    np.testing.assert_allclose(vel[0], 0.0, atol=1e-15)
    assert np.max(np.abs(ang - q_c)) <= 0.3 + 1e-12
    # v is the derivative of the angles, a of v (central differences)
    np.testing.assert_allclose(np.gradient(ang, t, axis=0)[1:-1], vel[1:-1], atol=1e-4)
    np.testing.assert_allclose(np.gradient(vel, t, axis=0)[1:-1], acc[1:-1], atol=1e-3)


def test_identified_dynamics_match_the_plant(arm, calibrated):
    perr, cal = calibrated
    plant = perr.model(arm)
    dp, di, du = plant.createData(), cal.robot.model.createData(), arm.model.createData()
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = np.array([0.3, 1.2]) + rng.uniform(-0.3, 0.3, 2)
        v, a = rng.uniform(-1, 1, 2), rng.uniform(-3, 3, 2)
        tp = pin.rnea(plant, dp, q, v, a)
        ti = pin.rnea(cal.robot.model, di, q, v, a)
        # the URDF is off by ~0.3 N m here; the identified model by < 1e-5
        assert np.max(np.abs(tp - pin.rnea(arm.model, du, q, v, a))) > 0.05
        np.testing.assert_allclose(ti, tp, atol=1e-5)
    fr = cal.friction
    np.testing.assert_allclose(fr.coulomb, [0.1, 0.1], atol=1e-4)  # 0.1 %
    np.testing.assert_allclose(fr.viscous, [0.05, 0.05], atol=1e-4)
    info = cal.info
    assert info["torque_rms_identified"] < 1e-3 * info["torque_rms_urdf"]
    assert info["rank"] <= info["excited_parameters"] <= info["parameters"]
    json.dumps(info)  # JSON-ready


def test_controller_gives_estimator_the_rigid_body_torque(arm):
    sc = paper_scenario("ttcaf", duration=0.01, **{"estimator.type": "momentum"})
    b = sc.build()
    fr = JointFriction(coulomb=0.2, viscous=0.05, nv=2)
    ctrl = sc._controller(b["robot"], b["task"], b["trajectory"], b["q0"], joint_friction=fr)
    q, v = b["q0"], np.array([0.1, -0.2])
    ctrl.reset(0.0, q, v)
    tau = ctrl.step(0.0, q, v).copy()
    np.testing.assert_allclose(ctrl.tau_prev, tau - fr.torque(v), atol=1e-15)
    ref = sc._controller(b["robot"], b["task"], b["trajectory"], b["q0"])
    ref.reset(0.0, q, v)
    np.testing.assert_allclose(tau - ref.step(0.0, q, v), fr.torque(v), atol=1e-12)


def test_scenario_plant_keys_are_validated():
    with pytest.raises(ScenarioError, match=r"plant\.joint_friction.*did you mean 'viscous'"):
        paper_scenario(**{"plant.joint_friction": {"viscus": 0.05}})
    with pytest.raises(ScenarioError, match=r"plant\.link_mass_scale\.link1.*> 0"):
        paper_scenario(**{"plant.link_mass_scale": {"link1": -1.0}})
    with pytest.raises(ScenarioError, match=r"plant\.payload\.mass.*missing"):
        paper_scenario(**{"plant.payload": {"com": [0, 0, 0]}})
    with pytest.raises(ScenarioError, match=r"calibration.*duration"):
        paper_scenario(**{"calibration.duration": 0.0})
    sc = paper_scenario(duration=0.1, **{"plant.link_mass_scale": {"elbow": 1.1}})
    with pytest.raises(ScenarioError, match=r"'elbow'.*valid: link1, link2"):
        sc.build()


def test_calibrated_run_reports_in_metrics(tmp_path):
    sc = paper_scenario(
        "ttcaf",
        duration=0.2,
        **{
            "estimator.type": "momentum",
            "task.calibrate": True,
            "calibration.duration": 1.0,
            "plant.link_mass_scale": {"link1": 1.03},
            "plant.joint_friction": {"viscous": 0.05},
        },
    )
    assert "calibrate = true" in sc.to_toml()
    res = sc.run()
    m = res.metrics
    assert m["plant"]["link_mass_scale"] == {"link1": 1.03}
    assert m["calibration"]["torque_rms_identified"] < 1e-3 * m["calibration"]["torque_rms_urdf"]
    assert m["controller_params"]["joint_friction"]["viscous"] == pytest.approx(
        [0.05, 0.05], abs=1e-4
    )
    res.save(tmp_path, figures=False, animation=False)
    log = np.load(tmp_path / "calibration.npz")
    assert log["t"][0] == pytest.approx(-1.0) and log["t"][-1] == pytest.approx(0.0)
    assert json.loads((tmp_path / "metrics.json").read_text())["calibration"]["rank"] > 0


def test_calibration_figure(calibrated):
    from ttcaf_pin.plotting import calibration_figure

    _, cal = calibrated
    log = cal.log
    assert log["tau_fit"].shape == log["tau_fit_identified"].shape == (len(log["t_fit"]), 2)
    fig = calibration_figure(log, ["joint1", "joint2"])
    assert len(fig.axes) == 2 and len(fig.axes[1].lines) == 4


def test_model_error_examples_validate():
    from pathlib import Path

    from ttcaf_pin.scenario import Scenario

    files = sorted((Path(__file__).parent.parent / "examples" / "model_error").glob("*.toml"))
    assert len(files) == 4
    for f in files:
        sc = Scenario.from_toml(f)
        assert sc.plant and sc.task["calibrate"] is True


@pytest.mark.parametrize(
    "name, noise", [("planar-2link", 0.0), ("planar-2link", 1e-4), ("ur5", 0.0), ("panda", 1e-4)]
)
def test_compiled_excitation_equals_the_python_loop(name, noise):
    """The compiled excitation (src/excitation.hpp) and its Python twin: the same log,
    sample by sample, on a perturbed plant with joint friction, with and without noise."""
    from ttcaf_pin import native

    if not native.available():
        pytest.skip(str(native.unavailable_reason()))
    robot = load_robot(name)
    tool = robot.model.frames[robot.frame_id].parentJoint
    link = next(f.name for f in robot.model.frames  # the tool joint's own link
                if f.type == pin.FrameType.BODY and f.parentJoint == tool)  # fmt: skip
    perr = PlantError(link_mass_scale={link: 1.05}, coulomb=0.1, viscous=0.05)
    mid = robot.q_from_angles(0.5 * (robot.lower + robot.upper))
    q_c = np.array([0.3, 1.2]) if name == "planar-2link" else mid
    kw = {
        "dt": 1e-3,
        "config": CalibrationConfig(duration=1.0),
        "plant_model": perr.model(robot),
        "friction": perr.friction(robot.nv),
        "q_noise": noise,
        "v_noise": 10 * noise,
        "seed": 3,
    }
    contact = make_contact_model("spring", stiffness=1e3)
    logs = {b: calibrate(robot, contact, q_c, backend=b, **kw) for b in ("python", "auto")}
    assert logs["auto"].info["backend"] == "native"
    assert logs["python"].info["backend"] == "python"
    a, b = logs["python"].log, logs["auto"].log
    for key in ("q", "v", "tau"):
        scale = max(float(np.max(np.abs(a[key]))), 1e-300)
        err = float(np.max(np.abs(a[key] - b[key]))) / scale
        assert err < 1e-9, (key, err)
    np.testing.assert_allclose(
        logs["auto"].info["tool_body_mass_change_kg"],
        logs["python"].info["tool_body_mass_change_kg"],
        rtol=1e-6,
    )
