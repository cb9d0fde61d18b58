"""Errors of an unreachable task name the setting at fault (issue 26): the
orientation (with the advice to keep the start orientation), the surface normal,
the path start (not a robot.q0 the file never set), the command-line option."""

from __future__ import annotations

from pathlib import Path

import pytest

from ttcaf_pin.cli import main

ROOT = Path(__file__).resolve().parents[1]

#: The README's former headline scenario: a wall the Panda cannot face along the
#: whole path with the default orientation = "normal" (joint 5's limit at t = 1.75 s).
PANDA_WALL = """
name = "panda-wall"
duration = 10.0
[robot]
model = "panda"
[surface]
point = [0.55, 0.0, 0.4]
normal = [NORMAL]
[environment]
model = "spring"
stiffness = 2000.0
[task]
start = [0.55, -0.1, 0.4]
end = [0.55, 0.1, 0.4]
period = 10.0
[task.force]
offset = 5.0
amplitude = 2.0
frequency = 0.5
"""

#: A Kinova file written before orientation = "normal" became the default: its q0
#: reaches the table only at the start orientation.
KINOVA_Q0 = """
name = "kinova-table"
duration = 10.0
[robot]
model = "kinova"
q0 = [1.5708, 2.618, 4.7124, 3.1416, 2.618, 0.0]
[surface]
point = [0.738, -0.01, 0.475]
normal = [0.0, 0.0, 1.0]
[environment]
model = "spring"
stiffness = 5000.0
[task]
start = [0.738, -0.01, 0.475]
end = [0.6, -0.01, 0.475]
period = 10.0
[task.force]
offset = 6.0
amplitude = 2.0
frequency = 0.5
"""


def _one_error(capsys, *argv) -> str:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert code == 2, (code, out, err)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err, err
    return lines[0]


@pytest.mark.slow
@pytest.mark.parametrize(
    "text", [PANDA_WALL.replace("NORMAL", "-1.0, 0.0, 0.0"), KINOVA_Q0], ids=["panda", "kinova"]
)
def test_an_unreachable_orientation_is_named_and_keep_suggested(tmp_path, capsys, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    line = _one_error(capsys, "check", p)
    assert "key 'task.orientation'" in line
    assert 'set task.orientation = "keep"' in line and "the default" in line
    # and "keep" does run it (the advice is true)
    (tmp_path / "k.toml").write_text(text.replace("[task]\n", '[task]\norientation = "keep"\n'))
    assert main(["check", str(tmp_path / "k.toml")]) == 0
    capsys.readouterr()


def test_a_normal_pointing_away_names_surface_normal(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(PANDA_WALL.replace("NORMAL", "1.0, 0.0, 0.0"))
    line = _one_error(capsys, "check", p)
    assert "key 'surface.normal'" in line and "points away from the arm" in line
    assert "task.orientation" not in line


def test_an_unreachable_start_does_not_blame_an_unset_q0(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(PANDA_WALL.replace("NORMAL", "-1.0, 0.0, 0.0").replace("0.55", "3.5"))
    line = _one_error(capsys, "check", p)
    assert "robot.q0" not in line and "key 'task.start'" in line


def test_a_bad_engine_option_names_the_option(tmp_path, capsys):
    p = tmp_path / "good.toml"
    p.write_text(PANDA_WALL.replace("NORMAL", "-1.0, 0.0, 0.0"))
    line = _one_error(capsys, "run", p, "--engine", "mujco", "--out", tmp_path / "o")
    assert "--engine 'mujco'" in line and "pinocchio, mujoco" in line
    assert "good.toml" not in line and "simulation.engine" not in line
    assert not (tmp_path / "o" / "metrics.json").exists()
