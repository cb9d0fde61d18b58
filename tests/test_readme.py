"""The README's first commands and .ci/run stay in sync (CI runs what the README says)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _commands():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    return [ln.strip() for ln in lines if ln.startswith("    python3 -m venv")]


def test_readme_starts_with_two_commands():
    cmds = _commands()
    assert len(cmds) >= 2
    main, tests = cmds[0], cmds[1]
    assert "pip install ." in main and "ttcaf-pin paper" in main
    assert "pip install '.[test]'" in tests and tests.endswith("python -m pytest")
    head = (ROOT / "README.md").read_text(encoding="utf-8")[:2500]
    assert main in head and tests in head  # within the README's first lines


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert "pip install -q '.[test]'" in ci
    assert "python -m pytest" in ci
    assert "apt-get install" in ci and "chromium" in ci
