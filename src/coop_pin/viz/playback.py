"""Play a simulated trajectory back: live in meshcat, or as one self-contained HTML file.

Any Trajectory-like record works (a :class:`coop_pin.sim.trajectory.Trajectory`, from a file by
:meth:`Trajectory.load <coop_pin.sim.trajectory.Trajectory.load>`, the one reader of trajectory
files, or :func:`kinematic_trajectory`'s record): ``t`` (T,) s, ``q`` (T, N, n) rad,
``object_pose`` (T, 7) ``wMo`` as xyz + quaternion (x, y, z, w), and optionally ``wrenches``
(T, N, 6) h_i on EE i, world axes, [f; t].
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import meshcat
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation

from coop_pin.dynamics.system import CooperativeSystem
from coop_pin.model.errors import InputError
from coop_pin.model.files import atomic_write
from coop_pin.model.progress import progress_bar
from coop_pin.sim.integrators import check_dt
from coop_pin.viz.framing import Bounds, CameraView, aim_camera, draw_floor, frame_bounds, scene_bounds
from coop_pin.viz.legend import legend_html
from coop_pin.viz.scene import SceneStyle, SystemScene
from coop_pin.viz.server import visualizer
from coop_pin.viz.window import OfflineWindow


@dataclass
class Ghost:
    """Desired poses drawn as a ghost frame.

    Attributes
    ----------
    poses : ndarray, shape (T, 7)
        xyz + quaternion (x, y, z, w) per sample, world frame.
    box : array_like, shape (3,), optional
        Size of a translucent box drawn at the pose, m.
    """

    poses: np.ndarray
    box: np.ndarray | None = None


@dataclass
class Playback:
    """A Trajectory-like record checked against a system (shapes, times, unit quaternions).

    Attributes
    ----------
    t : ndarray, shape (T,)                       s, strictly increasing
    q : ndarray, shape (T, N, n)                  rad (arm i uses its first nq_i entries)
    object_pose : ndarray, shape (T, 7)           wMo, xyz + quaternion (x, y, z, w)
    wrenches, internal : ndarray (T, N, 6) or None  total / internal EE wrenches, world axes
    ghosts : dict of str -> Ghost
    """

    t: np.ndarray
    q: np.ndarray
    object_pose: np.ndarray
    wrenches: np.ndarray | None = None
    internal: np.ndarray | None = None
    ghosts: dict = field(default_factory=dict)

    @classmethod
    def of(cls, system: CooperativeSystem, traj, internal=None, ghosts=None) -> Playback:
        """Check ``traj`` (attributes t, q, object_pose, optional wrenches) against ``system``.

        Raises
        ------
        InputError
            ``name`` = ``"t"`` (not 1-D, empty, not finite or not strictly increasing), the array
            of the wrong shape (``"q"``, ``"object_pose"``, ``"wrenches"``, ``"internal"``,
            ``"ghosts[...].poses"``) or ``"object_pose[k]"`` (not a unit quaternion).
        """
        t = np.asarray(traj.t, dtype=float)
        if t.ndim != 1 or t.size < 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise InputError("t", traj.t, "a 1-D array of at least 1 strictly increasing finite time (s)")
        T, N = t.size, system.N
        n = max(arm.nq for arm in system.arms)
        q = _shaped("q", traj.q, (T, N, n))
        pose = _shaped("object_pose", traj.object_pose, (T, 7))
        norms = np.linalg.norm(pose[:, 3:], axis=1)
        if np.any(np.abs(norms - 1.0) > 1e-6):
            k = int(np.argmax(np.abs(norms - 1.0)))
            raise InputError(f"object_pose[{k}]", pose[k], "xyz + a unit quaternion (x, y, z, w), "
                                                          f"not one of norm {norms[k]:.3g}")
        wrenches = getattr(traj, "wrenches", None)
        wrenches = None if wrenches is None else _shaped("wrenches", wrenches, (T, N, 6))
        internal = None if internal is None else _shaped("internal", internal, (T, N, 6))
        ghosts = {name: Ghost(_shaped(f"ghosts[{name!r}].poses", g.poses, (T, 7)), g.box)
                  for name, g in (ghosts or {}).items()}
        return cls(t, q, pose, wrenches, internal, ghosts)

    def __len__(self) -> int:
        return self.t.size

    def state(self, system: CooperativeSystem, k: int) -> dict:
        """Keyword arguments of :meth:`SystemScene.display` for sample ``k``."""
        return {
            "q": [self.q[k, i, :arm.nq] for i, arm in enumerate(system.arms)],
            "object_pose": pin.XYZQUATToSE3(self.object_pose[k]),
            "wrenches": None if self.wrenches is None else self.wrenches[k],
            "internal": None if self.internal is None else self.internal[k],
            "setpoints": {name: pin.XYZQUATToSE3(g.poses[k]) for name, g in self.ghosts.items()},
        }


@dataclass
class HtmlExport:
    """Result of :func:`export_html`.

    Attributes
    ----------
    path : Path
    frames : int          keyframes in the animation (one per sample)
    duration_s : float    playback duration, s (simulated duration / speed)
    size_bytes : int
    view : CameraView     where the page's camera starts and what it orbits about (world, m)
    """

    path: Path
    frames: int
    duration_s: float
    size_bytes: int
    view: CameraView


def build_scene(system: CooperativeSystem, vis: meshcat.Visualizer, playback: Playback,
                style: SceneStyle = SceneStyle()) -> tuple[SystemScene, CameraView]:
    """A :class:`SystemScene` with the playback's ghosts, showing its first sample, framed.

    The camera frames the bounding box of the whole playback (:func:`playback_bounds`), and
    the floor grid lies at its lowest point.

    Returns
    -------
    (SystemScene, CameraView)
        The scene and where its camera was put (world frame, m).
    """
    scene = SystemScene(system, vis, style=style)
    for name, ghost in playback.ghosts.items():
        scene.add_setpoint(name, ghost.box)
    scene.display(**playback.state(system, 0))
    bounds = playback_bounds(system, scene, playback)
    view = frame_bounds(bounds)
    aim_camera(vis, view)
    draw_floor(vis, bounds)
    return scene, view


def playback_bounds(system: CooperativeSystem, scene: SystemScene, playback: Playback, samples: int = 11) -> Bounds:
    """World bounding box of the drawn meshes at ``samples`` evenly spaced samples and of the object
    box (and ghost boxes) at every sample, m."""
    ks = np.unique(np.linspace(0, len(playback) - 1, min(samples, len(playback))).round().astype(int))
    qs = [playback.state(system, k)["q"] for k in ks]
    poses = [pin.XYZQUATToSE3(p) for p in playback.object_pose]
    poses += [pin.XYZQUATToSE3(p) for g in playback.ghosts.values() if g.box is not None for p in g.poses]
    return scene_bounds(system, scene.geometry, qs, poses)


def export_html(system: CooperativeSystem, traj, path, speed: float = 1.0, internal=None, ghosts=None,
                style: SceneStyle = SceneStyle(), progress: bool | None = None) -> HtmlExport:
    """Write a self-contained HTML animation of ``traj`` (no server; opens offline).

    One keyframe per sample at time ``(t_k - t_0) / speed``; the page autoplays once and
    stays on the last sample. The camera frames the whole playback and orbits about its
    centre; a legend names the object, the arrow colours (with their scale) and the ghosts.
    The file is written atomically (temporary file, ``os.replace``).
    A two-Panda scene is about 30 MB (the meshes are inlined).

    Parameters
    ----------
    traj : Trajectory-like
        ``t`` (T,), ``q`` (T, N, n), ``object_pose`` (T, 7), optional ``wrenches`` (T, N, 6).
    path : str or Path
        Output ``.html``.
    speed : float
        Playback speed factor (1 = real time).
    internal : ndarray, shape (T, N, 6), optional
        Internal EE wrenches, drawn as a second set of force arrows.
    ghosts : dict of str -> Ghost, optional
        Desired poses drawn as translucent ghost frames.
    style : SceneStyle
    progress : bool or None
        A progress bar over the frames on stderr (None: on a terminal only).
    """
    speed = _check_speed(speed)
    playback = Playback.of(system, traj, internal, ghosts)
    window = OfflineWindow(title=f"coop_pin: {system.name}")
    vis = meshcat.Visualizer(window=window)
    scene, view = build_scene(system, vis, playback, style)
    window.orbit_target = view.target
    window.overlay = legend_html(style, system.name, wrenches=playback.wrenches is not None,
                                 internal=playback.internal is not None, ghosts=bool(playback.ghosts))
    fps, frames = _keyframe_times(playback.t, speed)
    animation = Animation(default_framerate=fps)
    with progress_bar(len(frames), "html", "frame", progress) as bar:
        for k, frame in enumerate(frames):
            scene.record(animation, frame, **playback.state(system, k))
            bar.update()
    vis.set_animation(animation, play=True, repetitions=1)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    html = vis.static_html()
    path = atomic_write(path, lambda f: f.write(html), binary=False, shared=True)
    duration = float(frames[-1] / fps)
    return HtmlExport(path, len(frames), duration, path.stat().st_size, view)


def play_live(system: CooperativeSystem, traj, vis: meshcat.Visualizer | None = None, speed: float = 1.0,
              rate_hz: float = 30.0, internal=None, ghosts=None, style: SceneStyle = SceneStyle(),
              on_ready=None) -> int:
    """Play ``traj`` in a live meshcat viewer at ``speed`` x real time, at most ``rate_hz`` frames/s.

    Parameters
    ----------
    vis : meshcat.Visualizer, optional
        Reused (and left running) when given; otherwise a local server is started on
        127.0.0.1 and shut down on return.
    on_ready : callable ``on_ready(scene) -> bool``, optional
        Called after the scene is built and before each replay (e.g. to wait for the user);
        playback repeats while it returns True. Default: play once.

    Returns
    -------
    int
        Number of frames displayed.
    """
    speed = _check_speed(speed)
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise InputError("rate_hz", rate_hz, "a positive finite frame rate (1/s)")
    playback = Playback.of(system, traj, internal, ghosts)
    shown = 0
    with visualizer(vis) as v:
        scene, _ = build_scene(system, v, playback, style)
        while on_ready is None or on_ready(scene):
            shown += _replay(system, scene, playback, speed, rate_hz)
            if on_ready is None:
                break
    return shown


def _replay(system, scene: SystemScene, playback: Playback, speed: float, rate_hz: float) -> int:
    wall = (playback.t - playback.t[0]) / speed
    indices = replay_indices(wall, rate_hz)
    start = time.perf_counter()
    for k in indices:
        delay = wall[k] - (time.perf_counter() - start)
        if delay > 0:
            time.sleep(delay)
        scene.display(**playback.state(system, k))
    return indices.size


def replay_indices(wall: np.ndarray, rate_hz: float) -> np.ndarray:
    """Samples to show for wall-clock times ``wall`` (s, increasing) at most ``rate_hz`` per second.

    The first sample at or after each tick ``j / rate_hz``, always ending on the last sample.
    """
    ticks = np.arange(0.0, wall[-1], 1.0 / rate_hz)
    chosen = np.minimum(np.searchsorted(wall, ticks + wall[0]), wall.size - 1)
    return np.unique(np.append(chosen, wall.size - 1))


def kinematic_trajectory(system: CooperativeSystem, object_poses, dt: float):
    """A Trajectory-like record that moves the object through ``object_poses`` by IK alone.

    Each sample closes the chain (:meth:`CooperativeSystem.close_chain`, warm-started from the
    previous sample) for ``wMo = object_poses[k]``: kinematics only, no dynamics, no wrenches.

    Parameters
    ----------
    object_poses : sequence of pinocchio.SE3
        ``wMo`` per sample, world frame.
    dt : float
        Sample spacing, s.

    Returns
    -------
    record with ``t`` (T,), ``q`` (T, N, n), ``object_pose`` (T, 7 xyz + quaternion xyzw)
    """
    dt = check_dt(dt)
    n = max(arm.nq for arm in system.arms)
    guess, q = system.q0, np.zeros((len(object_poses), system.N, n))
    for k, wMo in enumerate(object_poses):
        guess = system.close_chain(guess, wMo)
        for i, qi in enumerate(guess):
            q[k, i, :qi.size] = qi
    poses = np.array([pin.SE3ToXYZQUAT(wMo) for wMo in object_poses])
    return _Record(t=dt * np.arange(len(object_poses)), q=q, object_pose=poses, meta={"system": system.name})


@dataclass
class _Record:
    """:func:`kinematic_trajectory`'s record (no dynamics, so no wrenches)."""

    t: np.ndarray
    q: np.ndarray
    object_pose: np.ndarray
    meta: dict = field(default_factory=dict)


def _shaped(name: str, value, expected: tuple) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != expected:
        raise InputError(name, value, f"shape {expected}, not {a.shape}")
    return a


def _check_speed(speed) -> float:
    if not (isinstance(speed, (int, float)) and np.isfinite(speed) and speed > 0):
        raise InputError("speed", speed, "a positive finite playback factor")
    return float(speed)


def _keyframe_times(t: np.ndarray, speed: float) -> tuple[float, np.ndarray]:
    """``(fps, frames)``: frame numbers ``(t_k - t_0) / dt`` with dt the median step, fps = speed / dt."""
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    return speed / dt, (t - t[0]) / dt
