"""The paper's figures: built from a result, saved, and nothing leaks into pyplot."""

from __future__ import annotations

import matplotlib.pyplot as plt  # only to check that nothing is registered with it
import numpy as np
import pytest
from matplotlib.figure import Figure
from viz_helpers import synthetic_result

from ttcaf_pin.exceptions import ConfigurationError
from ttcaf_pin.plotting import compare_figure, paper_figures, save_figures


@pytest.fixture(scope="module")
def run():
    return synthetic_result(duration=20.0)


def _data_axes(fig: Figure):
    return [ax for ax in fig.axes if ax.lines]


def test_paper_figures_layout(run):
    plt.close("all")
    figs = paper_figures(run)
    assert set(figs) == {"tracking", "force", "errors"}
    assert all(isinstance(f, Figure) for f in figs.values())
    tracking = figs["tracking"]
    assert len(tracking.axes) == 6
    titles = [ax.get_title(loc="left") for ax in tracking.axes]
    for letter in "ABCDEF":
        assert any(tt.startswith(f"({letter})") for tt in titles), titles
    # (A) q: actual and reference for both joints (+ the legend proxy).
    assert len(tracking.axes[0].lines) == 2 * 2 + 1
    np.testing.assert_allclose(tracking.axes[0].lines[0].get_ydata(), run.q_angles[:, 0])
    # (F) f_d - f.
    np.testing.assert_allclose(tracking.axes[5].lines[0].get_ydata(), run.f_d_n - run.f_n)
    assert len(figs["force"].axes) == 2
    assert len(figs["errors"].axes) == 3
    assert len(_data_axes(figs["errors"])) == 3
    assert plt.get_fignums() == []  # nothing registered with pyplot


def test_force_figure_reports_the_spec_metric(run):
    fig = paper_figures(run)["force"]
    title = fig.axes[1].get_title(loc="left")
    peak = float(title.split("peak ")[1].split(" %")[0])
    assert peak == pytest.approx(run.metrics["force_error_peak_pct"], rel=1e-2)
    # Only the steady-state window [10, 20] s is in the error panel.
    x = fig.axes[1].lines[0].get_xdata()
    assert x.min() >= 10.0 - 1e-9 and x.max() <= 20.0 + 1e-9


def test_compare_figure(run):
    plt.close("all")
    other = synthetic_result(duration=20.0)
    other.f_n = other.f_d_n * 1.05
    fig = compare_figure({"spr": other, "ttcaf": run})
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 4  # (f_d vs f, error) per controller
    assert "spr" in fig.axes[1].get_title(loc="left")
    assert "5 %" in fig.axes[1].get_title(loc="left")
    with pytest.raises(ConfigurationError):
        compare_figure({})
    assert plt.get_fignums() == []


def test_save_figures(run, tmp_path):
    plt.close("all")
    figs = paper_figures(run)
    paths = save_figures(figs, tmp_path / "out")
    assert sorted(p.name for p in paths) == ["errors.png", "force.png", "tracking.png"]
    for p in paths:
        data = p.read_bytes()
        assert data.startswith(b"\x89PNG") and len(data) > 10_000
    pdfs = save_figures({"force": figs["force"]}, tmp_path, formats=("png", "pdf"))
    assert [p.suffix for p in pdfs] == [".png", ".pdf"]
    assert pdfs[1].read_bytes().startswith(b"%PDF")
    with pytest.raises(ConfigurationError, match="format"):
        save_figures(figs, tmp_path, formats=("bmp",))
    assert plt.get_fignums() == []


def test_short_run_without_window_attribute(run):
    short = synthetic_result(duration=2.0)
    del short.window
    figs = paper_figures(short)
    assert len(figs["tracking"].axes) == 6
