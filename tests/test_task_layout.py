"""The task/ sub-package (issue 22): old import paths kept, paths/ under task/, no cycle."""

from __future__ import annotations

import ast
from pathlib import Path

import ttcaf_pin.approach
import ttcaf_pin.paths.task
import ttcaf_pin.reach_hints
import ttcaf_pin.reference
import ttcaf_pin.task
import ttcaf_pin.task.approach
import ttcaf_pin.task.build
import ttcaf_pin.task.reach_hints

PKG = Path(ttcaf_pin.task.__file__).resolve().parents[1]


def _imports(path: Path) -> set[str]:
    """The package modules ``path`` imports (relative imports resolved), function level too."""
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    base = parts[:-1]  # the module's package
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level:
            pkg = base[: len(base) - (node.level - 1)]
            target = ".".join(pkg + ([node.module] if node.module else []))
            out.add(target)
            out.update(f"{target}.{a.name}" for a in node.names)
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("ttcaf_pin"):
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("ttcaf_pin"))
    return out


def test_old_paths_are_the_moved_modules():
    assert ttcaf_pin.approach is ttcaf_pin.task.approach
    assert ttcaf_pin.reach_hints is ttcaf_pin.task.reach_hints
    assert ttcaf_pin.paths.task is ttcaf_pin.task.build


def test_reference_reexports_its_names_from_their_new_modules():
    ref = ttcaf_pin.reference
    for name in ref.__all__:
        assert getattr(ref, name) is getattr(ttcaf_pin.task, name), name
    assert ref.CosinePath.__module__ == "ttcaf_pin.paths.line"
    assert ref.TaskReference.__module__ == "ttcaf_pin.task.spec"


def test_paths_import_nothing_of_the_task_reference():
    for path in sorted((PKG / "paths").glob("*.py")):
        if path.name == "task.py":  # the shim of the moved module
            continue
        bad = {m for m in _imports(path) if m.startswith(("ttcaf_pin.task", "ttcaf_pin.reference"))}
        assert not bad, f"{path.name} imports {sorted(bad)}"


def test_task_modules_stay_below_control_and_simulation():
    above = ("native", "native_step", "simulation", "controllers", "scenario", "sim", "control")
    for path in sorted((PKG / "task").glob("*.py")):
        bad = {m for m in _imports(path) if m.split(".")[1:2] and m.split(".")[1] in above}
        assert not bad, f"task/{path.name} imports {sorted(bad)}"
        assert sum(1 for _ in path.open()) <= 700, path.name
