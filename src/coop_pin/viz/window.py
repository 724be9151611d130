"""A meshcat window without a server: records the scene and writes it as one HTML file.

``meshcat.Visualizer(window=OfflineWindow())`` accepts every drawing command (set_object,
set_transform, set_property, set_animation, delete) and keeps the resulting scene tree
exactly as meshcat's ZMQ server does (meshcat 0.3.2, ``servers/zmqserver.py``), so
:meth:`meshcat.Visualizer.static_html` returns a self-contained page (three.js and the
meshcat viewer inlined, every command a ``data:`` URL) with no process, socket or port.

One deliberate difference from meshcat's own ``static_html()``: the commands run one after
the other, animations last. meshcat's page fires them all at once, so an animation can bind
to a node's placeholder before ``set_object`` replaces it, and those meshes then never move
(seen with the Panda meshes: part of an arm frozen while the rest plays). When every command
has run, the page points the orbit controls at :attr:`OfflineWindow.orbit_target` (when set),
sets ``window.meshcatSceneLoaded = true`` and dispatches a ``meshcat-scene-loaded`` event on
``window``. :attr:`OfflineWindow.overlay` is HTML laid over the scene (the legend).
"""

from __future__ import annotations

import base64

import umsgpack
from meshcat.servers.tree import SceneTree, find_node, walk
from meshcat.servers.zmqserver import VIEWER_ROOT

from coop_pin.model.errors import InputError

HTML_TEMPLATE = """<!DOCTYPE html>
<html>
    <head> <meta charset=utf-8> <title>{title}</title> </head>
    <body>
        <div id="meshcat-pane">
        </div>
        {overlay}
        <script>
            {mainminjs}
        </script>
        <script>
            var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
            var commands = [
{commands}
            ];
            (async function () {{
                for (const url of commands) {{
                    const response = await fetch(url);
                    viewer.handle_command_bytearray(new Uint8Array(await response.arrayBuffer()));
                }}
                {after_load}
                window.meshcatSceneLoaded = true;
                window.dispatchEvent(new Event("meshcat-scene-loaded"));
            }})();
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


class OfflineWindow:
    """Stand-in for ``meshcat.visualizer.ViewerWindow`` that records instead of sending.

    Parameters
    ----------
    title : str
        ``<title>`` of the exported page.

    Attributes
    ----------
    orbit_target : array_like, shape (3,), optional
        World point (z up, m) the page's orbit controls turn about and look at; meshcat's
        default is the origin.
    overlay : str
        HTML placed over the scene (a legend); empty by default.
    """

    server_proc = None

    def __init__(self, title: str = "coop_pin"):
        self.title = title
        self.tree = SceneTree()
        self.orbit_target = None
        self.overlay = ""

    def send(self, command) -> None:
        """Apply one meshcat command (an object with ``lower()``) to the scene tree."""
        cmd = command.lower()
        data = umsgpack.packb(cmd)
        path = [p for p in cmd["path"].split("/") if p]
        kind = cmd["type"]
        if kind == "delete":
            self._delete(path)
            return
        node = find_node(self.tree, path)
        if kind == "set_object":
            node.object, node.properties = data, []
        elif kind == "set_transform":
            node.transform = data
        elif kind == "set_property":
            node.properties.append(data)
        elif kind == "set_animation":
            node.animation = data
        else:
            raise InputError("command", cmd, "a meshcat set_object, set_transform, set_property, "
                             "set_animation or delete command")

    def _delete(self, path: list[str]) -> None:
        if not path:
            self.tree = SceneTree()
            return
        parent = find_node(self.tree, path[:-1])
        parent.pop(path[-1], None)

    def get_scene(self) -> str:
        """The recorded scene as a self-contained HTML page (what ``static_html()`` returns).

        Objects, properties and transforms in tree order, then the animations.
        """
        nodes = list(walk(self.tree))
        blobs = [b for n in nodes for b in (n.object, *n.properties, n.transform) if b is not None]
        blobs += [n.animation for n in nodes if n.animation is not None]
        commands = ",\n".join(f'"data:application/octet-binary;base64,{base64.b64encode(b).decode()}"'
                               for b in blobs)
        with open(f"{VIEWER_ROOT}/main.min.js", encoding="utf-8") as f:
            mainminjs = f.read()
        return HTML_TEMPLATE.format(title=self.title, mainminjs=mainminjs, commands=commands, overlay=self.overlay,
                                    after_load=self._orbit_script())

    def _orbit_script(self) -> str:
        """JavaScript that moves the orbit target; the controls work in the camera's y-up frame."""
        if self.orbit_target is None:
            return ""
        x, y, z = (float(v) for v in self.orbit_target)
        return f"viewer.controls.target.set({x!r}, {z!r}, {-y!r}); viewer.controls.update(); viewer.set_dirty();"

    def get_image(self):
        """Not available: it needs a browser connected to a meshcat server (raises NotImplementedError)."""
        raise NotImplementedError("get_image() needs a browser connected to a meshcat server; an OfflineWindow "
                                  "has none")

    def wait(self):
        """Not available: it needs a browser connected to a meshcat server (raises NotImplementedError)."""
        raise NotImplementedError("wait() needs a browser connected to a meshcat server; an OfflineWindow has none")
