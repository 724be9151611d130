"""Scenario files (``robots/*.toml``) -> a closed chain (:class:`~coop_pin.model.system.ClosedChain` or a subclass).

The format, every key with its unit and range, is documented in ``docs/scenarios.md``. The
files in ``robots/`` ship inside the package (``coop_pin/scenarios`` is a link to that folder,
packed into the wheel as data), so :func:`read_scenario` accepts a shipped name
(``"dual_panda_beam"``) as well as a path. Every error names the file and the dotted key;
an unknown key is an error that names the closest known one.

Loading closes the kinematic chain (IK for every arm), so an unreachable grasp is reported
here, not later in a simulation. Arms may have different joint counts (``panda_ur5_beam.toml``).

:class:`TomlReader` (typed access to a parsed TOML document, every refusal a ScenarioError
naming the file and the dotted key), :func:`toml_text` and :func:`toml_document` also read the
campaign specs of :mod:`coop_pin.experiments.campaigns.spec`.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import math
import re
import sys
from pathlib import Path

import numpy as np

from coop_pin.model import robots
from coop_pin.model.arm import Arm
from coop_pin.model.errors import InputError, MeshError, ScenarioError, UnreachableGraspError
from coop_pin.model.object_mesh import mesh_body
from coop_pin.model.spatial import se3_from_xyz_rpy
from coop_pin.model.system import ClosedChain, RigidObject

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"   # the shipped robots/*.toml
KEYS = {"": ("name", "gravity", "task", "object", "arms"),
        "object": ("mass", "inertia", "box", "pose", "mesh", "density", "scale"),
        "pose": ("xyz", "rpy"), "arm": ("robot", "urdf", "joints", "locked", "mount_frame", "package_dirs",
                                        "velocity_limits", "base", "urdf_base", "grasp", "ee_frame", "q0")}
URDF_KEYS = {"arm_joints": "joints", "locked": "locked", "mount_frame": "mount_frame", "ee_frame": "ee_frame",
             "urdf": "urdf"}   # Arm.from_urdf's InputError names -> the [[arms]] key they come from
GRAVITY_MAX = 100.0   # m/s^2, about 10 g: larger is a typo, not a planet


def shipped_scenarios() -> dict[str, Path]:
    """The scenarios shipped with the package: ``{name: path}``, sorted by name."""
    return {p.stem: p for p in sorted(SCENARIO_DIR.glob("*.toml"))}


def describe_scenarios() -> list[tuple[str, list[str], float, str]]:
    """``(name, robots, object mass in kg, first sentence of the leading comment)`` of each
    shipped scenario: the object as the loader builds it (a mesh's mass from its density and
    volume), no arm loaded, no chain closed."""
    rows = []
    for name, path in shipped_scenarios().items():
        text = path.read_text(encoding="utf-8")
        doc = tomllib.loads(text)
        lines = itertools.takewhile(lambda line: line.startswith("#"), text.splitlines())
        comment = re.split(r"\.\s+(?=[A-Z])", " ".join(line.lstrip("# ").strip() for line in lines))[0]
        mass = _object(TomlReader(path), doc["object"], path.parent.resolve(), None).mass
        rows.append((name, [arm_label(a) for a in doc["arms"]], mass, comment.rstrip(".")))
    return rows


def scenario_path(ref, relative_to=None) -> Path:
    """The file of ``ref``: an existing path, else the shipped scenario of that name.

    Parameters
    ----------
    ref : str or Path
        A path (absolute, or relative to ``relative_to``) or a shipped name (``"dual_panda_beam"``).
    relative_to : str or Path, optional
        The folder a relative ``ref`` is read from (a campaign spec's folder); default the
        working directory.

    Raises
    ------
    FileNotFoundError
        If ``ref`` is neither an existing file nor a shipped name (the message lists those).
    """
    path = Path(ref) if relative_to is None else Path(relative_to) / ref
    if path.is_file():
        return path
    shipped = shipped_scenarios()
    if str(ref) in shipped:
        return shipped[str(ref)]
    raise FileNotFoundError(f"scenario file {path} does not exist and {str(ref)!r} is not a shipped scenario "
                            f"({', '.join(shipped)})")


def arm_label(doc: dict) -> str:
    """The name of an ``[[arms]]`` table's arm: its registry name, or its URDF file's stem."""
    return doc["robot"] if "robot" in doc else Path(doc["urdf"]).stem


def urdf_files(path) -> list[Path | None]:
    """Per arm of the scenario file at ``path``, the URDF file it reads (None for a registered
    arm), found as :func:`parse_scenario` finds it; no model is loaded, no chain closed.

    Raises
    ------
    ScenarioError
        For a file that is not TOML, or ``key = "arms[i].urdf"`` naming a file that does not exist.
    """
    reader = TomlReader(path)
    doc = toml_document(toml_text(path), path)
    finder = UrdfFinder(reader)
    arms = doc.get("arms") if isinstance(doc.get("arms"), list) else []
    return [finder.find(reader.get(a, "urdf", str, prefix=f"arms[{i}]."), f"arms[{i}].urdf")
            if isinstance(a, dict) and "urdf" in a else None for i, a in enumerate(arms)]


def mesh_file(path) -> Path | None:
    """The mesh file of the scenario file at ``path``'s ``object.mesh`` (None for a typed
    inertia), found as :func:`parse_scenario` finds it; the mesh is not read, no chain closed.

    Raises
    ------
    ScenarioError
        For a file that is not TOML, or ``key = "object.mesh"`` naming a file that does not exist.
    """
    reader = TomlReader(path)
    obj = toml_document(toml_text(path), path).get("object")
    if not isinstance(obj, dict) or "mesh" not in obj:
        return None
    return _mesh_path(reader, obj, Path(path).parent.resolve())


def read_scenario(ref, system_type=ClosedChain, urdf_dirs=(), urdf_sha256=None, mesh_sha256=None):
    """Read a scenario (a path or a shipped name) and close its chain: :func:`parse_scenario` of its text.

    ``coop_pin.load_scenario`` calls this with ``system_type`` =
    :class:`coop_pin.dynamics.CooperativeSystem`; ``urdf_dirs``, ``urdf_sha256`` and
    ``mesh_sha256`` are :func:`parse_scenario`'s.

    Raises
    ------
    FileNotFoundError
        See :func:`scenario_path`.
    ScenarioError
        ``key == "<file>"`` for a file that is not UTF-8 text; otherwise see :func:`parse_scenario`.
    """
    path = scenario_path(ref)
    return parse_scenario(toml_text(path), path, system_type, urdf_dirs, urdf_sha256, mesh_sha256=mesh_sha256)


def toml_text(path) -> str:
    """The text of the TOML file at ``path`` (it exists).

    Raises
    ------
    ScenarioError
        ``key == "<file>"`` if the file is not UTF-8 text.
    """
    try:
        return Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError(path, "<file>", f"not a UTF-8 text (TOML) file: byte {e.start} is {e.object[e.start]:#04x}"
                            ) from None


def toml_document(text: str, source) -> dict:
    """``text`` parsed as TOML; ``source`` (a path or ``"<text>"``) names it in the error.

    Raises
    ------
    ScenarioError
        ``key == "<file>"`` if ``text`` is not valid TOML.
    """
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(source, "<file>", f"not valid TOML: {e}") from None


def parse_scenario(text: str, source, system_type=ClosedChain, urdf_dirs=(), urdf_sha256=None, folder=None,
                   mesh_sha256=None):
    """Build the arms and object of a scenario's TOML ``text`` and close the chain.

    Parameters
    ----------
    text : str
        The scenario (``docs/scenarios.md``).
    source : str or Path
        Where it came from, for the errors and ``system.scenario_source``; a relative ``urdf``
        or ``package_dirs`` entry is read relative to its folder.
    urdf_dirs : sequence of str or Path
        More folders a relative ``urdf`` is looked for in (as written, then by file name) when
        it is not beside ``source``; also searched for ``package://`` meshes.
    urdf_sha256 : sequence of (str or None), optional
        Per arm, the SHA-256 its URDF must have (a trajectory's record, ``system.urdfs``).
    folder : str or Path, optional
        Where a relative ``object.mesh`` is read from; default ``source``'s folder.
    mesh_sha256 : str, optional
        The SHA-256 ``object.mesh`` must have (a trajectory's record, ``system.object.mesh.sha256``).

    Returns
    -------
    system_type
        With ``object_pose0`` (initial ``wMo``), ``q0`` (closed joint configurations),
        ``scenario_text`` (``text``), ``scenario_source``, ``scenario_folder`` (``folder``,
        absolute), ``robots`` (per arm its registry name or URDF stem, :func:`arm_label`),
        ``urdfs`` (per arm None or ``{"path": as written, "sha256": hex digest}``) and
        ``default_task`` (the ``task`` key, None if absent).

    Raises
    ------
    ScenarioError
        For invalid TOML, an unknown key (``closest`` names the nearest known key), a missing
        key, unknown robot, wrong length of q0, a number that is not finite or out of range
        (mass, inertia, box, q0 outside the joint limits, |gravity| > 100 m/s^2), an inertia that
        is not positive definite or violates the triangle inequality, a mesh that does not bound a
        solid (``key == "object.mesh"``, the reason in the message), an unreachable grasp, or a URDF
        arm that cannot be loaded, is not one serial chain from mount to EE, has a mimic joint or
        (``urdf_sha256``) is not the recorded file, or (``mesh_sha256``) a mesh that is not.
    """
    doc = toml_document(text, source)
    reader = TomlReader(source)
    reader.known(doc, KEYS[""], "")
    obj_doc = reader.get(doc, "object", dict)
    reader.known(obj_doc, KEYS["object"], "object.")
    folder = (Path(source).parent if folder is None else Path(folder)).resolve()
    obj = _object(reader, obj_doc, folder, mesh_sha256)
    gravity = _gravity(reader, doc)
    arms_doc = reader.get(doc, "arms", list)
    if not arms_doc:
        reader.fail("arms", "expected at least one [[arms]] table")
    sha = list(urdf_sha256) if urdf_sha256 is not None else [None] * len(arms_doc)
    urdfs = UrdfFinder(reader, urdf_dirs)
    arms, grasps, guesses, files = zip(*(_arm(reader, a, i, gravity, urdfs, sha[i] if i < len(sha) else None)
                                         for i, a in enumerate(arms_doc)))
    system = system_type(list(arms), obj, list(grasps), name=reader.get(doc, "name", str, default=Path(source).stem),
                         gravity=gravity)
    system.object_pose0 = reader.pose(obj_doc, "object.pose")
    if obj.mesh is not None:   # pose and grasps were given in the mesh frame: wMo = wMm mMo, oMee = oMm mMee
        system.object_pose0 = system.object_pose0 * obj.mesh.oMm.inverse()
        system.grasps = [obj.mesh.oMm * g for g in system.grasps]
    try:
        system.q0 = system.close_chain(list(guesses))
    except UnreachableGraspError as e:
        raise ScenarioError(source, f"arms[{e.index}].grasp", str(e)) from None
    system.scenario_text, system.scenario_source, system.scenario_folder = text, str(source), str(folder)
    system.default_task = reader.get(doc, "task", str, default=None)   # a task name, checked where it is run
    system.robots, system.urdfs = [arm_label(a) for a in arms_doc], list(files)
    return system


REQUIRED = object()   # the default of a TomlReader key that must be given


class TomlReader:
    """Typed access to a parsed TOML document; every refusal is a ScenarioError naming ``path``.

    A value is addressed as ``table[key]`` and reported by its dotted key ``prefix + key``
    (``"arms[0].q0"``, ``"closed_loop.duration"``). A ``default`` of :data:`REQUIRED` makes a
    missing key an error; any other default (``None`` included) is returned for a missing key.
    """

    def __init__(self, path):
        self.path = Path(path)

    def fail(self, key: str, message: str, value=None):
        """Raise ``ScenarioError(path, key, message, value)``."""
        raise ScenarioError(self.path, key, message, value)

    def known(self, table: dict, keys: tuple, prefix: str) -> None:
        """Refuse a key of ``table`` not in ``keys``, naming the closest known key (difflib)."""
        for key in table:
            if key not in keys:
                closest = difflib.get_close_matches(key, keys, n=1, cutoff=0.0)[0]
                raise ScenarioError(self.path, prefix + key, f"unknown key; did you mean {closest!r}? (known here: "
                                    f"{', '.join(keys)})", key, closest=prefix + closest)

    def get(self, table: dict, key: str, kind: type, default=REQUIRED, prefix: str = ""):
        """``table[key]`` if it is a ``kind`` (an int is accepted as a float, a bool is no number)."""
        name = prefix + key
        if key not in table:
            if default is REQUIRED:
                self.fail(name, "missing key")
            return default
        value = table[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool):
            self.fail(name, f"expected {kind.__name__}, got {type(value).__name__} {value!r}", value)
        return value

    def choice(self, table: dict, key: str, choices, default=REQUIRED, prefix: str = ""):
        """``table[key]`` if it is one of ``choices`` (the TOML counterpart of ``checks.one_of``)."""
        value = table.get(key, default)
        if value is REQUIRED:
            self.fail(prefix + key, "missing key")
        if value not in choices:
            self.fail(prefix + key, f"expected one of {', '.join(map(repr, choices))}", value)
        return value

    def numbers(self, value, key: str, n: int | None = None) -> list[float]:
        """``value`` (reported as ``key``) as a list of finite floats: ``n`` of them, or at least one."""
        count = "a non-empty list" if n is None else f"a list of {n}"
        ok = isinstance(value, list) and (len(value) == n if n is not None else len(value) > 0) and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value)
        if not ok:
            self.fail(key, f"expected {count} finite numbers, got {value!r}", value)
        return [float(x) for x in value]

    def vector(self, table: dict, key: str, n: int, default=REQUIRED, prefix: str = "") -> np.ndarray:
        """``table[key]`` as ``n`` finite numbers, shape (n,); a ``default`` is a sequence of them."""
        value = self.get(table, key, list, default if default is REQUIRED else list(default), prefix)
        return np.array(self.numbers(value, prefix + key, n))

    def pose(self, table: dict, dotted: str):
        """The placement ``{xyz, rpy}`` at ``dotted`` (``rpy`` defaults to zero), a ``pin.SE3``."""
        prefix, key = dotted.rsplit(".", 1)
        pose = self.get(table, key, dict, prefix=prefix + ".")
        self.known(pose, KEYS["pose"], dotted + ".")
        xyz = self.vector(pose, "xyz", 3, prefix=dotted + ".")
        rpy = self.vector(pose, "rpy", 3, default=(0.0, 0.0, 0.0), prefix=dotted + ".")
        return se3_from_xyz_rpy(xyz, rpy)


def _object(reader: TomlReader, doc: dict, folder: Path, mesh_sha256: str | None) -> RigidObject:
    if "mesh" in doc:
        return _mesh_object(reader, doc, folder, mesh_sha256)
    for key in ("density", "scale"):
        if key in doc:
            reader.fail("object." + key, "only with object.mesh", doc[key])
    mass = _positive(reader, doc, "mass", "kg")
    raw = reader.get(doc, "inertia", list, prefix="object.")
    inertia = _inertia(reader, raw)
    box = reader.vector(doc, "box", 3, default=(0.1, 0.1, 0.1), prefix="object.")
    if not np.all(box > 0.0):
        reader.fail("object.box", f"display size must be 3 numbers > 0 m, got {box.tolist()}", box.tolist())
    return RigidObject(mass, inertia, box)


def _mesh_object(reader: TomlReader, doc: dict, folder: Path, sha256: str | None) -> RigidObject:
    """The solid a closed mesh bounds (``object.mesh``, with ``mass`` or ``density`` and ``scale``),
    refused when it is not the file of SHA-256 ``sha256`` (if given)."""
    for key in ("inertia", "box"):
        if key in doc:
            reader.fail("object." + key, "not with object.mesh: the mesh gives it", doc[key])
    if ("mass" in doc) == ("density" in doc):
        reader.fail("object.mass", "with object.mesh give exactly one of 'mass' (kg) or 'density' (kg/m^3)")
    path = _mesh_path(reader, doc, folder)
    given = {key: _positive(reader, doc, key, unit) for key, unit in (("mass", "kg"), ("density", "kg/m^3"))
             if key in doc}
    scale = _positive(reader, doc, "scale", "m per mesh unit") if "scale" in doc else 1.0
    try:
        body = mesh_body(path, scale=scale, **given)
    except MeshError as e:
        reader.fail("object.mesh", e.detail, str(path))
    if sha256 is not None and body.mesh.sha256 != sha256:
        reader.fail("object.mesh", f"{path} changed since it was recorded (trajectory): sha256 {body.mesh.sha256}, "
                    f"recorded {sha256}", str(path))
    return RigidObject(body.mass, body.inertia, 2.0 * body.mesh.half_extents(), body.mesh)


def _mesh_path(reader: TomlReader, doc: dict, folder: Path) -> Path:
    """The existing file ``object.mesh`` names, relative to ``folder``."""
    path = folder / reader.get(doc, "mesh", str, prefix="object.")
    if not path.is_file():
        reader.fail("object.mesh", f"no file {path}", str(path))
    return path


def _positive(reader: TomlReader, doc: dict, key: str, unit: str) -> float:
    """``object.<key>``: a finite number > 0 (in ``unit``)."""
    value = reader.get(doc, key, float, prefix="object.")
    if not (np.isfinite(value) and value > 0.0):
        reader.fail("object." + key, f"must be a finite number > 0 {unit}, got {value}", value)
    return value


def _gravity(reader: TomlReader, doc: dict) -> np.ndarray:
    g = reader.vector(doc, "gravity", 3, default=(0.0, 0.0, -9.81))
    if np.linalg.norm(g) > GRAVITY_MAX:
        reader.fail("gravity", f"|gravity| must be <= {GRAVITY_MAX:g} m/s^2, got {np.linalg.norm(g):.4g}", g.tolist())
    return g


def _inertia(reader: TomlReader, raw) -> np.ndarray:
    key = "object.inertia"
    try:
        I = np.array(raw, dtype=float)
    except (TypeError, ValueError):
        reader.fail(key, f"expected 3 principal moments or a 3x3 list, got {raw!r}", raw)
    if I.shape == (3,):
        I = np.diag(I)
    if I.shape != (3, 3):
        reader.fail(key, f"expected 3 principal moments or a 3x3 list, got shape {I.shape}", raw)
    if not np.all(np.isfinite(I)):
        reader.fail(key, f"expected finite numbers, kg m^2, got {raw!r}", raw)
    if not np.allclose(I, I.T):
        reader.fail(key, f"inertia must be symmetric, got {I.tolist()}", raw)
    ev = np.linalg.eigvalsh(I)
    if ev[0] <= 0.0:
        reader.fail(key, f"inertia must be positive definite, eigenvalues {ev.tolist()}", raw)
    if ev[0] + ev[1] < ev[2] * (1 - 1e-12):
        reader.fail(key, f"principal moments {ev.tolist()} violate the triangle inequality I1 + I2 >= I3", raw)
    return I


def _arm(reader: TomlReader, doc: dict, i: int, gravity, urdfs: UrdfFinder, sha256: str | None):
    """Arm ``i``, its grasp, IK guess and URDF record (None for a registered arm)."""
    p = f"arms[{i}]."
    if not isinstance(doc, dict):
        reader.fail(f"arms[{i}]", f"expected an [[arms]] table, got {doc!r}", doc)
    reader.known(doc, KEYS["arm"], p)
    if ("robot" in doc) == ("urdf" in doc):
        reader.fail(p + "robot", "give exactly one of 'robot' (a registered arm) or 'urdf' (a URDF file)")
    if ("base" in doc) == ("urdf_base" in doc):
        reader.fail(p + "base", "give exactly one of 'base' (arm mount in world) or 'urdf_base' (URDF root in world)")
    record = None
    if "robot" in doc:
        arm = _registered_arm(reader, doc, p, gravity)
    else:
        arm, record = _urdf_arm(reader, doc, p, gravity, urdfs, sha256)
    grasp = reader.pose(doc, p + "grasp")
    q0 = _q0(reader, doc, arm, p) if "q0" in doc else None
    return arm, grasp, q0, record


def _registered_arm(reader: TomlReader, doc: dict, p: str, gravity) -> Arm:
    name = reader.get(doc, "robot", str, prefix=p)
    try:
        spec = robots.spec(name)
    except InputError as e:
        reader.fail(p + "robot", str(e), name)
    for key in ("joints", "locked", "mount_frame", "package_dirs", "velocity_limits"):
        if key in doc:
            reader.fail(p + key, "only a 'urdf' arm takes this key (a registered arm has its own)")
    if "base" in doc:
        base = reader.pose(doc, p + "base")
    else:
        base = reader.pose(doc, p + "urdf_base") * robots.mount_placement(name)
    ee_frame = reader.get(doc, "ee_frame", str, default=spec.ee_frame, prefix=p)
    try:
        return Arm.from_robot(name, base, ee_frame, gravity=gravity)
    except ValueError as e:
        reader.fail(p + "ee_frame", str(e), ee_frame)


def _urdf_arm(reader: TomlReader, doc: dict, p: str, gravity, urdfs: UrdfFinder, sha256: str | None):
    """An arm from the scenario's ``urdf`` (``docs/robots.md``) and its record ``{path, sha256}``."""
    written = reader.get(doc, "urdf", str, prefix=p)
    path = urdfs.find(written, p + "urdf")
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    if sha256 is not None and digest != sha256:
        reader.fail(p + "urdf", f"{path} changed since it was recorded (trajectory, campaign): sha256 {digest}, "
                    f"recorded {sha256}", written)
    joints = reader.get(doc, "joints", list, prefix=p)
    if not joints or not all(isinstance(j, str) for j in joints):
        reader.fail(p + "joints", f"expected a non-empty list of joint names, root to tip, got {joints!r}", joints)
    locked = reader.get(doc, "locked", dict, default={}, prefix=p)
    values = reader.numbers(list(locked.values()), p + "locked") if locked else []
    packages = [urdfs.folder(d, p + "package_dirs") for d in reader.get(doc, "package_dirs", list, default=[],
                                                                        prefix=p)]
    base_key = "base" if "base" in doc else "urdf_base"
    placement = reader.pose(doc, p + base_key)
    try:
        arm = Arm.from_urdf(path, joints, reader.get(doc, "ee_frame", str, prefix=p),
                            mount_frame=reader.get(doc, "mount_frame", str, default=None, prefix=p),
                            package_dirs=packages + urdfs.dirs, locked=dict(zip(locked, values)),
                            gravity=gravity, name=Path(written).stem, **{base_key: placement})
        robots.check_ee_downstream(arm.model, arm.ee_frame, path)
    except InputError as e:
        reader.fail(p + URDF_KEYS.get(e.name, "urdf"), str(e), e.value)
    _velocity_limits(reader, doc, p, arm)
    return arm, {"path": written, "sha256": digest}


def _velocity_limits(reader: TomlReader, doc: dict, p: str, arm: Arm) -> None:
    """``velocity_limits = { joint = rad/s }``: set the velocity limits of arm joints (those the URDF
    leaves out, which load unbounded, or any other), each a finite number > 0."""
    given = reader.get(doc, "velocity_limits", dict, default={}, prefix=p)
    limits = arm.model.velocityLimit.copy()
    for name in given:
        key = f"{p}velocity_limits.{name}"
        if name not in list(arm.model.names)[1:]:   # names[0] is the universe
            reader.fail(key, f"not a joint of the arm; its joints: {', '.join(arm.model.names[1:])}", name)
        limit = reader.get(given, name, float, prefix=p + "velocity_limits.")
        if not (math.isfinite(limit) and limit > 0.0):
            reader.fail(key, f"expected a finite number > 0 rad/s (m/s), got {limit}", limit)
        limits[arm.model.joints[arm.model.getJointId(name)].idx_v] = limit
    arm.model.velocityLimit = limits


class UrdfFinder:
    """Where a scenario's relative ``urdf`` and ``package_dirs`` are: beside the scenario file,
    then in ``dirs`` (as written, then by file name)."""

    def __init__(self, reader: TomlReader, dirs=()):
        self.here, self.dirs = reader.path.parent, [str(d) for d in dirs]
        self.reader = reader

    def find(self, written: str, key: str) -> Path:
        """The existing file ``written`` names; ScenarioError at ``key`` listing where it was looked for."""
        candidates = [Path(written)] if Path(written).is_absolute() else [self.here / written] + [
            c for d in self.dirs for c in (Path(d) / written, Path(d) / Path(written).name)]
        for path in candidates:
            if path.is_file():
                return path
        self.reader.fail(key, f"no such file; looked for {', '.join(map(str, candidates))}", written)

    def folder(self, written, key: str) -> str:
        """A ``package_dirs`` entry (reported as ``key``), relative to the scenario's folder."""
        if not isinstance(written, str):
            self.reader.fail(key, f"expected a list of folder names, got {written!r}", written)
        return str(self.here / written)


def _q0(reader: TomlReader, doc: dict, arm: Arm, p: str) -> np.ndarray:
    """The IK initial guess: ``arm.nq`` finite numbers within the joint limits, rad."""
    q0 = reader.vector(doc, "q0", arm.nq, prefix=p)
    outside = np.flatnonzero((q0 < arm.lower) | (q0 > arm.upper))
    if outside.size:
        j = int(outside[0])
        reader.fail(p + "q0", f"joint {j} = {q0[j]:g} rad is outside its limits [{arm.lower[j]:g}, "
                    f"{arm.upper[j]:g}]", q0.tolist())
    return q0
