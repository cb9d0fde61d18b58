"""Output folders that hold one run's files: staged, then replaced as a set.

A run writes everything into a staging folder inside the target, then moves
the files in, its key file (``metrics.json``, ``compare.json``) last, so that a
failure never leaves a key file beside files of another run. Each folder keeps
a manifest (``.ttcaf-manifest.json``) of the files the last run wrote: the next
run into the same folder removes those it does not write again (an
``animation.html`` left from a run with animation, after one without). Files
that no run of this library wrote are never touched.

:func:`write_atomic` replaces one file the same way: the new content appears
whole or not at all.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import uuid
from pathlib import Path

from ..exceptions import ConfigurationError

__all__ = ["MANIFEST", "staging", "publish", "write_atomic", "written_by_library"]

#: Name of the manifest file in an output folder.
MANIFEST = ".ttcaf-manifest.json"


def write_atomic(path, data: str | bytes) -> None:
    """Write ``data`` (text as UTF-8, or bytes) to ``path`` atomically.

    The bytes go to a hidden temporary file beside ``path`` (created with the
    umask's mode, unlike ``mkstemp``'s 0600), which then replaces ``path`` in one
    ``os.replace``: a reader sees the old file or the new one, never a part. The
    parent folder is created; the temporary file is removed on any failure.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, "xb") as fh:
            fh.write(data.encode() if isinstance(data, str) else data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def written_by_library(out) -> list[str]:
    """Names of the files the last run wrote into ``out`` (from its manifest; [] if none)."""
    try:
        data = json.loads((Path(out) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
    files = data.get("files") if isinstance(data, dict) else None
    if not isinstance(files, list):
        return []
    # plain names only: a manifest never points outside its folder
    return [
        f
        for f in files
        if isinstance(f, str) and f and "/" not in f and "\\" not in f and f not in (".", "..")
    ]


@contextlib.contextmanager
def staging(out):
    """Create ``out`` and a staging folder inside it; yield the staging folder.

    The staging folder is removed on exit, whatever happened.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigurationError(f"output folder {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=".staging-", dir=out))
    try:
        yield stage
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def publish(stage, out, last: str) -> list[str]:
    """Move the files of ``stage`` into ``out`` as one set; returns their names.

    ``out/last`` (the key file) is removed first and moved in last. Files that
    the previous run listed in the manifest and this one did not write are
    removed; the manifest then lists this run's files.
    """
    stage, out = Path(stage), Path(out)
    names = sorted(p.name for p in stage.iterdir() if p.is_file())
    if last not in names:
        raise ValueError(f"{last!r} is not in the staging folder")  # a bug of the caller
    old = written_by_library(out)
    if (out / last).exists():
        os.remove(out / last)  # the old result is being replaced
    for name in names:
        if name != last:
            os.replace(stage / name, out / name)
    for name in old:
        if name not in names:
            p = out / name
            if p.is_file() and not p.is_symlink():
                p.unlink(missing_ok=True)
    write_atomic(out / MANIFEST, json.dumps({"files": names}, indent=1) + "\n")
    os.replace(stage / last, out / last)
    return names
