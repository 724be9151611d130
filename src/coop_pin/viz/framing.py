"""Where the playback looks: the scene's bounding box, a camera that frames it, a floor grid under it.

All positions are in the world frame (z up), metres. meshcat 0.3.2 holds its camera under
``/Cameras/default/rotated``, a frame turned +90 deg about x (three.js is y up), so a world
point ``(x, y, z)`` is ``(x, z, -y)`` there; its orbit controls look at the origin of that frame
unless a page script moves their target (the exported HTML does, see
:class:`~coop_pin.viz.window.OfflineWindow`).
"""

from __future__ import annotations

from dataclasses import dataclass

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin

from coop_pin.dynamics.system import CooperativeSystem

MESHCAT_FOV_DEG = 75.0        # meshcat 0.3.2's camera: THREE.PerspectiveCamera(75, aspect, 0.01, 100), vertical fov
DEFAULT_VIEW = np.array([0.75, -0.55, 0.45])  # front-right, above; used when the centre gives no direction
GRID_COLOR = 0x9A9A9A


@dataclass(frozen=True)
class Bounds:
    """Axis-aligned box in the world frame.

    Attributes
    ----------
    lower, upper : ndarray, shape (3,)
        Smallest and largest x, y, z, m.
    """

    lower: np.ndarray
    upper: np.ndarray

    @property
    def centre(self) -> np.ndarray:
        return 0.5 * (self.lower + self.upper)

    @property
    def radius(self) -> float:
        """Half the diagonal, m: the radius of a sphere about :attr:`centre` holding the box."""
        return float(0.5 * np.linalg.norm(self.upper - self.lower))


def scene_bounds(system: CooperativeSystem, geometry, q_samples, object_poses) -> Bounds:
    """Bounding box of every drawn mesh over the given configurations and of the object box.

    Parameters
    ----------
    geometry : list of pinocchio.GeometryModel
        What each arm draws (:func:`coop_pin.viz.scene.scene_geometry`), world-rooted.
    q_samples : sequence of list of ndarray
        Joint positions per arm (rad) for each configuration to include.
    object_poses : sequence of pinocchio.SE3
        ``wMo`` at which to include the corners of ``system.object.box``.
    """
    corners = [_box_corners(-0.5 * np.asarray(system.object.box), 0.5 * np.asarray(system.object.box), wMo)
               for wMo in object_poses]
    for i, (arm, gmodel) in enumerate(zip(system.arms, geometry)):
        local = [_local_aabb(g) for g in gmodel.geometryObjects]
        data, gdata = arm.model.createData(), gmodel.createData()
        for q in q_samples:
            pin.updateGeometryPlacements(arm.model, data, gmodel, gdata, np.asarray(q[i], dtype=float))
            corners += [_box_corners(lo, hi, oMg) for (lo, hi), oMg in zip(local, gdata.oMg)]
    points = np.vstack(corners)
    return Bounds(points.min(axis=0), points.max(axis=0))


def _local_aabb(g: pin.GeometryObject) -> tuple[np.ndarray, np.ndarray]:
    """Corners of a geometry's box in its own frame, scaled by its mesh scale, m."""
    g.geometry.computeLocalAABB()
    box = g.geometry.aabb_local
    return np.asarray(box.min_) * g.meshScale, np.asarray(box.max_) * g.meshScale


def _box_corners(lower, upper, wMb: pin.SE3) -> np.ndarray:
    """The 8 corners, shape (8, 3), of the box ``[lower, upper]`` of frame b, in the world."""
    grid = np.array(np.meshgrid(*zip(lower, upper), indexing="ij")).reshape(3, -1)
    return (wMb.rotation @ grid).T + wMb.translation


@dataclass(frozen=True)
class CameraView:
    """A camera that sees a whole :class:`Bounds`.

    Attributes
    ----------
    position, target : ndarray, shape (3,)
        Camera position and the point it looks at (the box centre), world frame, m.
    """

    position: np.ndarray
    target: np.ndarray


def frame_bounds(bounds: Bounds, fov_deg: float = MESHCAT_FOV_DEG, aspect: float = 4 / 3,
                 margin: float = 1.15) -> CameraView:
    """The nearest camera, looking at the box centre, whose view holds all 8 corners of ``bounds``.

    The view direction is the centre's own direction from the origin (so a viewer that looks
    at the origin, as meshcat's live viewer does, still has the centre in the middle), unless
    the centre is within ``radius / 4`` of the origin or within 30 deg of the vertical; then it
    is :data:`DEFAULT_VIEW`. ``fov_deg`` is the vertical field of view, ``aspect`` the smallest
    width / height of the window to fill (the view fits any wider window); ``margin`` widens
    the view to ``margin`` x the corners'. With ``u`` the view direction (from the centre to
    the camera), ``r``, ``s`` the screen's right and up, a corner at offset ``(a, b, e)`` along
    ``(r, s, u)`` is in view at distance ``d`` when ``|b| <= (d - e) tan(fov / 2) / margin`` and
    ``|a| <= (d - e) aspect tan(fov / 2) / margin``.
    """
    c, R = bounds.centre, max(bounds.radius, 0.05)
    n = np.linalg.norm(c)
    u = c / n if n > R / 4 and abs(c[2]) < np.cos(np.radians(30.0)) * n else DEFAULT_VIEW / np.linalg.norm(DEFAULT_VIEW)
    r = np.cross(-u, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    s = np.cross(r, -u)
    offsets = _box_corners(bounds.lower, bounds.upper, pin.SE3.Identity()) - c
    a, b, e = np.abs(offsets @ r), np.abs(offsets @ s), offsets @ u
    tan_v = np.tan(np.radians(fov_deg) / 2)
    distance = float(np.max(e + margin * np.maximum(a / aspect, b) / tan_v))
    return CameraView(c + distance * u, c)


def aim_camera(vis: meshcat.Visualizer, view: CameraView) -> None:
    """Put meshcat's default camera at ``view.position`` (see the module note on its frames)."""
    vis["/Cameras/default"].set_transform(np.eye(4))
    x, y, z = (float(v) for v in view.position)
    vis["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])


def draw_floor(vis: meshcat.Visualizer, bounds: Bounds, spacing: float = 0.25, border: float = 0.5) -> None:
    """Replace meshcat's grid by one at the scene's lowest point, over its footprint plus ``border`` (m).

    meshcat 0.3.2's own ``/Grid`` does not render in the floor plane in the exported page (seen
    in Chromium: it stands behind and above the robots), and it is centred on the origin.
    """
    vis["/Grid"].set_property("visible", False)
    lo = np.floor((bounds.lower[:2] - border) / spacing) * spacing
    hi = np.ceil((bounds.upper[:2] + border) / spacing) * spacing
    z = float(bounds.lower[2])
    segments = []
    for x in np.arange(lo[0], hi[0] + spacing / 2, spacing):
        segments += [[x, lo[1], z], [x, hi[1], z]]
    for y in np.arange(lo[1], hi[1] + spacing / 2, spacing):
        segments += [[lo[0], y, z], [hi[0], y, z]]
    vis["floor"].set_object(mg.LineSegments(mg.PointsGeometry(np.array(segments).T),
                                            mg.LineBasicMaterial(color=GRID_COLOR)))
