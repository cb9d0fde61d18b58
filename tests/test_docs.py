"""The documentation (issue 14): the key reference matches the schema, the site builds clean."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from ttcaf_pin.cli import build_parser
from ttcaf_pin.scenario import KEY_DOCS, SCHEMA

ROOT = Path(__file__).resolve().parents[1]


def _hooks():
    spec = importlib.util.spec_from_file_location("docs_hooks", ROOT / "tools" / "docs_hooks.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_every_schema_key_has_a_description_and_none_is_stale():
    missing, stale = _hooks().missing_key_docs()
    assert not missing, (
        f"scenario keys without a description: {missing}; add one line each to KEY_DOCS "
        "in ttcaf_pin/scenario/schema.py (it feeds docs/scenario.md)"
    )
    assert not stale, f"KEY_DOCS describes keys that are not in SCHEMA: {stale}"


def test_key_reference_lists_exactly_the_schema():
    md = _hooks().scenario_keys_markdown()
    documented = set()
    section = None
    for line in md.splitlines():
        m = re.match(r"### (?:`\[(.+)\]`|Top level)", line)
        if m:
            section = m.group(1) or ""
            continue
        m = re.match(r"\| `([^`]+)` \|", line)
        if m:
            key = m.group(1)
            documented.add(f"{section}.{key}" if section else key)
    schema = {f"{s}.{k}" if s else k for s, t in SCHEMA.items() for k in t}
    assert documented == schema, (
        f"missing from the page: {sorted(schema - documented)}; "
        f"stale: {sorted(documented - schema)}"
    )
    assert all(KEY_DOCS[k] in md or "|" in KEY_DOCS[k] or "[" in KEY_DOCS[k] for k in schema)


def test_scenario_page_and_cli_page_hold_the_generated_parts():
    hooks = _hooks()
    scenario_md = (ROOT / "docs" / "scenario.md").read_text(encoding="utf-8")
    cli_md = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    assert hooks.SCENARIO_MARKER in scenario_md and hooks.CLI_MARKER in cli_md
    cli = hooks.cli_markdown()
    parser = build_parser()
    for action in parser._subparsers._group_actions:
        for name in action.choices:
            assert f"### `ttcaf-pin {name}`" in cli


def test_docs_link_nothing_outside_the_repository():
    for page in (ROOT / "docs").rglob("*.md"):
        text = page.read_text(encoding="utf-8")
        assert not re.search(r"\]\(\s*https?://", text), page
        assert "SPEC" not in text, page


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("TTCAF_DOCS_BUILT") == "1", reason=".ci/run built the docs")
def test_mkdocs_build_strict(tmp_path):
    if importlib.util.find_spec("mkdocs") is None:
        if os.environ.get("CI"):
            pytest.fail("mkdocs is not installed: pip install '.[docs]'")
        pytest.skip("mkdocs is not installed (pip install '.[docs]')")
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1", PYTHONPATH=str(ROOT))
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert (tmp_path / "site" / "scenario" / "index.html").is_file()
    html = (tmp_path / "site" / "scenario" / "index.html").read_text(encoding="utf-8")
    assert "max_position_error" in html  # the generated key reference is in the page
