"""TOML text <-> scenario dicts: read a file, set a dotted key, write the tables back."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from ..exceptions import ScenarioError

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

__all__ = ["read_toml", "set_dotted", "to_toml", "toml_value"]


def read_toml(path: str | os.PathLike, what: str = "scenario") -> dict:
    """Parse a TOML file; a missing file or bad TOML is a :class:`ScenarioError` naming it."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{what} file not found", file=str(path))
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"invalid TOML: {exc}", file=str(path)) from None
    except UnicodeDecodeError:
        raise ScenarioError("not a text file", file=str(path)) from None


def set_dotted(d: dict, key: str, val: Any) -> None:
    """Set ``d["a"]["b"] = val`` for ``key = "a.b"`` (creating tables)."""
    parts = key.split(".")
    cur = d
    for p in parts[:-1]:
        nxt = cur.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise ScenarioError(f"{p!r} is not a table", key=key)
        cur = nxt
    cur[parts[-1]] = val


def toml_value(v) -> str:
    """One value as TOML text (booleans, numbers, strings, lists of them)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def to_toml(d: dict, prefix: str = "") -> str:
    """A dict of values and tables as TOML text (values first, then the sub-tables)."""
    lines = []
    tables = []
    for k, v in d.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif v is not None:
            lines.append(f"{k} = {toml_value(v)}")
    for k, v in tables:
        name = f"{prefix}{k}"
        lines.append(f"\n[{name}]")
        lines.append(to_toml(v, name + ".").strip("\n"))
    return "\n".join(x for x in lines if x != "") + "\n"
