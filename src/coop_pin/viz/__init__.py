"""Meshcat playback of cooperative systems: live on a local server, or as one HTML file.

- :class:`SystemScene` draws a CooperativeSystem (arm meshes, object, wrench arrows, ghosts).
- :func:`export_html` writes a self-contained HTML animation of a trajectory, no server.
- :func:`play_live` plays a trajectory in a live viewer; :class:`MeshcatServer` is a
  meshcat server on 127.0.0.1 that is always shut down.
- :func:`kinematic_trajectory` makes a Trajectory-like record from object poses by IK.
"""

import warnings

with warnings.catch_warnings():  # meshcat 0.3.2 imports pyzmq's deprecated zmq.eventloop.ioloop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat  # noqa: F401

from coop_pin.viz.playback import Ghost, HtmlExport, Playback, build_scene, export_html, kinematic_trajectory, play_live
from coop_pin.viz.scene import SceneStyle, SystemScene, scene_geometry
from coop_pin.viz.server import MeshcatServer, visualizer
from coop_pin.viz.window import OfflineWindow

__all__ = [
    "Ghost", "HtmlExport", "Playback", "build_scene", "export_html", "kinematic_trajectory", "play_live",
    "SceneStyle", "SystemScene", "scene_geometry", "MeshcatServer", "visualizer",
    "OfflineWindow",
]
