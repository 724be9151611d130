"""Objects from meshes: the mass properties of the solid a closed mesh bounds, against closed-form
inertias of a box, a prism on a regular polygon (a meshed cylinder) and a hollow box whose
off-centre cavity moves the COM; the object frame at the COM on principal axes; meshes that bound
no solid refused with the reason; a scenario whose pose and grasps are in mesh coordinates closes
the same chain as the shipped box scenario, and playback and the MuJoCo export draw the mesh.

Every mesh is written by the test itself (OBJ or ASCII STL text), not made by the code under test.
"""

from __future__ import annotations

import hashlib
import itertools
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import InputError, MeshError, ScenarioError, load_scenario
from coop_pin.model.object_mesh import mesh_body
from coop_pin.model.perturbation import perturbed_object
from coop_pin.viz.scene import object_geometry

ROBOTS = Path(__file__).resolve().parents[1] / "robots"
MASS_TOL = 1e-12       # relative: mass given, or density x closed-form volume
INERTIA_TOL = 1e-10    # relative to the largest moment (double-precision volume integrals)
STL_TOL = 1e-6         # relative: an STL stores single-precision vertices
POSE_TOL = 1e-9        # m, rad
DRAW_TOL = 1e-7        # m: meshcat sends single-precision vertices


def box_surface(size, centre=(0.0, 0.0, 0.0), inward=False):
    """Vertices (8, 3) and outward (or inward) triangles (12, 3) of an axis-aligned box."""
    half = 0.5 * np.asarray(size, float)
    vertices = np.array(list(itertools.product(*[(-h, h) for h in half]))) + centre
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    return vertices, faces[:, ::-1] if inward else faces


def prism_surface(radius, height, n):
    """A prism on the regular n-gon of circumradius ``radius`` about z, centred at the origin."""
    angles = 2 * np.pi * np.arange(n) / n
    ring = np.c_[radius * np.cos(angles), radius * np.sin(angles)]
    vertices = np.vstack([np.c_[ring, np.full(n, -height / 2)], np.c_[ring, np.full(n, height / 2)],
                          [[0, 0, -height / 2], [0, 0, height / 2]]])
    faces = []
    for k in range(n):
        j = (k + 1) % n
        faces += [(k, j, n + j), (k, n + j, n + k), (2 * n, j, k), (2 * n + 1, n + k, n + j)]
    return vertices, np.array(faces)


def write_mesh(path: Path, vertices, faces) -> Path:
    """``vertices`` and ``faces`` as an OBJ or an ASCII STL file, by ``path``'s suffix."""
    vertices = np.asarray(vertices, float).tolist()   # Python floats: their repr round-trips
    if path.suffix == ".obj":
        lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in vertices] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    else:
        lines = ["solid part"]
        for tri in faces:
            corners = [f"vertex {x!r} {y!r} {z!r}" for x, y, z in (vertices[k] for k in tri)]
            lines += ["facet normal 0 0 0", "outer loop", *corners, "endloop", "endfacet"]
        lines.append("endsolid part")
    path.write_text("\n".join(lines) + "\n")
    return path


def box_inertia(mass, size):
    a, b, c = size
    return mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])


def assert_moments(inertia, expected, tol, what):
    err = np.abs(inertia - np.diag(expected)).max() / np.max(expected)
    assert err <= tol, f"{what}: inertia {np.diag(inertia)} vs closed form {expected} ({err:.2e} relative)"


@pytest.mark.parametrize("suffix", [".obj", ".stl"])
def test_a_turned_and_shifted_box_gets_its_closed_form_inertia_on_its_own_axes(tmp_path, suffix):
    """A 0.3 x 0.24 x 0.2 m box placed at ``mMb`` in its mesh frame: the object frame is the box's
    centre, its axes the box's (each paired with the mesh axis it is closest to)."""
    size, mass = (0.3, 0.24, 0.2), 1.5
    mMb = pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.2, 0.5), np.array([0.1, 0.2, -0.05]))
    v, f = box_surface(size)
    body = mesh_body(write_mesh(tmp_path / f"box{suffix}", v @ mMb.rotation.T + mMb.translation, f), mass=mass)
    tol = INERTIA_TOL if suffix == ".obj" else STL_TOL
    assert abs(body.mass - mass) <= MASS_TOL * mass
    assert_moments(body.inertia, box_inertia(mass, size), tol, "box")
    bMo = mMb.inverse() * body.mesh.oMm.inverse()
    assert np.abs(bMo.translation).max() <= tol, "the object frame is the box's centre"
    assert np.abs(bMo.rotation - np.eye(3)).max() <= tol, "the object axes are the box's axes"


