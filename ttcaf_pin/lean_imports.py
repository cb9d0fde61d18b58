"""Optional dependencies imported without what they pull in and this package never uses.

``from pinocchio.visualize import MeshcatVisualizer`` runs the package's
``__init__``, which also imports the Viser visualizer and with it ``trimesh``
(about 0.5 s of CPU, a third of a paper animation's cost, issue 25).
:func:`meshcat_visualizer_class` imports only the two modules the Meshcat
visualizer needs (``base_visualizer`` and ``meshcat_visualizer``), and falls
back to the ordinary import whenever that does not work (another Pinocchio
layout, or ``pinocchio.visualize`` already imported).
"""

from __future__ import annotations

import importlib
import importlib.util
import sys

__all__ = ["meshcat_visualizer_class"]

_PKG = "pinocchio.visualize"
_CLASS = None  # the lean import's class, once imported


def meshcat_visualizer_class():
    """``pinocchio.visualize.MeshcatVisualizer``, the class, imported lean.

    Nothing is left in ``sys.modules`` under ``pinocchio.visualize``: a later
    ``import pinocchio.visualize`` imports the package and its submodules as
    usual (its ``MeshcatVisualizer`` is then another class object than the one
    returned here, with the same code).
    """
    global _CLASS
    pkg = sys.modules.get(_PKG)
    if pkg is not None:
        return pkg.MeshcatVisualizer
    if _CLASS is not None:
        return _CLASS
    import pinocchio  # noqa: F401 - the parent package, imported as usual

    try:
        spec = importlib.util.find_spec(_PKG)
        if spec is None or spec.submodule_search_locations is None:
            raise ImportError(_PKG)
        stub = importlib.util.module_from_spec(spec)  # the package, its __init__ not run
        sys.modules[_PKG] = stub
        try:
            base = importlib.import_module(_PKG + ".base_visualizer")
            stub.BaseVisualizer = base.BaseVisualizer  # what meshcat_visualizer reads from it
            _CLASS = importlib.import_module(_PKG + ".meshcat_visualizer").MeshcatVisualizer
        finally:
            for name in (_PKG, _PKG + ".base_visualizer", _PKG + ".meshcat_visualizer"):
                sys.modules.pop(name, None)
        return _CLASS
    except Exception:
        from pinocchio.visualize import MeshcatVisualizer

        return MeshcatVisualizer
