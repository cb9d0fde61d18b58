"""``compare`` on a scenario other than the paper preset (issue 26)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ttcaf_pin import compare
from ttcaf_pin.compare import _gains_text, run_comparison
from ttcaf_pin.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]


def _ur5(duration=0.3):
    sc = Scenario.from_toml(ROOT / "examples" / "ur5_table.toml")
    return sc.replace(duration=duration)


def test_gains_text_of_a_full_matrix():
    K = [[1.0, 0.25], [0.25, 2.0]]
    text = _gains_text({"K": K, "Lambda": [10.0, 10.0], "rho": True, "k_f": 3.0})
    assert text == "K=2x2 (diag [1, 2]), Lambda=[10, 10], rho=True, k_f=3"


def test_compare_writes_its_table_on_a_6dof_scenario(tmp_path):
    """A 6-DOF arm's default K = kappa M(q0) is a full matrix: the report formats it."""
    out = tmp_path / "cmp"
    rep = run_comparison(_ur5(), out, rows=("ttcaf", "sensor"), animation=False, figures=False)
    data = json.loads((out / "compare.json").read_text())
    assert set(data) == {"ttcaf", "sensor"}
    md = (out / "compare.md").read_text()
    assert "| ttcaf |" in md and "K=6x6 (diag [" in md
    assert rep["failed"] == {}
    assert data["ttcaf"]["force_error_peak_pct"] < 50.0


def test_compare_keeps_the_rows_when_the_report_fails(tmp_path, monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("formatting failed")

    monkeypatch.setattr(compare, "comparison_table", boom)
    out = tmp_path / "cmp"
    with pytest.raises(RuntimeError, match="formatting failed"):
        run_comparison(_ur5(0.1), out, rows=("sensor",), animation=False, figures=False)
    data = json.loads((out / "compare.json").read_text())
    assert list(data) == ["sensor"] and "force_error_peak_pct" in data["sensor"]