def test_a_meshed_cylinder_by_density_matches_the_prism_on_its_polygon(tmp_path):
    """Regular n-gon of circumradius R, angle t = 2 pi / n: area n R^2 sin(t) / 2 and polar moment per
    area R^2 (2 + cos t) / 6 (each fan triangle's (A/6)(|a|^2 + |b|^2 + a.b)), so I_zz = m R^2 (2 + cos t) / 6
    and I_xx = I_yy = I_zz / 2 + m h^2 / 12; they tend to the cylinder's m R^2 / 2 and m (3 R^2 + h^2) / 12."""
    R, h, n, rho = 0.05, 0.3, 64, 2700.0
    body = mesh_body(write_mesh(tmp_path / "rod.obj", *prism_surface(R, h, n)), density=rho)
    t = 2 * np.pi / n
    mass = rho * n * R * R * np.sin(t) / 2 * h
    Izz = mass * R * R * (2 + np.cos(t)) / 6
    assert abs(body.mass - mass) <= MASS_TOL * mass
    assert_moments(body.inertia, [Izz / 2 + mass * h * h / 12] * 2 + [Izz], INERTIA_TOL, "prism")
    cylinder = np.array([mass * (3 * R * R + h * h) / 12] * 2 + [mass * R * R / 2])
    assert_moments(body.inertia, cylinder, 2 * (np.pi / n) ** 2, "cylinder")   # O(t^2) polygon error


def test_a_hollow_box_with_an_off_centre_cavity_moves_the_com_and_keeps_the_parallel_axes(tmp_path):
    """Outer box minus an inner box shifted by d along x (an inward shell in the same mesh):
    COM = -V_i d / (V_o - V_i), inertia = both boxes' own plus m r^2 about the COM, minus the cavity's."""
    outer, inner, d, mass = np.array([0.4, 0.3, 0.2]), np.array([0.2, 0.2, 0.1]), np.array([0.06, 0.0, 0.0]), 2.0
    vo, fo = box_surface(outer)
    vi, fi = box_surface(inner, centre=d, inward=True)
    body = mesh_body(write_mesh(tmp_path / "hollow.obj", np.vstack([vo, vi]), np.vstack([fo, fi + len(vo)])),
                     mass=mass)
    Vo, Vi = np.prod(outer), np.prod(inner)
    rho = mass / (Vo - Vi)
    com = -Vi * d / (Vo - Vi)
    assert np.abs(body.mesh.oMm.inverse().translation - com).max() <= POSE_TOL
    assert abs(body.volume - (Vo - Vi)) <= MASS_TOL * Vo

    def about_com(m, size, centre):
        r = centre - com
        return np.diag(box_inertia(m, size)) + m * (r @ r * np.eye(3) - np.outer(r, r))
    expected = about_com(rho * Vo, outer, np.zeros(3)) - about_com(rho * Vi, inner, d)
    assert_moments(body.inertia, np.diag(expected), INERTIA_TOL, "hollow box")
    assert np.allclose(body.mesh.oMm.rotation, np.eye(3)), "axes already principal: the mesh's are kept"


def _broken(kind):
    v, f = box_surface((0.2, 0.2, 0.2))
    if kind == "open":
        return v, f[:-1]
    if kind == "winding":
        return v, np.vstack([f[:-1], f[-1:, ::-1]])
    if kind == "inside_out":
        return v, f[:, ::-1]
    return v[:3], np.array([[0, 1, 2], [0, 2, 1]])   # flat: two triangles back to back


@pytest.mark.parametrize("reason", ["open", "winding", "inside_out", "flat"])
def test_a_mesh_that_bounds_no_solid_is_refused_with_the_reason(tmp_path, reason):
    path = write_mesh(tmp_path / "bad.obj", *_broken(reason))
    with pytest.raises(MeshError) as err:
        mesh_body(path, mass=1.0)
    assert err.value.reason == reason and err.value.path == str(path)


@pytest.mark.parametrize("kwargs, name", [({}, "mass"), ({"mass": 1.0, "density": 2.0}, "mass"),
                                          ({"density": -1.0}, "density"), ({"mass": 1.0, "scale": 0.0}, "scale")])
