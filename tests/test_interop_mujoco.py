"""MuJoCo side by side: the export reproduces coop_pin's M, bias and EE poses; the bridge's rigid
limit, from MuJoCo's own matrices, equals coop_pin's closed-chain solution (Gauss (2.47))."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

mujoco = pytest.importorskip("mujoco", reason="MuJoCo is an optional extra: pip install 'coop_pin[mujoco]'")

from coop_pin import Arm, CooperativeSystem, ModelMismatchError, RigidObject, load_scenario  # noqa: E402
from coop_pin.cli import main  # noqa: E402
from coop_pin.interop.mujoco import (  # noqa: E402
    MODEL_TOL,
    PRESETS,
    MujocoSettings,
    check_export,
    compile_export,
    export_checked,
    rigid_limit,
    set_state,
    weld_drift,
    weld_wrenches,
    write_mjcf,
)
from coop_pin.interop.mujoco import export as export_module  # noqa: E402
from coop_pin.model.errors import InputError  # noqa: E402
from coop_pin.model.robots import ROBOTS  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "robots").glob("*.toml"))
RIGID_TOL = 1e-10     # N, N m (wrenches) and rad/s^2 (accelerations)


@pytest.fixture(scope="module")
def systems():
    return {p.stem: load_scenario(p) for p in SCENARIOS}


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_every_registered_arm_exports_with_pinocchios_dynamics(robot):
    system = CooperativeSystem([Arm.from_robot(robot)], RigidObject(1.0, np.diag([0.01, 0.02, 0.03])),
                               [pin.SE3.Identity()])
    result = check_export(system, compile_export(system, visuals=False), samples=4)
    assert result.worst()[1] <= MODEL_TOL, result


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_every_scenario_round_trips_through_the_mjcf_file(path, systems, tmp_path):
    system = systems[path.stem]
    export = write_mjcf(system, tmp_path / "model.xml", visuals=False)
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "model.xml"))
    assert model.neq == system.N and model.nv == sum(a.nv for a in system.arms) + 6
    assert export.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT


def test_visual_meshes_are_converted_massless_and_collide_with_nothing(systems):
    export = export_checked(systems["panda_ur5_beam"], visuals=True, samples=2)
    m = export.model
    assert m.nmesh > 0                      # the .dae meshes, passed as Pinocchio loaded them
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)


def test_the_export_is_refused_when_its_inertia_differs(systems, monkeypatch):
    real = export_module._add_inertial

    def heavier(body, inertia):
        real(body, pin.Inertia(1.01 * inertia.mass, inertia.lever, 1.01 * inertia.inertia))

    monkeypatch.setattr(export_module, "_add_inertial", heavier)
    with pytest.raises(ModelMismatchError) as err:
        export_checked(systems["dual_panda_beam"], visuals=False)
    assert err.value.quantity in ("M(q)", "bias forces") and err.value.error > 1e-4 and err.value.tol == MODEL_TOL


@pytest.mark.parametrize("field, value", [("solref", (0.02,)), ("solimp", (1.5, 0.9, 0.001, 0.5, 2)),
                                          ("integrator", "implicit"), ("timestep", -1e-3)])
def test_bad_settings_are_refused_before_any_work(field, value):
    with pytest.raises(InputError) as err:
        MujocoSettings(**{field: value}).checked()
    assert err.value.name == field


def test_cli_export_mjcf_writes_the_weld_settings(tmp_path, capsys):
    out = tmp_path / "beam.xml"
    args = ["export-mjcf", str(ROOT / "robots" / "dual_panda_beam.toml"), str(out), "--no-visuals",
            "--solref", "0.004", "1", "--solimp", "0.99", "0.999", "0.001", "0.5", "2", "--exact-diagonal"]
    assert main(args) == 0, capsys.readouterr().err
    model = mujoco.MjModel.from_xml_path(str(out))
    assert np.allclose(model.eq_solref, [0.004, 1.0]) and np.allclose(model.eq_solimp[:, :2], [0.99, 0.999])
    assert model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_DIAGEXACT


def test_cli_export_mjcf_refuses_bad_solimp(tmp_path, capsys):
    args = ["export-mjcf", str(ROOT / "robots" / "dual_panda_beam.toml"), str(tmp_path / "x.xml"),
            "--solimp", "2", "1", "1", "1", "1", "--no-visuals"]
    assert main(args) == 2 and "solimp" in capsys.readouterr().err
    assert not (tmp_path / "x.xml").exists()


def _moving_state(system, seed=0):
    rng = np.random.default_rng(seed)
    v = system.project_velocity(system.q0, [0.3 * rng.standard_normal(a.nv) for a in system.arms])
    tau = [a.nonlinear_effects(qi, vi) + rng.standard_normal(a.nv) for a, qi, vi in zip(system.arms, system.q0, v)]
    return system.q0, v, tau


@pytest.mark.parametrize("name", ["dual_panda_beam", "tri_hetero_plate"])
def test_mujocos_rigid_limit_equals_coop_pins_closed_chain(name, systems):
    system = systems[name]
    q, v, tau = _moving_state(system)
    ref = system.constrained_dynamics(q, v, tau, method="gauss")
    export = compile_export(system, PRESETS["default"], visuals=False)
    data = mujoco.MjData(export.model)
    set_state(system, export, data, q, v, tau)
    assert weld_drift(export, data).max() <= 1e-12           # the object was put on the closure
    rigid = rigid_limit(export, data)
    ddq = np.concatenate([rigid.qacc[s] for s in export.dof_arms])
    assert np.abs(rigid.wrenches - ref.wrenches).max() <= RIGID_TOL, "weld wrenches"
    assert np.abs(ddq - np.concatenate(ref.ddq)).max() <= RIGID_TOL, "joint accelerations"
    R = system.object_pose(q).rotation                      # MuJoCo's free joint: angular in object axes
    expected_object = np.r_[ref.object_acceleration[:3], R.T @ ref.object_acceleration[3:]]
    assert np.abs(rigid.qacc[export.dof_object] - expected_object).max() <= RIGID_TOL, "object acceleration"


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_soft_weld_wrenches_explain_mujocos_constraint_forces(preset, systems):
    """The bridge's wrenches reproduce qfrc_constraint on every arm (a 7-DoF arm over-determines
    h_i); how far they are from the rigid solution is reported, not asserted."""
    system = systems["dual_panda_beam"]
    q, v, tau = _moving_state(system)
    export = compile_export(system, PRESETS[preset], visuals=False)
    data = mujoco.MjData(export.model)
    set_state(system, export, data, q, v, tau)
    h = weld_wrenches(export, data)
    for i, s in enumerate(export.dof_arms):
        J = np.zeros((6, export.model.nv))
        mujoco.mj_jacSite(export.model, data, J[:3], J[3:], export.ee_sites[i])
        assert np.abs(J[:, s].T @ h[i] - data.qfrc_constraint[s]).max() <= 1e-9
    ref = system.constrained_dynamics(q, v, tau).wrenches
    print(f"{preset}: soft-weld wrench error {np.linalg.norm(h - ref) / np.linalg.norm(ref):.2%}")
