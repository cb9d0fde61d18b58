"""Issue 13: MuJoCo as a second, independent plant engine.

Oracles: the 2-link arm's closed form (M, gravity, tip position) against the
MJCF MuJoCo compiles; MuJoCo's soft contact against the calibrated law at
quasi-static states (stiffness and damping); the ``law`` contact against the
library's own plant step by step; and, on the full paper preset and the UR5
table, the metrics of both engines (``rho r`` amplifies round-off, so long
runs are compared by their metrics only).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

mujoco = pytest.importorskip("mujoco")

from ttcaf_pin.cli import main  # noqa: E402
from ttcaf_pin.contact import HuntCrossley, KelvinVoigt, Plane, Spring  # noqa: E402
from ttcaf_pin.exceptions import ConfigurationError, ScenarioError  # noqa: E402
from ttcaf_pin.mujoco_plant import (  # noqa: E402
    CALIBRATED_IMPEDANCE,
    MujocoPlant,
    calibrate_contact,
    require_mujoco,
)
from ttcaf_pin.robot import Robot, load_robot  # noqa: E402
from ttcaf_pin.scenario import Scenario, paper_scenario  # noqa: E402
from ttcaf_pin.sweep import SweepSpec  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from two_link import G, M_cf, p_cf  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
WALL = Plane([1.2, 0.0, 0.0], [-1.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def arm():
    return load_robot("planar-2link")


def _gravity_cf(q):
    q1, q2 = q
    return np.array([2 * G * math.cos(q1) + G * math.cos(q1 + q2), G * math.cos(q1 + q2)])


def test_mjcf_matches_the_closed_form(arm):
    """MuJoCo's M, gravity torque and tip position are the paper arm's closed form."""
    plant = MujocoPlant(arm, WALL, Spring(86.9))
    m, d = plant.m, plant.d
    Mm = np.zeros((2, 2))
    for q in ([0.3, 1.1], [-0.7, 2.0], [1.4, -0.5]):
        d.qpos[:] = q
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        for i, e in enumerate(np.eye(2)):
            col = np.zeros(2)
            mujoco.mj_mulM(m, d, col, e)
            Mm[:, i] = col
        # point masses get MuJoCo's lower inertia bound (1e-10 kg m^2)
        np.testing.assert_allclose(Mm, M_cf(q), rtol=0, atol=1e-9)
        np.testing.assert_allclose(d.qfrc_bias, _gravity_cf(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(d.site_xpos[plant.site_id], p_cf(q), rtol=0, atol=1e-14)


def test_load_check_refuses_a_mismatch(arm):
    plant = MujocoPlant(arm, WALL, Spring(86.9))
    plant.m.body_mass[2] *= 1.01  # a MuJoCo model that is not the Pinocchio one
    with pytest.raises(ConfigurationError, match="joint-space inertia M"):
        plant.verify()


def _continuous_arm() -> Robot:
    """A 3-dof arm: continuous joint about z, revolute about y, prismatic along x."""
    model = pin.Model()
    rng = np.random.default_rng(3)

    def inertia():  # a rotated, offset box: a physical inertia
        box = pin.Inertia.FromBox(1.0 + rng.random(), *(0.05 + 0.2 * rng.random(3)))
        pose = pin.SE3(pin.utils.rpyToMatrix(*rng.normal(size=3)), rng.normal(size=3) * 0.1)
        return pose.act(box)

    j1 = model.addJoint(0, pin.JointModelRUBZ(), pin.SE3(np.eye(3), np.array([0, 0, 0.3])), "c1")
    model.appendBodyToJoint(j1, inertia(), pin.SE3.Identity())
    R = pin.utils.rpyToMatrix(0.2, -0.3, 0.5)
    j2 = model.addJoint(j1, pin.JointModelRY(), pin.SE3(R, np.array([0.1, 0.0, 0.4])), "r2")
    model.appendBodyToJoint(j2, inertia(), pin.SE3.Identity())
    j3 = model.addJoint(j2, pin.JointModelPX(), pin.SE3(np.eye(3), np.array([0.5, 0, 0])), "p3")
    model.appendBodyToJoint(j3, inertia(), pin.SE3.Identity())
    model.addFrame(
        pin.Frame("tool", j3, pin.SE3(R.T, np.array([0.2, 0.05, -0.1])), pin.FrameType.OP_FRAME)
    )
    model.armature[:] = [0.01, 0.02, 0.0]
    return Robot(model, None, None, "tool", "three-dof")


def test_continuous_revolute_prismatic_mapping():
    """Joint order, signs and a continuous joint: MuJoCo agrees with Pinocchio in
    M, gravity and tool pose (load check), and in the state round trip."""
    robot = _continuous_arm()
    plane = Plane([0.0, 0.0, -5.0], [0.0, 0.0, 1.0])  # far away: free motion
    plant = MujocoPlant(robot, plane, Spring(100.0))
    assert plant.info()["load_check_configurations"] == 2
    q = robot.q_from_angles([2.5, -0.4, 0.1])
    v = np.array([0.3, -0.2, 0.1])
    f, delta, _, J = plant.contact_force(q, v)
    assert delta < 0 and not f.any()
    np.testing.assert_allclose(plant.point, robot.frame_position(q), atol=1e-12)
    np.testing.assert_allclose(J, robot.frame_jacobian(q), atol=1e-12)
    # one short step of free motion: both engines give the same acceleration
    h = 1e-4
    q1, v1 = plant.step(q, v, np.array([0.5, -0.3, 2.0]), h, "rk4")
    a_pin = pin.aba(robot.model, robot.model.createData(), q, v, np.array([0.5, -0.3, 2.0]))
    np.testing.assert_allclose((v1 - v) / h, a_pin, rtol=1e-3, atol=1e-3)
    np.testing.assert_allclose(robot.angles_from_q(q1)[0], 2.5 + 0.3 * h, atol=1e-6)


@pytest.mark.parametrize(
    "contact", [Spring(86.9), KelvinVoigt(86.9, 3.0), HuntCrossley(2e4, 0.3)], ids=str
)
def test_calibrated_contact_reproduces_the_law(arm, contact):
    """Quasi-static states (tau balances gravity and the law's force): MuJoCo's
    measured force equals the law's, damping included, within its added inertia."""
    f_op = 0.5 if not isinstance(contact, HuntCrossley) else 5.0
    plant = MujocoPlant(arm, WALL, contact, f_op=f_op)
    cal = plant.info()["calibration"]
    assert cal["added_mass"] == pytest.approx(
        CALIBRATED_IMPEDANCE / ((1 - CALIBRATED_IMPEDANCE) * cal["A"])
    )
    delta_op = contact.penetration_for(f_op)
    data = arm.model.createData()
    for scale, ddot in ((1.0, 0.0), (1.0, 0.01), (0.8, -0.005), (1.2, 0.02)):
        q = _pose_with_penetration(arm, scale * delta_op)
        J = arm.frame_jacobian(q)
        v = np.linalg.pinv(J) @ (-WALL.normal * ddot)  # penetration rate ddot
        f_law, delta, dd = contact.force(WALL, arm.frame_position(q), J @ v)
        tau = pin.rnea(arm.model, data, q, v, np.zeros(2)) + J.T @ f_law
        plant.contact_force(q, v)  # state in MuJoCo
        plant.d.qfrc_applied[:] = tau
        f, delta_mj, dd_mj, _ = plant.contact_force(q, v)
        assert delta_mj == pytest.approx(delta, abs=1e-12)
        assert dd_mj == pytest.approx(dd, abs=1e-12)
        # f is the force on the environment: along -n, pressing
        assert -f @ WALL.normal > 0
        np.testing.assert_allclose(f, f_law, rtol=2e-3, atol=1e-6 * np.abs(f_law).max())
    if isinstance(contact, HuntCrossley):  # the tangent is exact at the operating point
        assert cal["stiffness"] * (delta_op - cal["shift"]) == pytest.approx(f_op, rel=1e-12)
        assert cal["stiffness"] == pytest.approx(contact.stiffness(delta_op), rel=1e-12)


def _pose_with_penetration(arm, delta):
    """A 2-link configuration with the tip ``delta`` m behind the wall at z = 0.5 m."""
    x, z = 1.2 + delta, 0.5
    c2 = (x * x + z * z - 2.0) / 2.0
    q2 = math.acos(c2)
    q1 = math.atan2(z, x) - math.atan2(math.sin(q2), 1.0 + c2)
    return np.array([q1, q2])


def test_calibration_formula():
    """solref = (-K (1 - d) A, -B (1 - d) A): MuJoCo's own impedance formulas."""
    cal = calibrate_contact(KelvinVoigt(100.0, 2.0), 1.0, 0.5, 1e-3)
    assert cal["solref"] == pytest.approx([-100.0 * 0.999 * 0.5, -2.0 * 0.999 * 0.5])
    assert cal["shift"] == 0.0 and cal["solimp"][:2] == [1e-3, 1e-3]
    hc = calibrate_contact(HuntCrossley(2e4, 0.3, 1.5), 5.0, 0.2, 1e-3)
    d = (5.0 / 2e4) ** (1 / 1.5)
    assert hc["shift"] == pytest.approx(d / 3.0, rel=1e-12)  # delta* (1 - 1/n)
    assert hc["damping"] == pytest.approx(1.5 * 0.3 * 5.0, rel=1e-12)


def test_law_contact_follows_the_own_plant_step_by_step():
    """MuJoCo with the law applied as a force integrates the same ODE as the
    library's plant: the first 0.5 s agree to round-off (later, rho r amplifies it)."""
    a = paper_scenario(duration=0.5).run()
    b = paper_scenario(
        duration=0.5, **{"simulation.engine": "mujoco", "simulation.mujoco_contact": "law"}
    ).run()
    assert b.metrics["engine"] == "mujoco" and a.metrics["engine"] == "pinocchio"
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.f, a.f, rtol=0, atol=1e-9)
    assert np.abs(a.f_n).max() > 0.1  # in contact


