"""Meshcat without a server: :class:`OfflineWindow` keeps the scene in memory and renders
the self-contained HTML page (the viewer's JavaScript and every command inlined)."""

from __future__ import annotations

import base64
import contextlib
import html as html_lib
import io
import re
import warnings
from pathlib import Path

from ..exceptions import ConfigurationError

__all__ = ["OfflineWindow", "static_html", "server_page_in_order", "import_meshcat", "quiet"]


def import_meshcat():
    """Import meshcat without its import-time DeprecationWarning (pyzmq's ioloop)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat
        import meshcat.animation
        import meshcat.geometry
        import meshcat.transformations
    return meshcat


@contextlib.contextmanager
def quiet():
    """Silence the prints of meshcat / Pinocchio's visualizer (library code prints nothing)."""
    with contextlib.redirect_stdout(io.StringIO()):
        yield


class OfflineWindow:
    """A Meshcat "window" that keeps the scene in memory: no server, no sockets.

    It stands in for ``meshcat.visualizer.ViewerWindow`` (``meshcat.Visualizer(window=...)``):
    every command is packed with ``umsgpack`` and stored in a scene tree with the
    semantics of Meshcat's ZMQ server (an object replaces the node's object and
    clears its properties, a transform replaces the transform, properties
    accumulate, the animation is stored at the root), and :meth:`get_scene`
    renders the same self-contained HTML as the server's ``static_html``.
    """

    web_url = None

    def __init__(self):
        import_meshcat()
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()

    def send(self, command) -> None:
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        data = command.lower()
        kind = data["type"]
        path = [p for p in data.get("path", "").split("/") if p]
        packed = umsgpack.packb(data)
        if kind == "set_transform":
            find_node(self.tree, path).transform = packed
        elif kind == "set_object":
            node = find_node(self.tree, path)
            node.object = packed
            node.properties = []
        elif kind == "set_property":
            find_node(self.tree, path).properties.append(packed)
        elif kind == "set_animation":
            find_node(self.tree, path).animation = packed
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
        elif kind == "capture_image":
            raise ConfigurationError("an offline Meshcat window cannot capture images")
        else:
            raise ConfigurationError(f"unknown Meshcat command {kind!r}")

    def commands(self) -> list[bytes]:
        """The packed commands of the scene, in the order the HTML replays them."""
        from meshcat.servers.tree import walk

        # The animations last (Meshcat's server sends the root's animation first): the
        # viewer binds an animation to the nodes it finds when it loads it, and a static
        # transform applied after that load would put back the static pose over the
        # animated one (until the player's next update; for good when it is paused).
        out, animations = [], []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                animations.append(node.animation)
        return out + animations

    def get_scene(self) -> str:
        """Self-contained HTML of the scene (as Meshcat's server ``get_scene``)."""
        return static_html(self.commands())

    def get_image(self, *args, **kwargs):
        raise ConfigurationError("an offline Meshcat window cannot capture images")

    def open(self):
        raise ConfigurationError("an offline Meshcat window has no URL to open")

    def wait(self) -> str:
        return "ok"

    def close(self) -> None:
        pass


def _viewer_js() -> str:
    import meshcat

    path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    return path.read_text(encoding="utf-8")


def _command_js(data: bytes) -> str:
    # Same encoding as meshcat.servers.zmqserver.create_command: an inline data: URL.
    b64 = base64.b64encode(data).decode("ascii")
    return f'\nfetch("data:application/octet-binary;base64,{b64}").then(res => res.arrayBuffer()),'


def static_html(commands: list[bytes], title: str = "MeshCat") -> str:
    """The self-contained HTML page that replays ``commands`` (packed Meshcat commands).

    The template of Meshcat's server (``get_scene``), with a title, except that the
    commands are applied in their order, once all are decoded: the server's page
    applies each one when its own ``fetch`` resolves, in whatever order the
    browser completes them. The global ``scene_loaded`` (a ``Promise``) resolves
    once every command has been applied.
    """
    return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{html_lib.escape(title)}</title></head>
<body>
<div id="meshcat-pane">
</div>
<script>
{_viewer_js()}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var scene_loaded = Promise.all([{"".join(_command_js(c) for c in commands)}
]).then(buffers => {{
    for (const buffer of buffers) viewer.handle_command_bytearray(new Uint8Array(buffer));
}});
</script>
<style>
body {{margin: 0; }}
#meshcat-pane {{
    width: 100vw;
    height: 100vh;
    overflow: hidden;
}}
</style>
<script id="embedded-json"></script>
</body>
</html>
"""


_SERVER_FETCH = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)')


def server_page_in_order(page: str) -> str:
    """A Meshcat server's static page (``Visualizer.static_html()``) re-rendered by
    :func:`static_html`: the same commands, the animations last, applied in order."""
    import umsgpack

    commands = [base64.b64decode(m) for m in _SERVER_FETCH.findall(page)]
    is_anim = [umsgpack.unpackb(c)["type"] == "set_animation" for c in commands]
    ordered = [c for c, a in zip(commands, is_anim) if not a]
    return static_html(ordered + [c for c, a in zip(commands, is_anim) if a])
