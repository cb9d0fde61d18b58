"""What the command line shares between its commands: the summary lines and the ``--out`` check.

Used by :mod:`ttcaf_pin.cli` and the commands it registers from other modules
(:mod:`ttcaf_pin.realdata.commands`), which import this module, not the CLI's.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["say", "out_dir"]


def out_dir(path: str) -> Path:
    """``--out``, checked before anything runs (pre-flight)."""
    from .scenario.preflight import check_output_dir

    return check_output_dir(path, "--out")


def say(args, msg: str) -> None:
    """Print ``msg`` on stdout unless the command runs with ``--quiet``."""
    if not getattr(args, "quiet", False):
        print(msg, flush=True)
