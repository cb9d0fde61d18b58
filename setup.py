"""Build of the optional compiled hot path ``_ttcaf_pin_native`` (issue 16).

Everything else about the package is declared in ``pyproject.toml``. The extension
is compiled against the Pinocchio of the ``pin`` wheel (its cmeel prefix: headers and
``libpinocchio_default``, Eigen from ``cmeel-eigen``, boost.python to read the
``pinocchio.Model`` the Python side holds) and is ``optional``: without a C++
compiler or headers the install still succeeds, with the pure-Python path.
Set ``TTCAF_PIN_BUILD_NATIVE=0`` to skip it on purpose.

When the ``mujoco`` package is importable at build time (a build requirement in
``pyproject.toml``; with ``--no-build-isolation``, the environment's), its headers
give the compiled loop a MuJoCo plant (``src/mujoco_plant.hpp``): nothing links
against MuJoCo, the run opens the library the ``mujoco`` package loaded and checks
its version against the headers'. Without them MuJoCo runs take the Python loop.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from setuptools import Extension, setup


def _cmeel_prefix() -> Path | None:
    for entry in sys.path:
        cand = Path(entry) / "cmeel.prefix"
        if (cand / "include" / "pinocchio").is_dir():
            return cand
    return None


def _mujoco_include() -> Path | None:
    """MuJoCo's headers (``site-packages/mujoco/include``), or None."""
    if os.environ.get("TTCAF_PIN_BUILD_MUJOCO", "1") == "0":
        return None
    try:
        import mujoco
    except ImportError:
        return None
    inc = Path(mujoco.__file__).parent / "include"
    return inc if (inc / "mujoco" / "mujoco.h").is_file() else None


def _extensions() -> list[Extension]:
    if os.environ.get("TTCAF_PIN_BUILD_NATIVE", "1") == "0":
        print("warning: TTCAF_PIN_BUILD_NATIVE=0: _ttcaf_pin_native not built", file=sys.stderr)
        return []
    prefix = _cmeel_prefix()
    try:
        import pybind11
    except ImportError:
        pybind11 = None
    if prefix is None or pybind11 is None:
        print(
            "warning: _ttcaf_pin_native not built (no pin cmeel prefix or pybind11 at build "
            "time); the package runs on its Python path",
            file=sys.stderr,
        )
        return []
    inc = prefix / "include"
    lib = prefix / "lib"
    py = f"{sys.version_info.major}{sys.version_info.minor}"
    include_dirs = [pybind11.get_include(), str(inc), str(inc / "eigen3")]
    macros = []
    libraries = ["pinocchio_default", f"boost_python{py}"]
    mj_inc = _mujoco_include()
    if mj_inc is not None:  # the MuJoCo plant (headers only; dlopen at run time)
        include_dirs.append(str(mj_inc))
        macros.append(("TTCAF_PIN_MUJOCO", None))
        libraries.append("dl")
    return [
        Extension(
            # a top-level module, not inside ttcaf_pin/: run from a source checkout
            # (python -m pytest puts it first on sys.path), the installed extension
            # is still found
            "_ttcaf_pin_native",
            ["src/native.cpp", "src/reference.cpp"],
            include_dirs=include_dirs,
            library_dirs=[str(lib)],
            libraries=libraries,
            define_macros=macros
            + [
                ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", None),
                ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
                ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
                ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
                ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
                ("EIGEN_MPL2_ONLY", None),
            ],
            extra_compile_args=["-std=c++17", "-O3", "-fvisibility=hidden", "-g0"],
            # installed: site-packages/_ttcaf_pin_native*.so next to site-packages/cmeel.prefix
            # (an in-place build finds them too: ttcaf_pin.native imports pinocchio first)
            extra_link_args=["-Wl,-rpath,$ORIGIN/cmeel.prefix/lib"],
            language="c++",
            optional=True,
        )
    ]


setup(ext_modules=_extensions())
