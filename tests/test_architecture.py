"""The package's architecture (issue 22): arrows one way, small modules, old paths kept.

The import graph is read from the source (every ``import`` statement, inside functions too):
a cycle hidden by a function-level import is still a cycle. Importing a package counts as
importing its ``__init__``, which imports its submodules.
"""

from __future__ import annotations

import ast
import importlib
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PKG = ROOT / "ttcaf_pin"
MAX_LINES = 700

#: Every module path of the flat layout before the sub-packages; each must still import.
OLD_PATHS = (
    "animation_tracks", "approach", "calibration", "check", "check_contact", "check_phases",
    "cli", "compare", "contact", "controllers", "estimators", "exceptions", "fuzzy",
    "identification", "integrators", "lean_imports", "model_correction", "mujoco_plant",
    "mujoco_surfaces", "native", "native_step", "outputs", "plant_model", "plot_approach",
    "plotting", "preflight", "protocol", "reach_hints", "recording", "reference", "registry",
    "robot", "scenario", "simulation", "tracking", "validate", "watchdog",
    "surfaces.moving_plant", "surfaces.figures", "surfaces.drawing",
)  # fmt: skip

#: The sub-packages the README's layout section names.
SUBPACKAGES = ("estimation", "control", "sim", "task", "scenario", "io", "robot", "contact",
               "surfaces", "paths", "hardware", "realdata", "sweep")  # fmt: skip


def _modules() -> dict[str, tuple[pathlib.Path, bool]]:
    mods = {}
    for p in PKG.rglob("*.py"):
        parts = list(p.relative_to(ROOT).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        if is_pkg:
            parts = parts[:-1]
        mods[".".join(parts)] = (p, is_pkg)
    return mods


def _targets(mod: str, is_pkg: bool, node: ast.AST, mods) -> list[str]:
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] == "ttcaf_pin"]
    assert isinstance(node, ast.ImportFrom)
    if node.level:
        base = mod.split(".") if is_pkg else mod.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
        if target.split(".")[0] != "ttcaf_pin":
            return []
    return [f"{target}.{a.name}" if f"{target}.{a.name}" in mods else target for a in node.names]


def import_graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports (module level and inside functions)."""
    mods = _modules()
    graph = {}
    for mod, (path, is_pkg) in mods.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for t in _targets(mod, is_pkg, node, mods):
                    while t not in mods and "." in t:
                        t = t.rsplit(".", 1)[0]
                    if t in mods and t != mod:
                        deps.add(t)
        graph[mod] = deps
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = 0
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def test_the_checker_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle():
    found = cycles(import_graph())
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


def test_no_module_over_the_limit():
    long = {
        str(p.relative_to(ROOT)): n
        for p in PKG.rglob("*.py")
        if (n := len(p.read_text().splitlines())) > MAX_LINES
    }
    assert not long, f"modules over {MAX_LINES} lines: {long}"


@pytest.mark.parametrize("old", OLD_PATHS)
def test_old_import_paths_still_import(old):
    importlib.import_module(f"ttcaf_pin.{old}")


def test_no_private_name_imported_from_another_module():
    """``from .x import _name`` across modules: a private name leaving its module."""
    offenders = []
    for path in PKG.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (
                node.level or (node.module or "").startswith("ttcaf_pin")
            ):
                for a in node.names:
                    if a.name.startswith("_") and not a.name.startswith("__"):
                        offenders.append(f"{path.relative_to(ROOT)}: {a.name}")
    # Old-path shims re-export the private names users had; they are the only exception.
    offenders = [o for o in offenders if not _is_shim(ROOT / o.split(":")[0])]
    assert not offenders, offenders


#: An attribute named by a string in the extension's C++ source: ``x.attr("name")``,
#: ``py::str("name")`` (interned once, then ``x.attr(s)``), ``getattr``/``hasattr``/
#: ``setattr`` and ``PyObject_GetAttrString``-style calls.
_CPP_ATTR = re.compile(
    r'(?:\.attr|py::str|(?:get|has|set)attr|PyObject_\w*AttrString)\s*\((?:[^()"]*,\s*)?"([^"]*)"'
)


def _cpp_private_attrs(text: str) -> list[str]:
    """The underscore (not dunder) names ``text`` uses as attribute names."""
    return [
        m.group(1)
        for m in _CPP_ATTR.finditer(text)
        if m.group(1).startswith("_") and not m.group(1).startswith("__")
    ]


def test_the_extension_checker_finds_a_private_attribute():
    src = 'a = est.attr("_first"); s = py::str("_started"); py::getattr(c, "_x"); m.attr("__doc__")'
    assert _cpp_private_attrs(src) == ["_first", "_started", "_x"]
    assert _cpp_private_attrs('s = py::str("started"); o.attr("dfd_prev")') == []


def test_the_extension_reads_no_private_attribute():
    """The compiled core reads and writes only public, documented state (each term and
    estimator exports what it needs): no underscore attribute named in src/*.cpp."""
    offenders = [
        f"{p.relative_to(ROOT)}: {name}"
        for p in sorted([*(ROOT / "src").glob("*.cpp"), *(ROOT / "src").glob("*.hpp")])
        for name in _cpp_private_attrs(p.read_text())
    ]
    assert not offenders, offenders


#: The Python side of the compiled paths: what it hands the extension is public state.
COMPILED_PATH = ("control/native_step.py", "control/native_estimators.py",
                 "control/native_spec.py", "sim/native.py",
                 "estimation/identification/native_form.py")  # fmt: skip


def test_the_compiled_path_reads_no_private_attribute_of_another_object():
    """``other._name`` or ``getattr(other, "_name")`` in the modules that feed the extension."""
    offenders = []
    for rel in COMPILED_PATH:
        path = PKG / rel
        for node in ast.walk(ast.parse(path.read_text())):
            name = None
            if isinstance(node, ast.Attribute) and not (
                isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")
            ):
                name = node.attr
            elif (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Name)
                and node.func.id in ("getattr", "hasattr", "setattr")
                and len(node.args) > 1
                and isinstance(node.args[1], ast.Constant)
                and isinstance(node.args[1].value, str)
            ):
                name = node.args[1].value
            if name and name.startswith("_") and not name.startswith("__"):
                offenders.append(f"{rel}:{node.lineno}: {name}")
    assert not offenders, offenders


def _is_shim(path: pathlib.Path) -> bool:
    head = path.read_text()[:400]
    return "Old import path" in head


def test_readme_layout_names_every_subpackage():
    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("## How it works") :]
    for name in SUBPACKAGES:
        assert (PKG / name / "__init__.py").exists(), name
        assert re.search(rf"`{name}/`", section), f"README 'How it works' does not name {name}/"
