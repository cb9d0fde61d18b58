"""Catch a sweep started from the top level of a script without ``if __name__ == "__main__":``.

A local process pool (and a Dask LocalCluster) starts its workers with Python's
*spawn* or *forkserver* method: each new process imports the calling script
again (as ``__mp_main__``) before it runs a task. A script that calls the sweep
at its top level, outside ``if __name__ == "__main__":``, would then start a
sweep in every worker while it starts, which Python refuses: the workers die
and every variant would fail with ``BrokenProcessPool``. This module finds that
case before any process starts (:func:`unguarded_script`) and names it in a
worker that re-runs the script (:func:`in_worker_bootstrap`).
"""

from __future__ import annotations

import ast
import multiprocessing as mp
import sys

__all__ = ["GUARD_ADVICE", "in_worker_bootstrap", "unguarded_script"]

GUARD_ADVICE = (
    'put the call under `if __name__ == "__main__":` (the worker processes import the '
    'script again when they start, Python\'s "spawn" and "forkserver" methods), or run '
    'it with executor="serial"'
)


def in_worker_bootstrap() -> bool:
    """True in a process that is importing the main script while it starts as a worker."""
    main = sys.modules.get("__main__")
    return bool(getattr(mp.current_process(), "_inheriting", False)) or (
        getattr(main, "__name__", "__main__") == "__mp_main__"
    )


def _is_main_test(node: ast.expr) -> bool:
    if not (isinstance(node, ast.Compare) and len(node.ops) == 1):
        return False
    if not isinstance(node.ops[0], ast.Eq):
        return False
    sides = [node.left, node.comparators[0]]
    names = [s for s in sides if isinstance(s, ast.Name) and s.id == "__name__"]
    consts = [s for s in sides if isinstance(s, ast.Constant) and s.value == "__main__"]
    return bool(names and consts)


def _guarded_lines(source: str) -> list[tuple[int, int]]:
    """Line ranges of the bodies of ``if __name__ == "__main__":`` blocks at module level."""
    out = []
    for node in ast.parse(source).body:
        if isinstance(node, ast.If) and _is_main_test(node.test) and node.body:
            out.append((node.body[0].lineno, node.end_lineno or node.body[-1].lineno))
    return out


def unguarded_script() -> str | None:
    """The path of the main script when the current call comes from its top level outside
    an ``if __name__ == "__main__":`` block (directly or through functions it calls there);
    ``None`` otherwise (a guarded call, an interactive session, a notebook, ``python -c``,
    a console script, or a source that cannot be read)."""
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if main is None or not path or not str(path).endswith(".py"):
        return None
    frame = sys._getframe(1)
    while frame is not None:
        if frame.f_code.co_name == "<module>" and frame.f_globals is vars(main):
            break
        frame = frame.f_back
    if frame is None:
        return None
    try:
        with open(path, encoding="utf-8") as fh:
            blocks = _guarded_lines(fh.read())
    except (OSError, SyntaxError, ValueError):
        return None
    line = frame.f_lineno
    return None if any(a <= line <= b for a, b in blocks) else str(path)
