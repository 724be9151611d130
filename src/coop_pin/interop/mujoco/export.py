"""A cooperative system as a MuJoCo model: the arms, the object as a free body, one weld per grasp.

The arms are written from their world-rooted Pinocchio models (:class:`~coop_pin.model.arm.Arm`),
i.e. from the same URDFs with the locked joints folded exactly as Pinocchio's
``buildReducedModel`` folds them: one MuJoCo body per Pinocchio joint, placed by
``model.jointPlacements[j]`` in its parent, with ``model.inertias[j]`` as its explicit inertial
(mass, centre of mass ``pos`` and the full inertia about it, always all three: an MjSpec body
with an inertial but no ``ipos`` compiles to the wrong centre of mass) and one hinge or slide
joint along the joint's motion subspace. The model is written as MJCF text with every number at
full precision (``repr``) and parsed by MuJoCo: its own writer keeps 6 digits. Joint limits
are not exported (coop_pin's dynamics has none), armature is (Pinocchio's ``crba`` adds it),
damping and friction are not: coop_pin's dynamics (2.4) has neither, whatever the URDF declares.
Visual geometry is the Arm's visual model as Pinocchio loaded it: meshes are passed as vertex
and face arrays (MuJoCo cannot read the .dae files of example-robot-data), primitives as
primitives; visual geoms collide with nothing and carry no mass (``inertiafromgeom`` off), so
the dynamics never depends on them.

The object {o} is a free body at its centre of mass along its principal axes (docs/conventions.md), with
site ``grasp<i>`` at each grasp ``oMee_i``; each arm has a site ``ee<i>`` at its EE frame. Weld
``weld<i>`` joins ``ee<i>`` to ``grasp<i>`` (the sites coincide on the closed chain). Contacts
are disabled. Joint torques enter through ``qfrc_applied`` (no actuators).

State layout: ``qpos = [q_1, ..., q_N, p_o, quat_o (w, x, y, z)]``, ``qvel = [v_1, ..., v_N,
p_dot_o (world axes), w_o (object axes)]`` (MuJoCo's free joint).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from coop_pin.model import checks as check
from coop_pin.model.errors import InputError
from coop_pin.model.spatial import quat_wxyz

INTEGRATORS = ("euler", "rk4")                  # MuJoCo's semi-implicit Euler and RK4
DEFAULT_SOLREF = (0.02, 1.0)                     # MuJoCo's defaults: time constant s, damping ratio
DEFAULT_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)
STIFF_SOLREF = (0.002, 1.0)                      # timeconst = 2 dt at dt = 1 ms (MuJoCo's lower bound)
STIFF_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)


@dataclass(frozen=True)
class MujocoSettings:
    """How the welds and the integrator of the exported model are set.

    Attributes
    ----------
    timestep : float
        ``option/timestep``, s.
    integrator : {"euler", "rk4"}
        MuJoCo's semi-implicit Euler or RK4.
    solref : tuple of 2 float
        Weld ``solref`` (timeconst s, dampratio), MuJoCo's default (0.02, 1).
    solimp : tuple of 5 float
        Weld ``solimp`` (dmin, dmax, width m, midpoint, power), MuJoCo's default.
    exact_diagonal : bool
        ``<option><flag diagexact="enable"/>``: the constraint regularization uses the exact
        diagonal of ``J M^-1 J^T`` instead of MuJoCo's approximation.
    """

    timestep: float = 1e-3
    integrator: str = "euler"
    solref: tuple = DEFAULT_SOLREF
    solimp: tuple = DEFAULT_SOLIMP
    exact_diagonal: bool = False

    def checked(self) -> MujocoSettings:
        """These settings, validated.

        Raises
        ------
        InputError
            ``name`` = ``"timestep"``, ``"integrator"``, ``"solref"`` (not 2 finite numbers) or
            ``"solimp"`` (not 5 finite numbers, dmin and dmax in (0, 1)).
        """
        check.positive_number("timestep", self.timestep, "s")
        check.one_of("integrator", self.integrator, INTEGRATORS)
        solref, solimp = np.asarray(self.solref, float), np.asarray(self.solimp, float)
        if solref.shape != (2,) or not np.all(np.isfinite(solref)):
            raise InputError("solref", self.solref, "2 finite numbers (timeconst s, dampratio)")
        if solimp.shape != (5,) or not np.all(np.isfinite(solimp)) or not (0 < solimp[0] < 1 and 0 < solimp[1] < 1):
            raise InputError("solimp", self.solimp, "5 finite numbers (dmin, dmax, width, midpoint, power), "
                                                    "0 < dmin, dmax < 1")
        return self


PRESETS = {
    "default": MujocoSettings(),
    "stiff": MujocoSettings(solref=STIFF_SOLREF, solimp=STIFF_SOLIMP),
    "exact_diagonal": MujocoSettings(exact_diagonal=True),
}


@dataclass
class MujocoExport:
    """A compiled export and where coop_pin's quantities sit in it.

    Attributes
    ----------
    spec : mujoco.MjSpec
    model : mujoco.MjModel
    settings : MujocoSettings
    xml : str
        The MJCF text the spec was parsed from (:func:`build_mjcf`, full precision).
    qpos_arms, dof_arms : list of slice
        Arm i's joints in ``qpos`` and its dofs in ``qvel`` / ``qM`` rows.
    qpos_object, dof_object : slice
        The object's free joint (7 qpos, 6 dofs).
    ee_sites, grasp_sites, welds, object_body : list of int / int
        MuJoCo ids.
    """

    spec: mujoco.MjSpec
    model: mujoco.MjModel
    settings: MujocoSettings
    xml: str
    qpos_arms: list = field(default_factory=list)
    dof_arms: list = field(default_factory=list)
    qpos_object: slice = field(default_factory=lambda: slice(0))
    dof_object: slice = field(default_factory=lambda: slice(0))
    ee_sites: list = field(default_factory=list)
    grasp_sites: list = field(default_factory=list)
    welds: list = field(default_factory=list)
    object_body: int = -1


def build_mjcf(system, settings: MujocoSettings | None = None, visuals: bool = True) -> str:
    """The MJCF text of ``system`` (module docstring), every number of the dynamics at full precision.

    MuJoCo's own writer (``MjSpec.to_xml``) rounds to 6 significant digits, which moves the
    bias forces of a Panda by ~1e-5 N m; this text is the one source, and :func:`compile_export`
    parses it.

    Parameters
    ----------
    system : CooperativeSystem
    settings : MujocoSettings, optional
    visuals : bool
        Add the arms' visual geometry (dynamics does not depend on it).
    """
    settings = (settings or MujocoSettings()).checked()
    root = ET.Element("mujoco", model=system.name)
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false")
    _add_options(root, system, settings)
    assets, world = ET.SubElement(root, "asset"), ET.SubElement(root, "worldbody")
    for i, arm in enumerate(system.arms):
        _add_arm(world, assets, arm, i, visuals)
    _add_object(world, assets, system)
    equality = ET.SubElement(root, "equality")
    for i in range(system.N):
        ET.SubElement(equality, "weld", name=f"weld{i}", site1=f"ee{i}", site2=f"grasp{i}", torquescale="1",
                      solref=_num(settings.solref), solimp=_num(settings.solimp))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def _add_options(root: ET.Element, system, settings: MujocoSettings) -> None:
    option = ET.SubElement(root, "option", timestep=repr(settings.timestep), gravity=_num(system.gravity),
                           integrator={"euler": "Euler", "rk4": "RK4"}[settings.integrator])
    flag = ET.SubElement(option, "flag", contact="disable")
    if settings.exact_diagonal:
        flag.set("diagexact", "enable")


def _add_arm(world: ET.Element, assets: ET.Element, arm, i: int, visuals: bool) -> None:
    """One body per joint of ``arm.model`` (world-rooted), its EE site ``ee<i>``, its visuals."""
    model, prefix = arm.model, f"a{i}_"
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    bodies = {0: world}
    for j in range(1, model.njoints):
        body = ET.SubElement(bodies[model.parents[j]], "body", name=prefix + model.names[j],
                             **_placement(model.jointPlacements[j]))
        _add_inertial(body, model.inertias[j])
        _add_joint(body, model, data, j, prefix)
        bodies[j] = body
    ee = model.frames[arm.ee_id]
    ET.SubElement(bodies[ee.parentJoint], "site", name=f"ee{i}", **_placement(ee.placement))
    if visuals:
        for k, obj in enumerate(arm.visual_model().geometryObjects):
            _add_visual(assets, bodies[obj.parentJoint], obj, f"{prefix}visual{k}")


def _add_inertial(body: ET.Element, inertia: pin.Inertia) -> None:
    """Explicit inertial: mass, centre of mass ``pos`` and the full rotational inertia about it."""
    ET.SubElement(body, "inertial", pos=_num(inertia.lever), mass=repr(float(inertia.mass)),
                  fullinertia=_num(_full(inertia.inertia)))


def _add_joint(body: ET.Element, model: pin.Model, data: pin.Data, j: int, prefix: str) -> None:
    """A hinge or slide along joint j's motion subspace (its Jacobian column in its own frame)."""
    S = pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL)[:, model.joints[j].idx_v]
    hinge = np.linalg.norm(S[3:]) > 0.5
    axis = S[3:] if hinge else S[:3]
    if model.joints[j].nv != 1 or not np.allclose(np.linalg.norm(axis), 1.0) or (hinge and np.any(S[:3])):
        raise InputError("joint", model.names[j], "a revolute or prismatic joint (one dof, axis through its origin)")
    ET.SubElement(body, "joint", name=prefix + model.names[j], type="hinge" if hinge else "slide", axis=_num(axis),
                  armature=repr(float(model.armature[model.joints[j].idx_v])))


