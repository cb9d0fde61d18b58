"""The compiled extension ``_ttcaf_pin_native``: loading it, and why it is not used.

The one module every compiled path (the simulation loop, the robot-loop step, the reference
planner) asks; it imports nothing of this package, so any layer may use it.
"""

from __future__ import annotations

import os
import sys
from typing import Any

__all__ = ["BACKENDS", "ENV_VAR", "load", "available", "unavailable_reason", "warn_once"]

#: Values of ``SimulationConfig.backend``.
BACKENDS = ("auto", "native", "python")
#: ``TTCAF_PIN_NATIVE=0`` forces the Python path.
ENV_VAR = "TTCAF_PIN_NATIVE"

_state: dict[str, Any] = {"loaded": False, "module": None, "reason": None, "warned": False}


def load():
    """The extension module, or ``None`` (see :func:`unavailable_reason`)."""
    if _state["loaded"]:
        return _state["module"]
    _state["loaded"] = True
    if os.environ.get(ENV_VAR, "1").strip() == "0":
        _state["reason"] = f"{ENV_VAR}=0"
        return None
    import pinocchio  # loads libpinocchio_default and boost.python before the extension

    try:
        import _ttcaf_pin_native as _native  # type: ignore[import-not-found]
    except ImportError as exc:
        _state["reason"] = f"_ttcaf_pin_native is not installed or does not load: {exc}"
        return None
    built = str(getattr(_native, "PINOCCHIO_VERSION", ""))
    if built != pinocchio.__version__:
        _state["reason"] = (
            f"_ttcaf_pin_native was built against Pinocchio {built}, "
            f"this process has {pinocchio.__version__}"
        )
        return None
    _state["module"] = _native
    return _native


def available() -> bool:
    """True when the compiled extension is loaded and usable in this process."""
    return load() is not None


def unavailable_reason() -> str | None:
    """Why the compiled extension is not used (``None`` when it is available)."""
    load()
    return _state["reason"]


def warn_once() -> None:
    """Say once per process, on stderr, that the Python path runs instead."""
    if not _state["warned"]:
        _state["warned"] = True
        print(
            f"warning: compiled hot path unavailable ({_state['reason']}); running the Python path",
            file=sys.stderr,
        )
