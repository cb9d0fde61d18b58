"""What ``ttcaf-pin run`` / ``check`` show of a run with an approach (issue 26)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ttcaf_pin.check import CheckReport
from ttcaf_pin.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_run_draws_approach_png(tmp_path, capsys):
    """approach.png was drawn by examples/tilted_plane.py only, not by ``run``."""
    text = (ROOT / "examples" / "tilted_plane.toml").read_text()
    text = text.replace("duration = 10.0", "duration = 2.0").replace(
        "window = [4.0, 10.0]", "window = [1.0, 2.0]"
    )
    p = tmp_path / "tilted.toml"
    p.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out), "--no-animation", "--quiet"]) == 0
    capsys.readouterr()
    png = out / "approach.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    m = json.loads((out / "metrics.json").read_text())
    assert 0.0 < m["first_contact_s"] <= m["tracking_start_s"] < 2.0
    # a run without an approach has no approach.png
    plain = tmp_path / "plain.toml"
    plain.write_text(text.replace("approach = 0.05", "approach = 0.0"))
    out2 = tmp_path / "out2"
    assert main(["run", str(plain), "--out", str(out2), "--no-animation", "--quiet"]) == 0
    capsys.readouterr()
    assert (out2 / "metrics.json").is_file() and not (out2 / "approach.png").exists()


def _report(R, tool_axis):
    return CheckReport(
        start_position=[0.5, 0.0, 0.2],
        start_rotation=np.asarray(R).tolist(),
        reach_margin=0.1,
        reach_margin_t=0.0,
        limit_margin=0.5,
        limit_margin_joint="j",
        limit_margin_t=0.0,
        plant_step=1e-3,
        plant_step_max=1e-2,
        substeps=1,
        contact_inertia=1.0,
        gains={},
        tool_axis=list(tool_axis),
    )


def test_check_prints_the_arms_own_tool_axis():
    """The Kinova's approach axis is the frame's x: R[:, 0], not R[:, 2]."""
    R = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # frame x -> world -z
    line = _report(R, [1.0, 0.0, 0.0]).format().splitlines()[0]
    assert "approach axis (the frame's x) [0.0, 0.0, -1.0]" in line
    line = _report(R, [0.0, 0.0, 1.0]).format().splitlines()[0]
    assert "approach axis (the frame's z) [1.0, 0.0, 0.0]" in line


def test_check_cli_of_kinova_prints_x(tmp_path, capsys):
    from test_reach_messages import KINOVA_Q0

    p = tmp_path / "k.toml"
    p.write_text(KINOVA_Q0.replace("[task]\n", '[task]\norientation = "keep"\n'))
    assert main(["check", str(p)]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert "approach axis (the frame's x)" in first


def test_approach_figure_of_a_run_stopped_before_the_contact(tmp_path):
    """A robot's run stopped early (force limit, Ctrl-C) has no first touch (NaN phase
    times) and no true force: the figure failed on NaN axis limits, so the run ended in an
    internal error instead of exit 4 with its log."""
    from ttcaf_pin.plot_approach import approach_figure
    from ttcaf_pin.scenario import Scenario

    text = (ROOT / "examples" / "tilted_plane.toml").read_text()
    text = text.replace("duration = 10.0", "duration = 0.3").replace(
        "window = [4.0, 10.0]", "window = [0.1, 0.3]"
    )
    p = tmp_path / "tilted.toml"
    p.write_text(text)
    result = Scenario.from_toml(p).run()
    for k in ("first_contact_s", "contact_detected_s", "tracking_start_s"):
        result.metrics[k] = float("nan")
    result.has_true_force = False
    fig = approach_figure(result)
    ax_z = fig.axes[2]
    assert ax_z.get_xlim() == (float(result.t[0]), float(result.t[-1]))
    assert "true $f$" not in [ln.get_label() for ln in ax_z.get_lines()]
    assert np.all(np.isfinite(ax_z.get_ylim()))
