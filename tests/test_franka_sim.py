"""End to end on franka-sim: ``ttcaf-pin run`` drives an FR3 over Franka's protocol.

franka-sim (a server speaking Franka's network protocol on MuJoCo) runs in its
own venv as a separate process, as a robot would: ``$TTCAF_FRANKA_SIM_PYTHON``
names that venv's python (``.ci/run`` makes it). Without it the tests skip,
except in CI (``CI=true``), where they fail. The scene is built offline
(``tools/franka_sim_scene.py``: the URDF the server serves, a tool sphere, a
table or a wall), and ``tools/franka_sim_server.py`` records the simulator's
true contact force with ``time.monotonic()`` stamps, which the tests align
with the run's ``t_monotonic``. The estimate is sensorless (q, dq and the
commanded torque; the sim's external-force fields are zero anyway) and the
controller's belief of the contact stiffness is not the scene's.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
SIM_PYTHON = os.environ.get("TTCAF_FRANKA_SIM_PYTHON")
IN_CI = os.environ.get("CI", "").lower() == "true"

pytestmark = pytest.mark.slow


def _require():
    missing = []
    if not SIM_PYTHON or not Path(SIM_PYTHON).exists():
        missing.append("TTCAF_FRANKA_SIM_PYTHON (a venv with franka-sim==1.1.7)")
    try:
        import pylibfranka  # noqa: F401
    except ImportError:
        missing.append('pylibfranka (pip install "ttcaf-pin[franka]")')
    if missing:
        msg = "franka-sim end-to-end test needs " + " and ".join(missing)
        if IN_CI:
            pytest.fail(msg)
        pytest.skip(msg)


def _load_tool(name: str):
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def fr3_urdf():
    _require()
    out = subprocess.run(
        [SIM_PYTHON, "-c", "import franka_sim, os; print(os.path.join(os.path.dirname("
         "franka_sim.__file__), 'models', 'fr3.urdf'))"],
        capture_output=True, text=True, check=True, timeout=60,
    )  # fmt: skip
    return out.stdout.strip()


#: The shipped example: the table case runs it as it ships (its length, gains, limits),
#: the other cases start from it; the scene's tool and table are the example's.
EXAMPLE = ROOT / "examples" / "fr3_table.toml"
_EX = tomllib.loads(EXAMPLE.read_text(encoding="utf-8"))
FRAME, TOOL = _EX["robot"]["frame"], _EX["robot"]["tool_offset"]
#: The surfaces' own contact laws (Kelvin-Voigt: N/m, N s/m; MuJoCo calibrated to them,
#: tools/franka_sim_scene.py): a rubber pad on the table, stiffer than the controller's
#: belief (a 5 kN/m spring), and a softer padded wall. The controller is told neither.
CONTACTS = {"table": (10000.0, 100.0), "wall": (3000.0, 50.0)}


#: SCHED_FIFO priority of the simulated robot (above the control loop's, as a robot's
#: controller runs on a machine of its own; a host that refuses runs it as it is).
SIM_PRIORITY = 50


def _robot_priority():
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(SIM_PRIORITY))
    except (AttributeError, OSError):
        pass


class Server:
    """franka-sim with a scene, in its own process group (stopped by group, SIGTERM)."""

    def __init__(self, tmp: Path, urdf: str, point, normal, contact):
        k, b = CONTACTS[contact]
        scene = _load_tool("franka_sim_scene").scene_xml(
            urdf, FRAME, point, normal, tool_offset=TOOL, stiffness=k, contact_damping=b
        )
        self.scene = tmp / "scene.xml"
        self.scene.write_text(scene)
        self.force_log = tmp / "force.bin"
        self.log = tmp / "server.log"
        self.proc = subprocess.Popen(
            [SIM_PYTHON, str(ROOT / "tools" / "franka_sim_server.py"), "--scene",
             str(self.scene), "--force-log", str(self.force_log), "--",
             "--enforce-motion-limits", "--no-gripper"],
            stdout=open(self.log, "w"), stderr=subprocess.STDOUT, start_new_session=True,
            preexec_fn=_robot_priority,
        )  # fmt: skip
        deadline = time.monotonic() + 60
        while "Server ready for new client" not in self.log.read_text():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"franka-sim did not start:\n{self.log.read_text()[-3000:]}")
            time.sleep(0.1)

    def kill(self, sig=signal.SIGTERM):
        try:
            os.killpg(self.proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(10)

    def forces(self) -> np.ndarray:
        """Rows (t_monotonic, t_sim, f_n, f_x, f_y, f_z) recorded so far."""
        return np.fromfile(self.force_log, dtype="<f8").reshape(-1, 6)


@pytest.fixture
def table(tmp_path, fr3_urdf):
    surface = _EX["surface"]  # the example's table
    srv = Server(tmp_path, fr3_urdf, surface["point"], surface["normal"], "table")
    yield srv
    srv.kill()


@pytest.fixture
def wall(tmp_path, fr3_urdf):
    srv = Server(tmp_path, fr3_urdf, [0.55, 0.0, 0.45], [-1.0, 0.0, 0.0], "wall")
    yield srv
    srv.kill()


def scenario(tmp: Path, urdf: str, **dotted) -> Path:
    """``examples/fr3_table.toml`` for franka-sim on this host, ``dotted`` keys changed.

    Only what is specific to franka-sim changes (the example's comments say the same).
    """
    import copy

    from ttcaf_pin.scenario import Scenario, set_dotted

    d = copy.deepcopy(_EX)
    sim = {
        # the URDF the server simulates (the example names the user's fr3.urdf)
        "robot.urdf": urdf,
        # franka-sim listens on this host (the example: the robot's FCI address)
        "hardware.address": "127.0.0.1",
        # franka-sim's physics stalls ~0.1 s at times on a loaded host (its stream goes on,
        # stale: they count towards the timeout); a robot's do not (the 50 ms default)
        "hardware.timeout": 0.5,
        # the command delay that fits franka-sim (a Franka's, the backend's default: 1)
        "hardware.command_delay": 2,
    }
    for key, val in {**sim, **dotted}.items():
        set_dotted(d, key, val)
    path = tmp / "fr3.toml"
    path.write_text(Scenario.from_dict(d).to_toml(), encoding="utf-8")
    return path


def _shorter(duration: float) -> dict:
    """A shorter run of the same task (the stop cases end it early anyway)."""
    return {"duration": duration, "task.period": duration}


def run_cli(toml: Path, out: Path, *, popen=False, animation=False):
    cmd = [sys.executable, "-m", "ttcaf_pin.cli", "run", str(toml), "--out", str(out),
           "--quiet"] + ([] if animation else ["--no-animation"])  # fmt: skip
    env = {**os.environ, "MPLBACKEND": "Agg"}
    if popen:
        cmd.remove("--quiet")
        return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=env)  # fmt: skip
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)


def wait_for_task(proc, extra: float):
    """Read the run's stdout until the task starts, then wait ``extra`` seconds."""
    for line in proc.stdout:
        if "running the task" in line:
            break
    time.sleep(extra)


def check_stopped(rc, stderr, out: Path, reason: str):
    assert rc == 4, stderr
    assert reason in stderr, stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["hardware"]["stopped"] and reason in m["hardware"]["reason"]
    log = np.load(out / "log.npz")
    n = len(log["t"])
    assert n > 10 and len(log["t_monotonic"]) == n and np.all(np.diff(log["t_monotonic"]) >= 0)
    assert np.all(np.isfinite(log["q"])) and log["q"].shape == (n, 7)
    return m, log


#: Pushes the scene's tool into its surface with a constant 8 N (gravity off, joint
#: damping to settle) in the simulator's own MuJoCo; prints the normal force and the
#: penetration at rest.
_PRESS = """
import sys, numpy as np, mujoco
m = mujoco.MjModel.from_xml_path(sys.argv[1]); d = mujoco.MjData(m)
q, p0, n = (np.array([float(x) for x in a.split(",")]) for a in sys.argv[2:5])
m.opt.gravity[:] = 0; m.dof_damping[:] = 5.0; d.qpos[:] = q
sid = m.site("contact").id; jp = np.zeros((3, m.nv)); f6 = np.zeros(6)
for _ in range(3000):
    mujoco.mj_forward(m, d); mujoco.mj_jacSite(m, d, jp, None, sid)
    d.qfrc_applied[:] = jp.T @ (-8.0 * n); mujoco.mj_step(m, d)
mujoco.mj_forward(m, d)
fn = 0.0
for i in range(d.ncon):
    mujoco.mj_contactForce(m, d, i, f6); fn += f6[0]
print(fn, float((p0 - d.site_xpos[sid]) @ n))
"""


@pytest.mark.parametrize("case", ["table", "wall"])
def test_scene_contact_has_the_stated_stiffness_in_the_simulators_mujoco(case, tmp_path,
                                                                         fr3_urdf):  # fmt: skip
    """Oracle of the calibration: 8 N at rest press the tool 8 / k into the surface."""
    from ttcaf_pin.hardware.tool import with_tool_offset
    from ttcaf_pin.robot import load_robot

    robot = with_tool_offset(load_robot(fr3_urdf, FRAME, locked_joints=[]), TOOL)
    q = robot.posture
    p0 = robot.frame_pose(q).translation
    n = np.array([0.0, 0.0, 1.0]) if case == "table" else np.array([-1.0, 0.0, 0.0])
    k, b = CONTACTS[case]
    xml = _load_tool("franka_sim_scene").scene_xml(fr3_urdf, FRAME, p0, n, tool_offset=TOOL,
                                                   stiffness=k, contact_damping=b)  # fmt: skip
    scene = tmp_path / "scene.xml"
    scene.write_text(xml)
    csv = lambda a: ",".join(repr(float(x)) for x in a)  # noqa: E731
    out = subprocess.run([SIM_PYTHON, "-c", _PRESS, str(scene), csv(robot.angles_from_q(q)),
                          csv(p0), csv(n)], capture_output=True, text=True, timeout=120,
                         check=True)  # fmt: skip
    f_n, delta = map(float, out.stdout.split())
    assert f_n == pytest.approx(8.0, rel=1e-3)
    assert f_n / delta == pytest.approx(k, rel=1e-3)


def test_force_limit_breach_stops_with_exit_4(table, tmp_path, fr3_urdf):
    toml = scenario(tmp_path, fr3_urdf, **_shorter(4.0), **{"hardware.force_limit": 3.0})
    r = run_cli(toml, tmp_path / "out")
    m, log = check_stopped(r.returncode, r.stderr, tmp_path / "out", "force limit")
    assert np.max(np.linalg.norm(log["f_hat"], axis=1)) <= 3.0 + 1e-9  # logged up to the breach


def test_ctrl_c_stops_with_exit_4(table, tmp_path, fr3_urdf):
    toml = scenario(tmp_path, fr3_urdf, **_shorter(6.0))
    p = run_cli(toml, tmp_path / "out", popen=True)
    wait_for_task(p, 0.3)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    check_stopped(p.returncode, err, tmp_path / "out", "interrupted")


def test_killed_server_stops_with_exit_4(table, tmp_path, fr3_urdf):
    toml = scenario(tmp_path, fr3_urdf, **_shorter(6.0))
    p = run_cli(toml, tmp_path / "out", popen=True)
    wait_for_task(p, 0.3)
    table.kill(signal.SIGKILL)
    _, err = p.communicate(timeout=120)
    check_stopped(p.returncode, err, tmp_path / "out", "robot error")


def true_force_error(server: Server, out: Path):
    """Peak |f_true - f_d| over the second half (% of max f_d), true force at t_monotonic."""
    log = np.load(out / "log.npz")
    rows = server.forces()
    f_true = np.interp(log["t_monotonic"], rows[:, 0], rows[:, 2])
    t, f_d = log["t"], log["f_d_n"]
    sel = t >= 0.5 * t[-1]
    err = np.abs(f_true[sel] - f_d[sel])
    return 100.0 * float(err.max()) / float(np.abs(f_d).max()), log


@pytest.mark.parametrize("case", ["table", "wall"])
def test_presses_at_f_d_within_5_percent(case, request, tmp_path, fr3_urdf):
    if case == "table":  # the shipped example at its shipped length
        srv = request.getfixturevalue("table")
        kw = {}
    else:  # the example's task on a wall
        srv = request.getfixturevalue("wall")
        kw = {"surface.point": [0.55, 0.0, 0.45], "surface.normal": [-1.0, 0.0, 0.0],
              "task.start": [0.55, -0.05, 0.45], "task.end": [0.55, 0.05, 0.45]}  # fmt: skip
    toml = scenario(tmp_path, fr3_urdf, **kw)
    # the table's run also writes the animation of the measured motion
    r = run_cli(toml, tmp_path / "out", animation=case == "table")
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    print(case, "loop", m["loop"], "reason", m["hardware"]["reason"])
    assert r.returncode == 0, r.stderr
    assert "reflex" not in (srv.log.read_text() + r.stderr)
    peak, log = true_force_error(srv, tmp_path / "out")
    print(case, f"true force peak error {peak:.3g} % of max f_d")
    assert m["loop"]["rate_hz"] > 0 and m["loop"]["missed"] >= 0
    assert peak <= 5.0
    if case == "table":
        html = (tmp_path / "out" / "animation.html").read_text()
        assert "measured motion; f is the estimate" in html and m["animation_bytes"] > 0
