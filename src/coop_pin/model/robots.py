"""Where example-robot-data lives, and the registry of real 7-DoF arms it ships.

example-robot-data 6 installs URDFs and meshes under ``<site-packages>/cmeel.prefix/share``
and no Python loader; this module finds them through the installed distribution's metadata,
so no path is hard-coded. Each registered arm is reduced to its 7 arm joints (every other
joint locked at its neutral value) and re-rooted at its mount, so that the model's universe
frame is the arm's base frame {i_} of the thesis.
"""

from __future__ import annotations

import importlib.metadata
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import pinocchio as pin

UNKNOWN_ROBOT = "unknown robot {name!r}; known robots: {known}"
UNKNOWN_JOINT = "joint {joint!r} is not in {urdf}; its joints are: {known}"


@dataclass(frozen=True)
class RobotSpec:
    """A 7-DoF arm inside an example-robot-data URDF.

    Attributes
    ----------
    urdf : str
        Path relative to ``example-robot-data/robots``.
    arm_joints : tuple of str
        The arm's joints, root to tip; every other joint is locked at neutral.
    ee_frame : str
        Default end-effector frame.
    mount_frame : str or None
        Frame that becomes the arm's base (e.g. Baxter's ``left_arm_mount``); None keeps the
        URDF root.
    """

    urdf: str
    arm_joints: tuple[str, ...]
    ee_frame: str
    mount_frame: str | None = None


def _baxter(side: str) -> RobotSpec:
    joints = tuple(f"{side}_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2"))
    return RobotSpec("baxter_description/urdf/baxter.urdf", joints, f"{side}_gripper", f"{side}_arm_mount")


ROBOTS: dict[str, RobotSpec] = {
    "panda": RobotSpec(
        "panda_description/urdf/panda.urdf", tuple(f"panda_joint{i}" for i in range(1, 8)), "panda_hand_tcp"
    ),
    "xarm7": RobotSpec("xarm_description/urdf/xarm7.urdf", tuple(f"joint{i}" for i in range(1, 8)), "link_eef"),
    "baxter_left": _baxter("left"),
    "baxter_right": _baxter("right"),
}


@lru_cache(maxsize=1)
def share_dir() -> Path:
    """``<site-packages>/cmeel.prefix/share``: the package directory meshes resolve against."""
    dist = importlib.metadata.distribution("example-robot-data")
    share = Path(dist.locate_file("cmeel.prefix/share"))
    if not (share / "example-robot-data" / "robots").is_dir():
        raise FileNotFoundError(f"example-robot-data is installed but {share}/example-robot-data/robots is missing")
    return share


def spec(name: str) -> RobotSpec:
    """The registry entry of ``name``; an unknown name raises KeyError listing the known ones."""
    if name not in ROBOTS:
        raise KeyError(UNKNOWN_ROBOT.format(name=name, known=", ".join(sorted(ROBOTS))))
    return ROBOTS[name]


def urdf_path(name: str) -> Path:
    """Absolute path of the URDF of registered robot ``name``."""
    return share_dir() / "example-robot-data" / "robots" / spec(name).urdf


@dataclass
class ArmModel:
    """A reduced, re-rooted arm model as loaded from a URDF.

    Attributes
    ----------
    model : pinocchio.Model
        Only the arm joints; universe frame = arm base (mount) frame.
    visual_model : pinocchio.GeometryModel or None
        Visual geometry of the same reduced model (meshes resolved), when asked for.
    urdf_M_base : pinocchio.SE3
        Placement of the arm base (mount) in the URDF root frame.
    """

    model: pin.Model
    visual_model: pin.GeometryModel | None
    urdf_M_base: pin.SE3


def load_arm_model(
    urdf: str | Path, arm_joints, mount_frame: str | None = None, with_visuals: bool = False
) -> ArmModel:
    """Load ``urdf``, lock every joint not in ``arm_joints`` at neutral, re-root at ``mount_frame``.

    Raises
    ------
    ValueError
        If a name in ``arm_joints`` or ``mount_frame`` is not in the URDF.
    """
    urdf = str(urdf)
    full = pin.buildModelFromUrdf(urdf)
    missing = [j for j in arm_joints if not full.existJointName(j)]
    if missing:
        raise ValueError(UNKNOWN_JOINT.format(joint=missing[0], urdf=urdf, known=list(full.names)[1:]))
    locked = [i for i in range(1, full.njoints) if full.names[i] not in arm_joints]
    visual = None
    if with_visuals:
        geom = pin.buildGeomFromUrdf(full, urdf, pin.GeometryType.VISUAL, package_dirs=[str(share_dir())])
        model, visual = pin.buildReducedModel(full, geom, locked, pin.neutral(full))
    else:
        model = pin.buildReducedModel(full, locked, pin.neutral(full))
    urdf_M_base = pin.SE3.Identity()
    if mount_frame is not None:
        if not model.existFrame(mount_frame):
            raise ValueError(f"mount frame {mount_frame!r} is not in {urdf}")
        urdf_M_base = _frame_in_universe(model, mount_frame)
        _reroot(model, visual, urdf_M_base.inverse())
    return ArmModel(model, visual, urdf_M_base)


def _frame_in_universe(model: pin.Model, frame: str) -> pin.SE3:
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    return data.oMf[model.getFrameId(frame)].copy()


def _reroot(model: pin.Model, visual: pin.GeometryModel | None, base_M_urdf: pin.SE3) -> None:
    """Express everything attached to the universe in the new base frame, in place."""
    for j in range(1, model.njoints):
        if model.parents[j] == 0:
            model.jointPlacements[j] = base_M_urdf * model.jointPlacements[j]
    for f in model.frames:
        if f.parentJoint == 0:
            f.placement = base_M_urdf * f.placement
    if visual is not None:
        for g in visual.geometryObjects:
            if g.parentJoint == 0:
                g.placement = base_M_urdf * g.placement


def load_robot(name: str, with_visuals: bool = False) -> ArmModel:
    """Load registered arm ``name`` (see :data:`ROBOTS`)."""
    s = spec(name)
    return load_arm_model(urdf_path(name), s.arm_joints, s.mount_frame, with_visuals)


def mount_placement(name: str) -> pin.SE3:
    """Placement of registered arm ``name``'s base (mount) in its URDF root frame, ``urdfMbase``."""
    return pin.SE3(_mount_placement(name))


@lru_cache(maxsize=None)
def _mount_placement(name: str) -> pin.SE3:
    return load_robot(name).urdf_M_base


def describe() -> list[tuple[str, int, str, str]]:
    """``(name, nv, ee_frame, urdf)`` for each registered arm."""
    out = []
    for name, s in sorted(ROBOTS.items()):
        out.append((name, len(s.arm_joints), s.ee_frame, s.urdf))
    return out
