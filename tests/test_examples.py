"""The example scripts run, print their metrics and write ``metrics.json``;
at full length the Panda and UR5 examples keep TTCAF's peak force error
within 5 % (the environment is known)."""

from __future__ import annotations

import importlib
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"

SCRIPTS = ["panda_wall.py", "ur5_table.py", "custom_urdf.py", "tilted_plane.py"]
LOOP_SCRIPTS = ["robot_loop.py"]


def run_example(name: str, *args, cwd) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "TTCAF_DEBUG"}
    env["MPLBACKEND"] = "Agg"
    return subprocess.run(
        [sys.executable, str(EXAMPLES / name), *map(str, args)],
        cwd=cwd,  # not the checkout: the scripts find the package themselves
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.mark.parametrize("name", SCRIPTS)
def test_example_smoke(tmp_path, name):
    out = tmp_path / "out"
    r = run_example(name, "--duration", "2", "--out", out, "--no-animation", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    assert "peak force error" in r.stdout and "RMS" in r.stdout
    m = json.loads((out / "metrics.json").read_text())
    assert m["duration"] == 2.0
    assert m["controller"] == "ttcaf"
    for k in ("force_error_peak_pct", "force_error_rms_pct", "force_estimate_rms_error"):
        assert isinstance(m[k], float) and math.isfinite(m[k]) and m[k] >= 0.0, (k, m[k])
    assert (out / "log.npz").is_file()
    assert not (out / "animation.html").exists()


def test_custom_contact_example_runs(tmp_path):
    r = run_example("custom_contact.py", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "foam" in r.stdout


def test_example_bad_option_is_not_a_traceback(tmp_path):
    r = run_example("panda_wall.py", "--duration", "-1", "--out", tmp_path / "o", cwd=tmp_path)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "duration" in lines[0]


def test_ur5_table_file_is_a_valid_scenario():
    from ttcaf_pin.scenario import Scenario

    try:
        import tomllib
    except ModuleNotFoundError:  # pragma: no cover
        import tomli as tomllib

    sc = Scenario.from_toml(EXAMPLES / "ur5_table.toml")
    assert sc.robot["model"] == "ur5" and sc.estimator["type"] == "fuzzy"
    assert Scenario.from_dict(tomllib.loads(sc.to_toml())).to_dict() == sc.to_dict()


def _example_module(name: str):
    sys.path.insert(0, str(EXAMPLES))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(EXAMPLES))


@pytest.mark.slow
@pytest.mark.parametrize(
    "module, build",
    [
        ("panda_wall", lambda m: m.wall_scenario()),
        ("ur5_table", lambda m: m.Scenario.from_toml(m.SCENARIO)),
        ("custom_urdf", lambda m: m.urdf_scenario()),
        ("tilted_plane", lambda m: m.Scenario.from_toml(m.SCENARIO)),
    ],
)
def test_examples_meet_the_target(module, build):
    """Full length (10 s, window 5-10 s; tilted plane 4-10 s, with its approach and the
    pre-run check at defaults), as shipped: peak force error <= 5 %."""
    sc = build(_example_module(module))
    m = sc.run().metrics
    assert m["force_error_peak_pct"] <= 5.0, m["force_error_peak_pct"]
    assert m["force_error_rms_pct"] <= 2.0, m["force_error_rms_pct"]
    assert m["position_error_peak"] < 1e-3


@pytest.mark.parametrize("name", LOOP_SCRIPTS)
def test_own_loop_example(tmp_path, name):
    """The sampled controller API driven by a hand-written loop holds the force."""
    r = run_example(name, "--duration", "2", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    peak = float(r.stdout.split("peak force error")[1].split("%")[0])
    assert peak < 5.0, r.stdout
