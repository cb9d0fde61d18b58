"""The wheel ships every sub-package of the source tree (a missing entry in
pyproject's ``packages`` installs without it, and only a non-editable install shows)."""

from __future__ import annotations

import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed():
    listed = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    tree = {
        ".".join(p.parent.relative_to(ROOT).parts)
        for p in (ROOT / "ttcaf_pin").rglob("__init__.py")
        if "__pycache__" not in p.parts
    }
    assert tree - listed == set(), f"not in pyproject's packages: {sorted(tree - listed)}"
    assert "ttcaf_pin.urdf" in listed
