"""Scenario files (``robots/*.toml``) -> a closed chain (:class:`~coop_pin.model.system.ClosedChain` or a subclass).

Schema (every error names the file and the key)::

    name = "dual_panda_beam"
    gravity = [0.0, 0.0, -9.81]              # optional, world axes, m/s^2
    [object]
    mass = 1.75                              # kg, > 0
    inertia = [0.055, 0.0001, 0.055]         # principal moments or a 3x3 list, kg m^2, COM
    box = [0.015, 1.0, 0.015]                # display size, m
    pose = { xyz = [0.5, 0.0, 0.5], rpy = [0.0, 0.0, 0.0] }   # initial wMo
    [[arms]]
    robot = "panda"                          # a name of coop_pin.model.robots.ROBOTS (6 or 7 joints)
    base = { xyz = [...], rpy = [...] }      # arm base (mount) in world, or instead:
    urdf_base = { xyz = [...], rpy = [...] } #   the URDF root in world (e.g. Baxter's pelvis)
    grasp = { xyz = [...], rpy = [...] }     # oMee: EE frame in the object frame
    ee_frame = "panda_hand"                  # optional
    q0 = [nv numbers]                        # optional IK initial guess, one per arm joint, rad

Loading closes the kinematic chain (IK for every arm), so an unreachable grasp is reported
here, not later in a simulation. Arms may have different joint counts (``panda_ur5_beam.toml``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from coop_pin.model import robots
from coop_pin.model.arm import Arm
from coop_pin.model.errors import InputError, ScenarioError, UnreachableGraspError
from coop_pin.model.spatial import se3_from_xyz_rpy
from coop_pin.model.system import ClosedChain, RigidObject

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def read_scenario(path, system_type=ClosedChain):
    """Read a scenario TOML file, build its arms and object, and close the chain.

    ``coop_pin.load_scenario`` calls this with ``system_type`` =
    :class:`coop_pin.dynamics.CooperativeSystem`.

    Returns
    -------
    system_type
        With ``object_pose0`` (initial ``wMo``) and ``q0`` (closed joint configurations).

    Raises
    ------
    ScenarioError
        For a missing key, unknown robot, wrong length of q0, non-positive mass, an inertia
        that is not positive definite or violates the triangle inequality, or an
        unreachable grasp.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"scenario file {path} does not exist")
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(path, "<file>", f"not valid TOML: {e}") from None
    reader = _Reader(path)
    obj_doc = reader.get(doc, "object", dict)
    obj = _object(reader, obj_doc)
    gravity = reader.vector(doc, "gravity", 3, default=(0.0, 0.0, -9.81))
    arms_doc = reader.get(doc, "arms", list)
    if not arms_doc:
        raise ScenarioError(path, "arms", "expected at least one [[arms]] table")
    arms, grasps, guesses = zip(*(_arm(reader, a, i, gravity) for i, a in enumerate(arms_doc)))
    system = system_type(list(arms), obj, list(grasps), name=doc.get("name", path.stem), gravity=gravity)
    system.object_pose0 = reader.pose(obj_doc, "object.pose")
    try:
        system.q0 = system.close_chain(list(guesses))
    except UnreachableGraspError as e:
        raise ScenarioError(path, f"arms[{e.index}].grasp", str(e)) from None
    return system


class _Reader:
    """Typed access to a parsed TOML document, raising ScenarioError with the key path."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, key: str, message: str, value=None):
        raise ScenarioError(self.path, key, message, value)

    def get(self, table: dict, key: str, kind, default=None, prefix=""):
        name = prefix + key
        if key not in table:
            if default is not None:
                return default
            self.fail(name, "missing key")
        value = table[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind):
            self.fail(name, f"expected {kind.__name__}, got {type(value).__name__} {value!r}", value)
        return value

    def vector(self, table: dict, key: str, n: int, default=None, prefix="") -> np.ndarray:
        value = self.get(table, key, list, default=list(default) if default is not None else None, prefix=prefix)
        if len(value) != n or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
            self.fail(prefix + key, f"expected a list of {n} numbers, got {value!r}", value)
        return np.array(value, dtype=float)

    def pose(self, table: dict, dotted: str):
        prefix, key = dotted.rsplit(".", 1)
        pose = self.get(table, key, dict, prefix=prefix + ".")
        xyz = self.vector(pose, "xyz", 3, prefix=dotted + ".")
        rpy = self.vector(pose, "rpy", 3, default=(0.0, 0.0, 0.0), prefix=dotted + ".")
        return se3_from_xyz_rpy(xyz, rpy)


def _object(reader: _Reader, doc: dict) -> RigidObject:
    mass = reader.get(doc, "mass", float, prefix="object.")
    if not mass > 0.0:
        reader.fail("object.mass", f"must be > 0 kg, got {mass}", mass)
    raw = reader.get(doc, "inertia", list, prefix="object.")
    inertia = _inertia(reader, raw)
    box = reader.vector(doc, "box", 3, default=(0.1, 0.1, 0.1), prefix="object.")
    return RigidObject(mass, inertia, box)


def _inertia(reader: _Reader, raw) -> np.ndarray:
    key = "object.inertia"
    try:
        I = np.array(raw, dtype=float)
    except (TypeError, ValueError):
        reader.fail(key, f"expected 3 principal moments or a 3x3 list, got {raw!r}", raw)
    if I.shape == (3,):
        I = np.diag(I)
    if I.shape != (3, 3):
        reader.fail(key, f"expected 3 principal moments or a 3x3 list, got shape {I.shape}", raw)
    if not np.allclose(I, I.T):
        reader.fail(key, f"inertia must be symmetric, got {I.tolist()}", raw)
    ev = np.linalg.eigvalsh(I)
    if ev[0] <= 0.0:
        reader.fail(key, f"inertia must be positive definite, eigenvalues {ev.tolist()}", raw)
    if ev[0] + ev[1] < ev[2] * (1 - 1e-12):
        reader.fail(key, f"principal moments {ev.tolist()} violate the triangle inequality I1 + I2 >= I3", raw)
    return I


def _arm(reader: _Reader, doc: dict, i: int, gravity):
    p = f"arms[{i}]."
    name = reader.get(doc, "robot", str, prefix=p)
    try:
        spec = robots.spec(name)
    except InputError as e:
        reader.fail(p + "robot", str(e), name)
    if ("base" in doc) == ("urdf_base" in doc):
        reader.fail(p + "base", "give exactly one of 'base' (arm mount in world) or 'urdf_base' (URDF root in world)")
    if "base" in doc:
        base = reader.pose(doc, p + "base")
    else:
        base = reader.pose(doc, p + "urdf_base") * robots.mount_placement(name)
    ee_frame = reader.get(doc, "ee_frame", str, default=spec.ee_frame, prefix=p)
    try:
        arm = Arm.from_robot(name, base, ee_frame, gravity=gravity)
    except ValueError as e:
        reader.fail(p + "ee_frame", str(e), ee_frame)
    grasp = reader.pose(doc, p + "grasp")
    q0 = reader.vector(doc, "q0", arm.nq, prefix=p) if "q0" in doc else None
    return arm, grasp, q0