def test_mass_density_and_scale_are_checked(tmp_path, kwargs, name):
    path = write_mesh(tmp_path / "part.obj", *box_surface((0.1, 0.1, 0.1)))
    with pytest.raises(InputError) as err:
        mesh_body(path, **kwargs)
    assert err.value.name == name


def test_an_unreadable_file_is_refused(tmp_path):
    path = tmp_path / "part.stl"
    path.write_bytes(b"\x00not a mesh")
    with pytest.raises(MeshError) as err:
        mesh_body(path, mass=1.0)
    assert err.value.reason == "unreadable"


def _mesh_scenario(tmp_path, mesh_keys: str) -> Path:
    """tiago_dual_box with its box given as a mesh whose frame is the box's corner (-0.15, -0.12, -0.1),
    so the object pose and the grasps shift by +(0.15, 0.12, 0.1) in mesh coordinates."""
    text = (ROBOTS / "tiago_dual_box.toml").read_text()
    text = text.replace("mass = 1.5\ninertia = [0.0122, 0.01625, 0.01845]   # m (b^2 + c^2) / 12, ...\n"
                        "box = [0.3, 0.24, 0.2]\n", mesh_keys)
    text = text.replace("xyz = [0.45, 0.0, 0.8]", "xyz = [0.3, -0.12, 0.7]")
    text = text.replace("xyz = [-0.02, 0.25, 0.0]", "xyz = [0.13, 0.37, 0.1]")
    text = text.replace("xyz = [0.02, -0.25, 0.0]", "xyz = [0.17, -0.13, 0.1]")
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def mesh_scenario(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("mesh_scenario")
    v, f = box_surface((0.3, 0.24, 0.2), centre=(0.15, 0.12, 0.1))
    write_mesh(tmp_path / "part.obj", v * 1000.0, f)   # in mm
    return load_scenario(_mesh_scenario(tmp_path, 'mesh = "part.obj"\nscale = 0.001\nmass = 1.5\n'))


def test_a_mesh_scenario_closes_the_same_chain_as_the_box_it_meshes(mesh_scenario):
    box = load_scenario("tiago_dual_box")
    assert np.allclose(mesh_scenario.object.inertia, box.object.inertia, rtol=1e-9, atol=0)
    assert np.allclose(mesh_scenario.object.box, box.object.box, atol=1e-12)
    assert mesh_scenario.object_pose0.isApprox(box.object_pose0, POSE_TOL)
    for g, h in zip(mesh_scenario.grasps, box.grasps):
        assert g.isApprox(h, POSE_TOL), "grasps given in mesh coordinates"
    for q, r in zip(mesh_scenario.q0, box.q0):
        assert np.abs(q - r).max() <= 1e-6, "the same closed configuration"
    assert perturbed_object(mesh_scenario.object, 0.5).mesh is mesh_scenario.object.mesh


@pytest.mark.parametrize("keys, key", [('mesh = "part.obj"\nmass = 1.5\ninertia = [1, 1, 1]\n', "object.inertia"),
                                       ('mesh = "part.obj"\nmass = 1.5\ndensity = 700.0\n', "object.mass"),
                                       ('mesh = "part.obj"\n', "object.mass"),
                                       ('mesh = "none.obj"\nmass = 1.5\n', "object.mesh"),
                                       ('mesh = "part.obj"\ndensity = -1.0\n', "object.density"),
                                       ('mass = 1.5\ninertia = [1, 1, 1]\nscale = 0.001\n', "object.scale"),
                                       ('mesh = "open.obj"\nmass = 1.5\n', "object.mesh")])
def test_mesh_keys_are_checked(tmp_path, keys, key):
    write_mesh(tmp_path / "part.obj", *box_surface((0.3, 0.24, 0.2)))
    write_mesh(tmp_path / "open.obj", *_broken("open"))
    with pytest.raises(ScenarioError) as err:
        load_scenario(_mesh_scenario(tmp_path, keys))
    assert err.value.key == key


def test_playback_draws_the_mesh_in_the_object_frame(mesh_scenario):
    """What the scene sets at node ``object`` (placed at wMo): the mesh's vertices in {o}."""
    geometry = object_geometry(mesh_scenario.object).lower(None)
    assert geometry["type"] == "BufferGeometry"
    drawn = np.frombuffer(geometry["data"]["attributes"]["position"]["array"].data, np.float32).reshape(-1, 3)
    corners = np.array(list(itertools.product((-0.15, 0.15), (-0.12, 0.12), (-0.1, 0.1))))
    assert np.abs(np.sort(drawn, axis=0) - np.sort(corners, axis=0)).max() <= DRAW_TOL, "box about its COM"


def test_the_mujoco_export_draws_the_mesh_where_the_object_is(mesh_scenario):
    mujoco = pytest.importorskip("mujoco")
    from coop_pin.interop.mujoco import export_checked
    model = export_checked(mesh_scenario, visuals=False, samples=2).model
    geom = model.geom("object_mesh")
    assert geom.type[0] == mujoco.mjtGeom.mjGEOM_MESH and geom.contype[0] == 0 and geom.conaffinity[0] == 0
    assert np.isclose(model.body("object").mass[0], 1.5, rtol=1e-12), "the mesh geom adds no mass"
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    mesh = model.mesh("object_mesh")
    vertices = model.mesh_vert[mesh.vertadr[0]:mesh.vertadr[0] + mesh.vertnum[0]]
    world = data.geom("object_mesh").xpos + vertices @ data.geom("object_mesh").xmat.reshape(3, 3).T
    expected = mesh_scenario.object.mesh.vertices_in_object() @ mesh_scenario.object_pose0.rotation.T \
        + mesh_scenario.object_pose0.translation
    assert np.abs(np.sort(world, axis=0) - np.sort(expected, axis=0)).max() <= DRAW_TOL


def test_a_trajectory_of_a_mesh_scenario_plays_back_with_its_mesh(tmp_path, monkeypatch):
    """``coop-pin play`` rebuilds the system from the embedded scenario text: the mesh is found again
    in the folder the file records (``scenario_folder``), from any working directory, and refused
    once it changed (its SHA-256 is recorded)."""
    from coop_pin import Trajectory
    from coop_pin.cli import main
    from coop_pin.cli.play import trajectory_system
    write_mesh(tmp_path / "part.obj", *box_surface((0.3, 0.24, 0.2), centre=(0.15, 0.12, 0.1)))
    scenario = _mesh_scenario(tmp_path, 'mesh = "part.obj"\nmass = 1.5\n')
    out = tmp_path / "run.npz"
    monkeypatch.chdir(tmp_path)   # the scenario named relative to the working directory, as a user does
    assert main(["simulate", scenario.name, "--task", "hold", "--duration", "0.02", "--out", str(out)]) == 0
    monkeypatch.chdir(tmp_path.parent)
    system = trajectory_system(out, Trajectory.load(out), None)
    assert system.object.mesh is not None and system.object.mesh.path == tmp_path / "part.obj"
    v, f = box_surface((0.3, 0.24, 0.2), centre=(0.15, 0.12, 0.1))
    write_mesh(tmp_path / "part.obj", v * 1.01, f)   # the part edited: another inertia would play
    with pytest.raises(ScenarioError) as err:
        trajectory_system(out, Trajectory.load(out), None)
    assert err.value.key == "object.mesh"


def test_a_campaign_spec_records_the_mesh_and_its_workers_refuse_a_changed_one(tmp_path):
    """The spec holds the mesh file's SHA-256 beside the scenario's; a job run after the part was
    edited (another inertia) is refused at ``object.mesh``, as ``coop-pin play`` refuses it."""
    from coop_pin.experiments.campaigns import job_params, read_spec, run_job
    from coop_pin.experiments.campaigns.spec import _scenario_system

    v, f = box_surface((0.3, 0.24, 0.2), centre=(0.15, 0.12, 0.1))
    write_mesh(tmp_path / "part.obj", v, f)
    scenario = _mesh_scenario(tmp_path, 'mesh = "part.obj"\nmass = 1.5\n')
    (tmp_path / "c.toml").write_text(f'[campaign]\nname = "part"\nkind = "closed_loop"\n[closed_loop]\n'
                                     f'scenario = "{scenario}"\nduration = 0.01\nmotion_time = 0.01\n')
    spec = read_spec(tmp_path / "c.toml")
    assert spec.settings["mesh_sha256"] == hashlib.sha256((tmp_path / "part.obj").read_bytes()).hexdigest()
    write_mesh(tmp_path / "part.obj", v * 1.01, f)
    _scenario_system.cache_clear()                  # as in a fresh worker process
    with pytest.raises(ScenarioError) as err:
        run_job("closed_loop", job_params(spec, 0))
    assert err.value.key == "object.mesh"