def _add_visual(assets: ET.Element, body: ET.Element, obj, name: str) -> None:
    """A massless, non-colliding geom of Pinocchio geometry object ``obj`` (mesh or primitive);
    shapes other than meshes, boxes, spheres and cylinders (none in the registry) are not drawn."""
    shape, kind = obj.geometry, type(obj.geometry).__name__
    attrs = dict(name=name, contype="0", conaffinity="0", group="1", mass="0",
                 rgba=_num(obj.meshColor), **_placement(obj.placement))
    if kind.startswith("BVHModel"):
        faces = np.array([[shape.tri_indices(t)[k] for k in range(3)] for t in range(shape.num_tris)], dtype=int)
        ET.SubElement(assets, "mesh", name=name, inertia="shell", vertex=_num(shape.vertices(), "%.9g"),
                      face=" ".join(map(str, faces.ravel())))
        ET.SubElement(body, "geom", type="mesh", mesh=name, **attrs)
    elif kind == "Box":
        ET.SubElement(body, "geom", type="box", size=_num(shape.halfSide), **attrs)
    elif kind == "Sphere":
        ET.SubElement(body, "geom", type="sphere", size=repr(float(shape.radius)), **attrs)
    elif kind == "Cylinder":
        ET.SubElement(body, "geom", type="cylinder", size=_num([shape.radius, shape.halfLength]), **attrs)


