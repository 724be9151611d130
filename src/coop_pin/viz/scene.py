"""A CooperativeSystem drawn in meshcat: arm meshes, object box, wrench arrows, setpoint ghosts.

Node tree (under ``/meshcat/<root>``, all placements in the world frame, z up)::

    arm<i>/visuals/<geometry>     arm i's meshes (Pinocchio's MeshcatVisualizer), placed in the
                                  world by the arm's world-rooted model (the base is in it)
    object                        box of ``system.object.box`` at ``wMo``
    wrenches/arm<i>/total         force part of h_i (on EE i, at the EE origin, world axes)
    wrenches/arm<i>/internal      force part of h_i^int, when given (3.10)
    setpoints/<name>              ghost frame at a desired pose: triad, box outline and a faint fill

Drawing goes either to a live Visualizer or, through :meth:`SystemScene.record`, into one
keyframe of a ``meshcat.animation.Animation``.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation, AnimationFrameVisualizer
from pinocchio.visualize import MeshcatVisualizer

from coop_pin.dynamics.system import CooperativeSystem
from coop_pin.model.errors import InputError

_Y = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True)
class SceneStyle:
    """Colours (0xRRGGBB) and sizes of the drawn scene.

    Attributes
    ----------
    force_scale : float
        Arrow shaft length per newton, m/N.
    arrow_radius : float
        Shaft radius, m; the head is 2x wider and ``6 * arrow_radius`` long.
    """

    object_color: int = 0x2E86C1
    total_color: int = 0xE67E22
    internal_color: int = 0x8E44AD
    ghost_color: int = 0x27AE60
    ghost_opacity: float = 0.15
    force_scale: float = 0.02
    arrow_radius: float = 0.01


class SystemScene:
    """Meshcat scene of a :class:`~coop_pin.model.system.CooperativeSystem`.

    Parameters
    ----------
    system : CooperativeSystem
    vis : meshcat.Visualizer
        A live server's Visualizer or one on an :class:`~coop_pin.viz.window.OfflineWindow`.
    root : str
        Name of the scene's node under ``/meshcat``.
    style : SceneStyle

    Attributes
    ----------
    geometry : list of pinocchio.GeometryModel
        What each arm draws (:func:`scene_geometry`).
    """

    def __init__(self, system: CooperativeSystem, vis: meshcat.Visualizer, root: str = "coop_pin",
                 style: SceneStyle = SceneStyle()):
        self.system, self.root, self.style = system, root, style
        self._live = vis  # where objects are created; _vis is where placements go
        self._vis = vis
        self._arm_viz = []
        self.geometry = scene_geometry(system)
        for i, (arm, geom) in enumerate(zip(system.arms, self.geometry)):
            viz = MeshcatVisualizer(arm.model, None, geom)
            viz.initViewer(viewer=vis)
            viz.loadViewerModel(rootNodeName=f"{root}/arm{i}")
            self._arm_viz.append(viz)
        vis[f"{root}/object"].set_object(object_geometry(system.object),
                                         mg.MeshLambertMaterial(color=style.object_color))
        self._arrows: set[str] = set()
        self._setpoints: list[str] = []

    @property
    def vis(self) -> meshcat.Visualizer:
        """The Visualizer this scene was built on."""
        return self._live

    def add_setpoint(self, name: str, box=None) -> None:
        """Create ghost ``setpoints/<name>``: a triad, plus, for a ``box`` (m), its 12 edges and a faint fill.

        The outline keeps the ghost distinct from the solid object when the two overlap.
        """
        node = self._live[f"{self.root}/setpoints/{name}"]
        node["triad"].set_object(mg.triad(0.15))
        if box is not None:
            box = np.asarray(box, dtype=float)
            material = mg.MeshLambertMaterial(color=self.style.ghost_color, transparent=True,
                                              opacity=self.style.ghost_opacity)
            node["ghost"].set_object(mg.Box(box), material)
            node["outline"].set_object(mg.LineSegments(mg.PointsGeometry(box_edges(box).T),
                                                       mg.LineBasicMaterial(color=self.style.ghost_color)))
        self._setpoints.append(name)

    def display(self, q, object_pose: pin.SE3 | None = None, wrenches=None, internal=None, setpoints=None):
        """Place everything for one state.

        Parameters
        ----------
        q : list of ndarray (7,)
            Joint positions per arm, rad.
        object_pose : pinocchio.SE3, optional
            ``wMo``; defaults to the pose implied by arm 1 (``system.object_pose(q)``).
        wrenches, internal : ndarray, shape (N, 6), optional
            Total ``h_i`` and internal ``h_i^int`` wrenches on the EEs, world axes, [f; t]
            (N, N m); their forces are drawn as arrows from the EE origins.
        setpoints : dict of str -> pinocchio.SE3, optional
            Poses of ghosts created by :meth:`add_setpoint`.
        """
        forces = self._check_state(q, {"total": wrenches, "internal": internal}, setpoints or {})
        for viz, qi in zip(self._arm_viz, q):
            viz.display(np.asarray(qi, dtype=float))
        wMo = self.system.object_pose(q) if object_pose is None else object_pose
        self._vis[f"{self.root}/object"].set_transform(wMo.homogeneous)
        origins = [arm.ee_pose(qi).translation for arm, qi in zip(self.system.arms, q)]
        for kind, h in forces.items():
            self._draw_forces(kind, origins, h)
        for name, pose in (setpoints or {}).items():
            self._vis[f"{self.root}/setpoints/{name}"].set_transform(pose.homogeneous)

    def _check_state(self, q, wrenches: dict, setpoints: dict) -> dict:
        """Validate a state before drawing anything; the given wrench arrays, shape (N, 6)."""
        N = self.system.N
        if len(q) != N:
            raise InputError("q", len(q), f"{N} joint vectors (one per arm)")
        forces = {kind: np.asarray(h, dtype=float) for kind, h in wrenches.items() if h is not None}
        for kind, h in forces.items():
            if h.shape != (N, 6):
                name = "wrenches" if kind == "total" else kind
                raise InputError(name, h.shape, f"shape ({N}, 6), one [f; t] per arm")
        unknown = [name for name in setpoints if name not in self._setpoints]
        if unknown:
            raise InputError("setpoints", unknown[0], f"a setpoint added with add_setpoint(): one of {self._setpoints}")
        return forces

    def record(self, animation: Animation, frame: float, q, **state) -> None:
        """Like :meth:`display`, but into keyframe ``frame`` of ``animation``."""
        with self._drawing_into(animation.at_frame(self._live, frame)):
            self.display(q, **state)

    @contextlib.contextmanager
    def _drawing_into(self, target):
        saved = self._vis
        self._vis = target
        for viz in self._arm_viz:
            viz.viewer = target
        try:
            yield
        finally:
            self._vis = saved
            for viz in self._arm_viz:
                viz.viewer = saved

    def _draw_forces(self, kind: str, origins, h: np.ndarray) -> None:
        color = self.style.total_color if kind == "total" else self.style.internal_color
        for i, (p, f) in enumerate(zip(origins, h[:, :3])):
            path = f"{self.root}/wrenches/arm{i}/{kind}"
            if path not in self._arrows:
                self._create_arrow(path, color)
            self._place_arrow(self._vis[path], p, f * self.style.force_scale)

    def _create_arrow(self, path: str, color: int) -> None:
        """Shaft: unit cylinder along local y from 0 to 1 (scaled per state); head: a cone."""
        r = self.style.arrow_radius
        material = mg.MeshLambertMaterial(color=color)
        node = self._live[path]
        node["shaft/body"].set_object(mg.Cylinder(1.0, r), material)
        node["shaft/body"].set_transform(_translation_y(0.5))
        node["head/body"].set_object(mg.Cylinder(6 * r, radiusTop=0.0, radiusBottom=2 * r), material)
        node["head/body"].set_transform(_translation_y(3 * r))
        self._arrows.add(path)

    def _place_arrow(self, node, origin, vector) -> None:
        """Arrow from ``origin`` along ``vector`` (m, world); a zero vector shrinks it to a point."""
        length = float(np.linalg.norm(vector))
        wRa = np.eye(3) if length < 1e-12 else pin.Quaternion.FromTwoVectors(_Y, vector / length).matrix()
        node.set_transform(pin.SE3(wRa, np.asarray(origin, dtype=float)).homogeneous)
        head = min(1.0, length / (12 * self.style.arrow_radius))
        _set_vector(node["shaft"], "scale", [1.0, max(length, 1e-9), 1.0])
        _set_vector(node["head"], "position", [0.0, length, 0.0])
        _set_vector(node["head"], "scale", [max(head, 1e-9)] * 3)


def scene_geometry(system: CooperativeSystem) -> list[pin.GeometryModel]:
    """Each arm's visual geometry, with what another arm of the same robot already shows removed.

    Arms cut from one URDF (Baxter's left and right arm) carry the rest of the robot as
    geometry fixed to the universe: torso, head, pedestal, and the *other* arm frozen at its
    neutral pose. A universe-fixed geometry of arm i is dropped when an earlier arm already
    draws it at the same world placement, or when it is a moving link of another arm of the
    same robot (two arms are the same robot when they share a universe-fixed geometry at the
    same world placement). Each geometry of a physical robot is thus drawn exactly once.

    Returns
    -------
    list of pinocchio.GeometryModel
        One per arm, placements as in ``arm.visual_model()`` (world-rooted).
    """
    models = [arm.visual_model() for arm in system.arms]
    fixed = [_world_fixed(m) for m in models]
    moving = [{(g.name, g.meshPath) for g in m.geometryObjects if g.parentJoint != 0} for m in models]
    out = []
    for i, model in enumerate(models):
        same_robot = [j for j in range(len(models)) if j != i and _overlap(fixed[i], fixed[j])]
        kept = pin.GeometryModel()
        for g in model.geometryObjects:
            key = (g.name, g.meshPath)
            if g.parentJoint == 0 and (
                any(key in moving[j] for j in same_robot)
                or any(j < i and _overlap({key: fixed[i][key]}, fixed[j]) for j in same_robot)
            ):
                continue
            kept.addGeometryObject(g)
        out.append(kept)
    return out


def object_geometry(obj):
    """What the object draws, in its frame {o}: its mesh (vertices moved by ``oMm``), else its box."""
    if obj.mesh is None:
        return mg.Box(np.asarray(obj.box, dtype=float))
    return mg.TriangularMeshGeometry(obj.mesh.vertices_in_object(), obj.mesh.faces)


def box_edges(size) -> np.ndarray:
    """The 12 edges of a box of ``size`` (3,) m centred at the origin: 24 end points, shape (24, 3)."""
    half = 0.5 * np.asarray(size, dtype=float)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    pairs = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]
    return np.array([corners[k] for pair in pairs for k in pair])


def _world_fixed(model: pin.GeometryModel) -> dict[tuple[str, str], pin.SE3]:
    """World placements of the universe-fixed geometries of a world-rooted geometry model."""
    return {(g.name, g.meshPath): g.placement for g in model.geometryObjects if g.parentJoint == 0}


def _overlap(a: dict, b: dict, tol: float = 1e-9) -> bool:
    """Whether ``a`` and ``b`` share a key at the same placement (absolute tolerance, m and rad)."""
    return any(key in b and np.linalg.norm(pin.log6(b[key].actInv(M)).vector) < tol for key, M in a.items())


def _translation_y(y: float) -> np.ndarray:
    T = np.eye(4)
    T[1, 3] = y
    return T


def _set_vector(node, key: str, value) -> None:
    """``set_property`` on a live node or as a vector3 track of an animation keyframe."""
    if isinstance(node, AnimationFrameVisualizer):
        node.set_property(key, "vector3", list(value))
    else:
        node.set_property(key, list(value))
