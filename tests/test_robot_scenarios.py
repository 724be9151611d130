"""The shipped scenarios of the arms example-robot-data 6 adds (Talos, PR2, Unitree Z1, and a four-arm
plate of 8-, 7- and 6-joint arms) and of a part given by its mesh (dual_panda_panel), each as a user
meets it: ``coop-pin inspect``, a short
``coop-pin simulate`` whose trajectory file reloads, and ``coop-pin export-mjcf``, whose file MuJoCo
compiles with one weld per arm. The dynamics of these scenarios are checked with every other
shipped one (tests/test_compiled.py: Gauss kernel = reference; tests/test_interop_mujoco.py:
the export reproduces M, bias and EE poses)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from coop_pin import Trajectory, load_scenario
from coop_pin.cli import main
from coop_pin.model.scenario import describe_scenarios

NEW_SCENARIOS = {   # name -> (registry names of the arms, the task coop-pin simulate runs without --task)
    "talos_box": (["talos_left", "talos_right"], "lift"),
    "pr2_tray": (["pr2_left", "pr2_right"], "lift"),
    "dual_z1_beam": (["z1", "z1"], "lift"),
    "quad_mixed_plate": (["panda", "ur5", "z1", "pr2_left_torso"], "rotate"),   # its task key: the Z1 cannot lift
    "dual_panda_panel": (["panda", "panda"], "lift"),
}
ROBOTS = Path(__file__).resolve().parents[1] / "robots"
PANEL = dict(length=0.8, height=0.25, thickness=0.012, slot=(0.14, 0.04), slot_z=0.19, density=600.0)   # m, kg/m^3
PANEL_TOL = 1e-9        # relative: the OBJ stores 8 decimals of m, exact for these dimensions
CLOSURE_TOL = 1e-9      # m, rad: IK closes the chain at load
RESIDUAL_TOL = 1e-5     # m, rad: the grasp residual a 0.1 s run may reach
MIN_SIGMA = 0.05        # sigma_min(J) at the closed configuration: away from singularities


@pytest.mark.parametrize("name", sorted(NEW_SCENARIOS))
def test_new_scenario_inspects_simulates_and_exports(name, tmp_path, capsys):
    arms, task = NEW_SCENARIOS[name]
    system = load_scenario(name)
    assert system.robots == arms
    assert main(["inspect", name]) == 0
    out = capsys.readouterr().out
    sigmas = [float(s) for s in re.findall(r"sigma_min\(J\) (\S+)", out)]
    assert len(sigmas) == len(arms) and min(sigmas) >= MIN_SIGMA, out
    assert float(re.search(r"max closure residual (\S+)", out).group(1)) <= CLOSURE_TOL, out

    traj = tmp_path / "run.npz"
    assert main(["simulate", name, "--duration", "0.1", "--out", str(traj)]) == 0   # the default task
    out = capsys.readouterr().out
    assert out.startswith(f"scenario {name!r}, task {task!r}"), out
    assert float(re.search(r"max grasp residual\s+(\S+)", out).group(1)) <= RESIDUAL_TOL, out
    run = Trajectory.load(traj)
    assert run.meta["robots"] == arms and np.all(np.isfinite(run.q))

    mujoco = pytest.importorskip("mujoco")
    assert main(["export-mjcf", name, str(tmp_path / "model.xml"), "--no-visuals"]) == 0
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "model.xml"))
    assert model.neq == len(arms) and model.nv == sum(a.nv for a in system.arms) + 6


def slotted_panel():
    """The mesh of robots/slotted_panel.obj, as it was made: a panel of :data:`PANEL` (x thick, y long,
    z up, the mesh frame at the bottom edge's centre) with a rectangular through-slot centred at
    y = 0, z = slot_z; the ring between the outer and the slot's rectangles is four quads per face."""
    trimesh = pytest.importorskip("trimesh")
    L, H, t, (w, h), zs = (PANEL[k] for k in ("length", "height", "thickness", "slot", "slot_z"))
    ring = [(-L / 2, 0.0), (L / 2, 0.0), (L / 2, H), (-L / 2, H),
            (-w / 2, zs - h / 2), (w / 2, zs - h / 2), (w / 2, zs + h / 2), (-w / 2, zs + h / 2)]
    vertices = [(x, y, z) for x in (-t / 2, t / 2) for (y, z) in ring]   # 0..7 at -x, 8..15 at +x
    faces = []
    for i in range(4):   # outer corner i, i + 1 and slot corner i + 1, i (counter-clockwise seen from +x)
        a, b, c, d = i, (i + 1) % 4, 4 + (i + 1) % 4, 4 + i
        faces += [(8 + a, 8 + b, 8 + c), (8 + a, 8 + c, 8 + d), (a, c, b), (a, d, c),   # the +x and -x faces
                  (a, b, 8 + b), (a, 8 + b, 8 + a), (d, 8 + c, c), (d, 8 + d, 8 + c)]   # outer and slot walls
    return trimesh.Trimesh(np.array(vertices), np.array(faces), process=False)


def test_the_shipped_panel_mesh_is_the_slotted_panel_with_its_closed_form_mass_properties():
    """The committed OBJ is :func:`slotted_panel`'s mesh; the loaded object has the mass, COM and
    moments of a plate minus the slot's plate (parallel axes), from the density, and
    ``coop-pin scenarios`` lists that mass (density x volume)."""
    import trimesh

    made, shipped = slotted_panel(), trimesh.load(ROBOTS / "slotted_panel.obj", force="mesh", process=False)
    assert np.allclose(shipped.vertices, made.vertices, atol=1e-12) and np.array_equal(shipped.faces, made.faces)
    L, H, t, (w, h), zs, rho = PANEL.values()
    plates = [(rho * t * L * H, (L, H), H / 2), (-rho * t * w * h, (w, h), zs)]   # (mass, (y, z) size, z of COM)
    mass = sum(m for m, _, _ in plates)
    com_z = sum(m * z for m, _, z in plates) / mass
    moments = [sum(m * (y * y + z * z) / 12 + m * (zc - com_z) ** 2 for m, (y, z), zc in plates),   # about x
               sum(m * (t * t + z * z) / 12 + m * (zc - com_z) ** 2 for m, (_, z), zc in plates),   # about y
               sum(m * (t * t + y * y) / 12 for m, (y, _), _ in plates)]                             # about z
    panel = load_scenario("dual_panda_panel")
    assert abs(panel.object.mass - mass) <= PANEL_TOL * mass
    assert np.allclose(np.diag(panel.object.inertia), moments, rtol=PANEL_TOL, atol=0.0)
    assert np.allclose(panel.object.mesh.oMm.translation, [0.0, 0.0, -com_z], atol=PANEL_TOL)
    listed = {name: m for name, _, m, _ in describe_scenarios()}
    assert abs(listed["dual_panda_panel"] - mass) <= PANEL_TOL * mass


def test_a_scenario_task_key_is_checked_where_it_runs_and_yields_to_the_option(tmp_path, capsys):
    """``task`` names the default task; --task overrides it; an unknown name is refused at ``task``."""
    text = (ROBOTS / "dual_z1_beam.toml").read_text()
    (tmp_path / "hold.toml").write_text('task = "hold"\n' + text)
    (tmp_path / "bad.toml").write_text('task = "lfit"\n' + text)
    assert load_scenario(tmp_path / "hold.toml").default_task == "hold"
    for args, task in (([], "hold"), (["--task", "rotate"], "rotate")):
        assert main(["simulate", str(tmp_path / "hold.toml"), "--duration", "0.01", *args]) == 0
        assert capsys.readouterr().out.startswith(f"scenario 'dual_z1_beam', task {task!r}")
    assert main(["simulate", str(tmp_path / "bad.toml"), "--duration", "0.01"]) == 2
    err = capsys.readouterr().err
    assert "bad.toml: task: 'lfit' is not a task; expected one of" in err, err


def test_talos_grippers_approach_the_box_side_faces_with_the_fingertips_on_them():
    """Computed on Pinocchio's model of the whole Talos URDF at the closed configuration (not the
    scenario's reduced arms): each gripper hangs along -z of its wrist tool frame (its three fingertips
    at one depth beyond the frame along -z), that axis is the inward normal of a side face (the tool
    frame's z axis points out of the face), and every fingertip lies on that face, the fingertips'
    centre at the face's centre."""
    import pinocchio as pin

    from coop_pin.model import robots

    system = load_scenario("talos_box")
    full = pin.buildModelFromUrdf(str(robots.urdf_path("talos_left")))
    data, q = full.createData(), pin.neutral(full)
    for name, qi in zip(system.robots, system.q0):
        for joint, value in zip(robots.spec(name).arm_joints, qi):
            q[full.joints[full.getJointId(joint)].idx_q] = value
    pin.framesForwardKinematics(full, data, q)
    wMu = pin.SE3(np.eye(3), np.array([0.0, 0.0, 1.0]))   # the file's urdf_base: base_link 1 m up
    oMw = system.object_pose0.inverse()
    half = np.array(system.object.box) / 2.0
    for side, sign in (("left", 1.0), ("right", -1.0)):
        oMtool = oMw * wMu * data.oMf[full.getFrameId(f"wrist_{side}_ft_tool_link")]
        tips = np.array([(oMw * wMu * data.oMf[full.getFrameId(f"gripper_{side}_fingertip_{k}_link")]).translation
                         for k in (1, 2, 3)])
        inward = np.array([0.0, -sign, 0.0])           # into the face y = sign * half_y, object axes
        depth = (tips - oMtool.translation) @ -oMtool.rotation[:, 2]
        assert np.all(depth > 0.1) and np.ptp(depth) < 1e-9, (side, depth)
        assert np.dot(oMtool.rotation[:, 2], inward) < -1 + 1e-9, side
        assert np.allclose(tips[:, 1], sign * half[1], atol=1e-4), (side, tips)
        assert np.allclose(tips.mean(axis=0)[[0, 2]], 0.0, atol=1e-4) and np.all(np.abs(tips[:, [0, 2]]) < half[[0, 2]])
