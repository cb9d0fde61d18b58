"""Reading a URDF file: the Pinocchio model and geometry, its checks, and an inspection.

urdfdom prints its parse errors on file descriptor 2; :func:`stderr_fd_captured`
collects them so that a malformed file gives one :class:`URDFError` line.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import threading
from pathlib import Path

import pinocchio as pin

from ..exceptions import URDFError

__all__ = [
    "build_from_urdf",
    "inspect_urdf",
    "stderr_fd_captured",
    "urdf_xml",
    "check_tree",
    "missing_meshes",
]


def inspect_urdf(path: str | os.PathLike) -> dict:
    """Tolerant parse of a URDF for inspection, with ``yourdfpy``.

    Returns ``{"name", "links": [...], "joints": [{"name", "type", "parent",
    "child", "lower", "upper", "effort", "velocity"}, ...]}``. Meshes are not
    loaded. A missing or malformed file raises :class:`URDFError` naming it.
    """
    path = Path(path)
    if not path.is_file():
        raise URDFError(f"URDF file not found: {path}")
    import yourdfpy

    try:
        urdf = yourdfpy.URDF.load(
            str(path), build_scene_graph=False, load_meshes=False, load_collision_meshes=False
        )
    except Exception as exc:  # yourdfpy raises lxml / ValueError / KeyError
        raise URDFError(f"malformed URDF {path}: {exc}") from None
    joints = []
    for j in urdf.robot.joints:
        lim = j.limit
        joints.append(
            {
                "name": j.name,
                "type": j.type,
                "parent": j.parent,
                "child": j.child,
                "lower": None if lim is None else lim.lower,
                "upper": None if lim is None else lim.upper,
                "effort": None if lim is None else lim.effort,
                "velocity": None if lim is None else lim.velocity,
            }
        )
    return {
        "name": urdf.robot.name,
        "links": [lk.name for lk in urdf.robot.links],
        "joints": joints,
    }


_CAPTURE_LOCK = threading.Lock()


@contextlib.contextmanager
def stderr_fd_captured():
    """Collect what C++ code writes to file descriptor 2 (urdfdom prints its
    parse errors there), so that a malformed URDF gives one error line."""
    out = {"text": ""}
    # fd 2 is process-wide: one capture at a time, and what was written there
    # is written back when the block succeeds (other threads' output is delayed,
    # never lost).
    with _CAPTURE_LOCK:
        try:
            saved = os.dup(2)
        except OSError:  # no fd 2: nothing to capture
            yield out
            return
        failed = False
        with tempfile.TemporaryFile() as tmp:
            os.dup2(tmp.fileno(), 2)
            try:
                yield out
            except BaseException:
                failed = True
                raise
            finally:
                os.dup2(saved, 2)
                os.close(saved)
                tmp.seek(0)
                raw = tmp.read()
                out["text"] = raw.decode("utf-8", errors="replace")
                if raw and not failed:
                    os.write(2, raw)


def urdf_xml(path: Path):
    """The parsed XML root of a URDF, or None when it does not parse (reported later)."""
    import xml.etree.ElementTree as ET

    try:
        return ET.parse(path).getroot()
    except (ET.ParseError, OSError, ValueError):
        return None


def check_tree(path: Path, root) -> None:
    """A URDF's joints must form a tree: raise :class:`URDFError` at a loop."""
    parents: dict[str, str] = {}
    child_of: dict[str, str] = {}
    for j in root.iter("joint"):
        par, chi = j.find("parent"), j.find("child")
        if par is None or chi is None:
            continue  # malformed: urdfdom says what is missing
        p, c, name = par.get("link"), chi.get("link"), j.get("name", "?")
        if c in parents:
            raise URDFError(
                f"joint loop at link {c!r} of {path}: it is the child of both joint "
                f"{child_of[c]!r} and joint {name!r}; a URDF must be a tree (each link the "
                "child of at most one joint)"
            )
        parents[c], child_of[c] = p, name
    for start in parents:  # a cycle without a second parent: a -> b -> a
        seen, link = {start}, start
        while link in parents:
            link = parents[link]
            if link in seen:
                raise URDFError(
                    f"joint loop at link {link!r} of {path}: its chain of parent joints "
                    f"comes back to it (joint {child_of[link]!r}); a URDF must be a tree"
                )
            seen.add(link)


def missing_meshes(path: Path, root, package_dirs: list[str]) -> list[str]:
    """Mesh files named by the URDF (visual and collision) that cannot be found."""
    env = [d for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
    dirs = [Path(d) for d in list(package_dirs) + env]
    missing = []
    for mesh in root.iter("mesh"):
        fn = (mesh.get("filename") or "").strip()
        if not fn or fn in missing:
            continue
        if fn.startswith("package://"):
            rest = fn[len("package://") :]
            cands = [d / rest for d in dirs] + [path.parent / rest.split("/", 1)[-1]]
        elif fn.startswith("file://"):
            cands = [Path(fn[len("file://") :])]
        else:
            cands = [Path(fn) if Path(fn).is_absolute() else path.parent / fn]
        if not any(c.is_file() for c in cands):
            missing.append(fn)
    return missing


def build_from_urdf(path: Path, package_dirs: list[str]):
    """``(model, visual_model, collision_model, missing_meshes)`` of a URDF file.

    The joints must form a tree; a parse error of urdfdom becomes one
    :class:`URDFError` line; the geometry models are ``None`` when their meshes
    cannot be loaded (the dynamics do not need them).
    """
    root = urdf_xml(path)
    if root is not None:
        check_tree(path, root)
    try:
        with stderr_fd_captured() as cpp:
            model = pin.buildModelFromUrdf(str(path))
    except Exception as exc:
        # urdfdom's first "Error:" line says what is broken; else ask yourdfpy.
        for line in cpp["text"].splitlines():
            if line.strip().startswith("Error:"):
                raise URDFError(f"malformed URDF {path}: {line.strip()[6:].strip()}") from None
        detail = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        try:
            inspect_urdf(path)
        except URDFError as uerr:
            raise URDFError(str(uerr)) from None
        raise URDFError(f"malformed URDF {path}: {detail}") from None
    if cpp["text"]:  # warnings of a successful parse: pass them on
        os.write(2, cpp["text"].encode("utf-8"))
    missing = missing_meshes(path, root, package_dirs) if root is not None else []
    geoms = []
    for kind in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
        try:
            geoms.append(pin.buildGeomFromUrdf(model, str(path), kind, package_dirs=package_dirs))
        except Exception:
            # Missing meshes only cost the display; dynamics do not need them.
            geoms.append(None)
    return model, geoms[0], geoms[1], missing