def test_calibrated_friction_is_coulomb_without_lifting_the_normal_force():
    """condim 3, elliptic cone, impratio 1000: while sliding, |f_t| = mu f_n and the
    normal force stays within 5 % of the law (the cone lifts it: 2.6 % here)."""
    sc = paper_scenario(
        "sensor", duration=1.5, **{"environment.friction": 0.3, "simulation.engine": "mujoco"}
    )
    r = sc.run()
    n = WALL.normal
    f_t = np.linalg.norm(r.f - np.outer(r.f @ n, n), axis=1)
    sel = r.t > 0.75
    law = 86.9 * r.delta[sel]
    assert r.f_n[sel].mean() == pytest.approx(law.mean(), rel=0.05)
    assert r.f_n[sel].mean() >= law.mean()
    np.testing.assert_allclose(f_t[sel], 0.3 * r.f_n[sel], rtol=0.01)


def test_native_default_contact_runs_and_measures_force():
    r = paper_scenario(
        duration=0.3, **{"simulation.engine": "mujoco", "simulation.mujoco_contact": "native"}
    ).run()
    assert r.metrics["engine_params"]["mujoco_contact"] == "native"
    assert r.f_n.max() > 0.1 and r.f_n.min() >= -1e-12  # pressing, never pulling


def test_missing_mujoco_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(ConfigurationError, match=r"ttcaf-pin\[mujoco\]"):
        require_mujoco()