def _add_object(world: ET.Element, assets: ET.Element, system) -> None:
    """The object: a free body at its COM, principal axes; a site per grasp; its mesh or box for display."""
    obj = system.object
    wMo = system.object_pose0 if system.object_pose0 is not None else pin.SE3.Identity()
    body = ET.SubElement(world, "body", name="object", **_placement(wMo))
    ET.SubElement(body, "freejoint", name="object")
    ET.SubElement(body, "inertial", pos="0 0 0", mass=repr(float(obj.mass)), fullinertia=_num(_full(obj.inertia)))
    for i, g in enumerate(system.grasps):
        ET.SubElement(body, "site", name=f"grasp{i}", **_placement(g))
    display = dict(contype="0", conaffinity="0", mass="0", rgba="0.8 0.5 0.2 1")
    if obj.mesh is None:
        ET.SubElement(body, "geom", name="object_box", type="box", size=_num(0.5 * np.asarray(obj.box, float)),
                      **display)
        return
    ET.SubElement(assets, "mesh", name="object_mesh", inertia="shell", vertex=_num(obj.mesh.vertices, "%.9g"),
                  face=" ".join(map(str, obj.mesh.faces.ravel())))
    ET.SubElement(body, "geom", name="object_mesh", type="mesh", mesh="object_mesh", **display,
                  **_placement(obj.mesh.oMm))


def _placement(M: pin.SE3) -> dict:
    """``pos`` and ``quat`` (w, x, y, z: MuJoCo's order, the thesis' scalar-first) attributes of
    placement ``M``, full precision."""
    return {"pos": _num(M.translation), "quat": _num(quat_wxyz(M.rotation))}


def _num(values, fmt: str | None = None) -> str:
    """Numbers as an MJCF attribute: ``repr`` (round-trip exact) unless ``fmt`` is given."""
    flat = np.asarray(values, dtype=float).ravel()
    return " ".join(repr(float(x)) if fmt is None else fmt % x for x in flat)


def _full(I: np.ndarray) -> list:
    """MuJoCo's ``fullinertia`` order (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) of a 3x3 inertia, kg m^2."""
    I = np.asarray(I, float)
    return [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]


def compile_export(system, settings: MujocoSettings | None = None, visuals: bool = True) -> MujocoExport:
    """Build and compile the export of ``system`` and record where its quantities sit.

    The model is not checked here: :func:`coop_pin.interop.mujoco.check.export_checked` checks it.
    """
    settings = (settings or MujocoSettings()).checked()
    xml = build_mjcf(system, settings, visuals)
    spec = mujoco.MjSpec.from_string(xml)
    model = spec.compile()
    out = MujocoExport(spec, model, settings, xml)
    for i, arm in enumerate(system.arms):
        first = model.joint(f"a{i}_{arm.model.names[1]}")
        out.qpos_arms.append(slice(int(first.qposadr[0]), int(first.qposadr[0]) + arm.nq))
        out.dof_arms.append(slice(int(first.dofadr[0]), int(first.dofadr[0]) + arm.nv))
        out.ee_sites.append(model.site(f"ee{i}").id)
        out.grasp_sites.append(model.site(f"grasp{i}").id)
        out.welds.append(model.equality(f"weld{i}").id)
    free = model.joint("object")
    out.qpos_object = slice(int(free.qposadr[0]), int(free.qposadr[0]) + 7)
    out.dof_object = slice(int(free.dofadr[0]), int(free.dofadr[0]) + 6)
    out.object_body = model.body("object").id
    return out
