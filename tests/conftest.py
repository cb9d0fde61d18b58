"""Suite-wide settings: the longest test files are collected first.

With ``-n 2 --dist loadfile --no-loadscope-reorder`` (pyproject's addopts) each
worker takes whole files in collection order; a long file taken last would run
alone at the end (the soak: about 3 minutes).
"""

from __future__ import annotations

#: Files whose tests take the longest in all (from ``--durations``), longest first.
LONG_FILES = (
    "test_soak.py",
    "test_unknown_surface_grid.py",
    "test_mujoco.py",
    "test_generality.py",
    "test_identification.py",
)


def pytest_collection_modifyitems(session, config, items):
    def rank(item):
        name = item.path.name
        return LONG_FILES.index(name) if name in LONG_FILES else len(LONG_FILES)

    items.sort(key=rank)  # stable: the order inside each group is kept