@pytest.mark.parametrize(
    "over, key",
    [
        ({"simulation.engine": "bullet"}, "simulation.engine"),
        ({"simulation.engine": "mujoco", "simulation.mujoco_contact": "x"}, "mujoco_contact"),
        ({"simulation.engine": "mujoco", "simulation.mujoco_solref": [0.02]}, "mujoco_solref"),
        (
            {
                "simulation.engine": "mujoco",
                "simulation.mujoco_contact": "native",
                "simulation.mujoco_solimp": [0.9, 0.95],
            },
            "mujoco_solimp",
        ),  # fmt: skip
        (
            {
                "simulation.engine": "mujoco",
                "simulation.mujoco_contact": "native",
                "simulation.mujoco_condim": 2,
            },
            "mujoco_condim",
        ),  # fmt: skip
    ],
)
def test_bad_engine_keys(over, key):
    with pytest.raises(ScenarioError, match=key):
        paper_scenario(**over)


def test_sweep_over_the_engine():
    spec = SweepSpec.from_dict(
        {"base": "paper", "axes": {"simulation.engine": ["pinocchio", "mujoco"]}}
    )
    engines = [v.scenario["simulation"]["engine"] for v in spec.variants()]
    assert engines == ["pinocchio", "mujoco"]


def test_cli_engine_flag(tmp_path, capsys, monkeypatch):
    from ttcaf_pin.simulation import Result

    monkeypatch.setattr(Result, "plot", lambda self: {})  # figures are not the point here
    sc = paper_scenario(duration=0.2)
    path = tmp_path / "short.toml"
    path.write_text(sc.to_toml())
    out = tmp_path / "run"
    assert main(["run", str(path), "--engine", "mujoco", "--out", str(out), "--quiet",
                 "--no-animation"]) == 0  # fmt: skip
    import json

    m = json.loads((out / "metrics.json").read_text())
    assert m["engine"] == "mujoco" and m["engine_params"]["mujoco_contact"] == "calibrated"
    assert main(["run", str(path), "--engine", "bullet", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err  # the option's error, not the file's key (issue 26)
    assert "--engine 'bullet'" in err and "simulation.engine" not in err


# --------------------------------------------------------------- the targets
_PAPER_ROWS = {
    "ttcaf+fuzzy": {"controller.type": "ttcaf"},
    "ttcaf+momentum": {"controller.type": "ttcaf", "estimator": {"type": "momentum"}},
    "ttca+momentum": {"controller.type": "ttca", "estimator": {"type": "momentum"}},
}


def _both_engines(sc: Scenario, label: str):
    out = {}
    for eng in ("pinocchio", "mujoco"):
        out[eng] = sc.replace(**{"simulation.engine": eng}).run().metrics
    a, b = out["pinocchio"]["force_error_peak_pct"], out["mujoco"]["force_error_peak_pct"]
    print(f"\n[{label}] peak force error: pinocchio {a:.4g} %, mujoco {b:.4g} %")
    return a, b


@pytest.mark.slow
@pytest.mark.parametrize("row", list(_PAPER_ROWS))
def test_paper_preset_in_both_engines(row):
    """Done-when of issue 13: peak force errors within 0.3 points (calibrated contact)."""
    sc = paper_scenario().replace(**_PAPER_ROWS[row])
    a, b = _both_engines(sc, f"paper {row}")
    assert abs(a - b) <= 0.3  # measured: 1.16/1.06, 0.87/0.89, TTCA see README
    assert b < 5.0  # and MuJoCo's run tracks


@pytest.mark.slow
@pytest.mark.parametrize("row", list(_PAPER_ROWS))
def test_ur5_table_in_both_engines(row):
    """The UR5 table (Hunt-Crossley pad, calibrated by its tangent): within 1 point.

    With TTCA the pre-run check lowers the default compliance adaptation gain
    (``controller.gamma`` 0.1 -> 0.0125: at 0.1 the adaptation and the force loop
    oscillate at about 14 Hz where the desired force changes fastest, a limit cycle
    that only the projection of ``c_hat`` bounds)."""
    sc = Scenario.from_toml(ROOT / "examples" / "ur5_table.toml").replace(**_PAPER_ROWS[row])
    a, b = _both_engines(sc, f"ur5 {row}")
    assert abs(a - b) <= 1.0  # measured: 0.33/0.33, 0.10/0.10, 0.30/0.30 %


def test_own_plant_refuses_an_unknown_integrator(arm):
    """Review finding: an integrator name other than the two ran Euler silently."""
    from ttcaf_pin.simulation import Plant

    plant = Plant(arm, WALL, Spring(86.9))
    with pytest.raises(ConfigurationError, match="RK4"):
        plant.step(arm.posture, np.zeros(2), np.zeros(2), 1e-3, "RK4")


def test_cli_compare_engine(tmp_path, monkeypatch):
    import json

    import ttcaf_pin.plotting as plotting

    monkeypatch.setattr(plotting, "compare_figure", lambda results: None)
    monkeypatch.setattr(plotting, "save_figures", lambda figs, out, formats=("png",): [])
    path = tmp_path / "short.toml"
    path.write_text(paper_scenario(duration=0.1).to_toml())
    out = tmp_path / "cmp"
    argv = ["compare", str(path), "--engine", "mujoco", "--out", str(out), "--quiet"]
    assert main([*argv, "--no-animation"]) == 0
    rows = json.loads((out / "compare.json").read_text())
    from ttcaf_pin.compare import COMPARE_ROWS

    assert len(rows) == len(COMPARE_ROWS) and {m["engine"] for m in rows.values()} == {"mujoco"}
