"""Generated parts of the documentation (an mkdocs hook, also used by the tests).

``docs/scenario.md`` and ``docs/cli.md`` hold a marker line each; at build time
:func:`on_page_markdown` replaces it with the scenario key reference (from
``ttcaf_pin.scenario.SCHEMA`` and ``KEY_DOCS``) and the command-line reference
(from the argparse parser), so neither can go stale.

    python tools/docs_hooks.py scenario     # print the generated markdown
    python tools/docs_hooks.py cli
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # build from a checkout without installing
    sys.path.insert(0, str(ROOT))

SCENARIO_MARKER = "<!-- generated: scenario keys -->"
CLI_MARKER = "<!-- generated: cli reference -->"

_KINDS = {
    "number": "number",
    "integer": "integer",
    "string": "string",
    "boolean": "boolean",
    "vec3": "3 numbers",
    "numbers": "list of numbers",
    "strings": "list of strings",
    "table": "table",
    "substeps": 'integer >= 1 or "auto"',
}
_CONSTRAINTS = {"positive": "> 0", "non-negative": ">= 0", None: ""}


def _full(section: str, key: str) -> str:
    return f"{section}.{key}" if section else key


def missing_key_docs() -> tuple[list[str], list[str]]:
    """``(keys without a description, descriptions of no key)``."""
    from ttcaf_pin.scenario import KEY_DOCS, SCHEMA

    keys = [_full(sec, k) for sec, table in SCHEMA.items() for k in table]
    return [k for k in keys if k not in KEY_DOCS], sorted(set(KEY_DOCS) - set(keys))


def scenario_keys_markdown() -> str:
    """The key reference: one table per section of ``SCHEMA``, in schema order."""
    from ttcaf_pin import scenario

    missing, stale = missing_key_docs()
    if missing or stale:
        raise RuntimeError(
            "ttcaf_pin/scenario/schema.py KEY_DOCS is out of step with SCHEMA: "
            f"no description for {missing}; descriptions of no key: {stale}"
        )
    open_sections = set(scenario.OPEN_SECTIONS)
    out = []
    for section, table in scenario.SCHEMA.items():
        out.append(f"### `[{section}]`" if section else "### Top level")
        out.append("")
        out.append("| key | type | required | constraint | meaning |")
        out.append("|---|---|---|---|---|")
        for key, (kind, required, constraint) in table.items():
            doc = scenario.KEY_DOCS[_full(section, key)].replace("|", "\\|")
            doc = doc.replace("[", "\\[").replace("]", "\\]")  # units, not links
            out.append(
                f"| `{key}` | {_KINDS.get(kind, kind)} | {'yes' if required else ''} | "
                f"{_CONSTRAINTS.get(constraint, constraint)} | {doc} |"
            )
        if section in open_sections:
            out.append("")
            out.append(
                "Other keys in this table are constructor parameters of the class the table "
                "names; a key the class does not take is an error listing the valid ones."
            )
        out.append("")
    return "\n".join(out)


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def cli_markdown() -> str:
    """``--help`` of ``ttcaf-pin`` and of every subcommand, as code blocks."""
    from ttcaf_pin.cli import build_parser

    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"
    try:
        parser = build_parser()
        parser.prog = "ttcaf-pin"
        out = ["### `ttcaf-pin`", "", "```text", parser.format_help().rstrip(), "```", ""]
        for name, sub in _subparsers(parser).items():
            sub.prog = f"ttcaf-pin {name}"
            out += [f"### `ttcaf-pin {name}`", "", "```text", sub.format_help().rstrip(), "```"]
            out.append("")
    finally:
        if old is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = old
    return "\n".join(out)


def on_page_markdown(markdown: str, page, config, files) -> str:  # mkdocs hook
    if SCENARIO_MARKER in markdown:
        markdown = markdown.replace(SCENARIO_MARKER, scenario_keys_markdown())
    if CLI_MARKER in markdown:
        markdown = markdown.replace(CLI_MARKER, cli_markdown())
    return markdown


if __name__ == "__main__":
    what = sys.argv[1] if len(sys.argv) > 1 else "scenario"
    print(scenario_keys_markdown() if what == "scenario" else cli_markdown())
