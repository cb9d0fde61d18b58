"""The README (issue 14): its first commands, and its code snippets run verbatim."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from ttcaf_pin.scenario import Scenario

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", README, flags=re.S | re.M)


def _commands():
    return [ln.strip() for ln in README.splitlines() if ln.startswith("    python3 -m venv")]


def test_readme_starts_with_two_commands():
    cmds = _commands()
    assert len(cmds) >= 2
    main, tests = cmds[0], cmds[1]
    assert "pip install ." in main and "ttcaf-pin paper" in main
    assert "pip install '.[test]'" in tests and tests.endswith("python -m pytest")
    assert main in README[:2500] and tests in README[:2500]  # within the README's first lines


def test_readme_scenario_snippets_are_valid_scenarios():
    blocks = [b for b in _blocks("toml") if "[robot]" in b]
    assert blocks
    for block in blocks:
        Scenario.from_dict(tomllib.loads(block), file="README.md").check()


@pytest.mark.slow
def test_readme_scenario_runs_as_written():
    """The headline scenario file: planned and checked at its full length (the former
    Panda wall left joint 5's limit at t = 1.75 s with the default orientation), then
    run for 2 s of it."""
    block = next(b for b in _blocks("toml") if "[robot]" in b and "[task]" in b)
    sc = Scenario.from_dict(tomllib.loads(block), file="README.md")
    rep = sc.check_built(sc.build(), inner=False)
    assert rep.stable and rep.lowered == {}
    m = sc.replace(duration=2.0).run().metrics
    assert m["force_error_peak_pct"] < 5.0, m["force_error_peak_pct"]
    assert m["saturated_samples"] == 0


PYTHON = _blocks("python")


def test_readme_has_the_python_snippets():
    assert len(PYTHON) >= 2
    assert any("paper_scenario" in b for b in PYTHON)
    assert any("ctrl.step(" in b for b in PYTHON)  # the own-loop one


@pytest.mark.slow
@pytest.mark.parametrize("index", range(len(PYTHON)))
def test_readme_python_snippet_runs(index, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # the snippets write to out/
    code = PYTHON[index]
    ns: dict = {"__name__": "__readme__"}
    exec(compile(code, f"README.md python block {index + 1}", "exec"), ns)
    printed = capsys.readouterr().out
    assert printed.strip(), "a snippet should show its result"
    if "result.save(" in code:
        assert (tmp_path / "out" / "metrics.json").is_file()
        assert 0.0 < ns["result"].metrics["force_error_peak_pct"] < 100.0
    if "ctrl.step(" in code:  # the own loop completed its run, in contact
        ctrl, task = ns["ctrl"], ns["task"]
        f_n = -float(ns["plant"].contact_force(ns["q"], ns["v"])[0] @ task.plane.normal)
        assert abs(f_n - task.force.value(2.0)) < 0.25 * task.force.max
        assert abs(-float(ctrl.f_hat @ task.plane.normal) - f_n) < 0.1 * task.force.max
