"""Arm quantities of thesis section 2.1 against finite differences and independent
Pinocchio formulations (RNEA columns, the base-frame model appended to a world model with
``pin.appendModel``), derived arms, and the one exact regularity test."""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import ROBOTS, Arm, InputError, SingularPoseError
from coop_pin.model import robots
from coop_pin.model.arm import check_regular_jacobians
from coop_pin.model.perturbation import perturbed_arm
from coop_pin.model.spatial import se3_from_xyz_rpy

FD_STEP = 1e-6
FD_TOL = 1e-7       # central differences, O(h^2) plus rounding
EXACT_TOL = 1e-9    # two exact formulations of the same quantity
TILTED = se3_from_xyz_rpy([0.3, -0.2, 0.5], [0.4, -1.1, 2.0])  # a base rotated about all axes
ROBOT_NAMES = sorted(ROBOTS)


def _state(arm, rng):
    lo, hi = arm.lower, arm.upper
    q = rng.uniform(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo))
    return q, rng.uniform(-1, 1, arm.nv)


@pytest.fixture(scope="module", params=ROBOT_NAMES)
def arm(request):
    return Arm.from_robot(request.param, base=TILTED)


def test_jacobian_matches_finite_differences_of_ee_pose(arm):
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, dq = _state(arm, rng)
        Mp, Mm = arm.ee_pose(q + FD_STEP * dq), arm.ee_pose(q - FD_STEP * dq)
        v_fd = (Mp.translation - Mm.translation) / (2 * FD_STEP)
        w_fd = pin.log3(Mp.rotation @ Mm.rotation.T) / (2 * FD_STEP)  # world axes
        assert np.allclose(arm.jacobian(q) @ dq, np.r_[v_fd, w_fd], atol=FD_TOL), "J is not d(pose)/dq"


def test_bias_acceleration_matches_finite_differences_of_J_v(arm):
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, v = _state(arm, rng)
        Jv_fd = (arm.jacobian(q + FD_STEP * v) - arm.jacobian(q - FD_STEP * v)) @ v / (2 * FD_STEP)
        assert np.allclose(arm.bias_acceleration(q, v), Jv_fd, atol=FD_TOL), "Jdot v is not d/dt (J v)"


def test_joint_inertia_is_spd_and_matches_rnea_columns(arm):
    rng = np.random.default_rng(2)
    q, _ = _state(arm, rng)
    L = arm.joint_inertia(q)
    assert np.array_equal(L, L.T) and np.linalg.eigvalsh(L)[0] > 0
    zero = np.zeros(arm.nv)
    g = pin.rnea(arm.model, arm.model.createData(), q, zero, zero)
    cols = [pin.rnea(arm.model, arm.model.createData(), q, zero, e) - g for e in np.eye(arm.nv)]
    assert np.allclose(L, np.array(cols).T, atol=EXACT_TOL)


def test_terms_agree_with_single_calls(arm):
    q, v = _state(arm, np.random.default_rng(3))
    t = arm.terms(q, v)
    assert np.allclose(t.J, arm.jacobian(q), atol=1e-12)
    assert np.allclose(t.bias, arm.bias_acceleration(q, v), atol=1e-12)
    assert np.allclose(t.Lambda, arm.joint_inertia(q), atol=1e-12)
    assert np.allclose(t.Gamma, arm.nonlinear_effects(q, v), atol=1e-12)


def needs_six_joints(arm):
    """Skip for an arm with fewer than 6 joints (the SO-100): J (6 x n) has no right inverse, M^Lambda (2.10) none."""
    if arm.nv < 6:
        pytest.skip(f"{arm.name} has {arm.nv} joints: no task-space inertia")


def test_task_inertia_inverse_and_dynamically_consistent_inverse(arm):
    needs_six_joints(arm)
    q, _ = _state(arm, np.random.default_rng(4))
    J, L = arm.jacobian(q), arm.joint_inertia(q)
    assert np.allclose(np.linalg.inv(arm.task_inertia(q)), J @ np.linalg.solve(L, J.T), atol=EXACT_TOL)
    Jbar = arm.dynamically_consistent_inverse(q)
    assert np.allclose(J @ Jbar, np.eye(6), atol=EXACT_TOL), "J J_bar != I"
    assert np.allclose(Jbar, np.linalg.solve(L, J.T) @ arm.task_inertia(q), atol=EXACT_TOL), "(3.82)"


def test_nullspace_projector_identities(arm):
    needs_six_joints(arm)
    q, _ = _state(arm, np.random.default_rng(5))
    N, J, L = arm.nullspace_projector(q), arm.jacobian(q), arm.joint_inertia(q)
    assert np.allclose(N @ N, N, atol=EXACT_TOL), "N is not a projector"
    assert np.allclose(J @ N, 0, atol=EXACT_TOL), "N does not map into Ker(J)"
    assert np.allclose(J @ np.linalg.solve(L, N.T), 0, atol=EXACT_TOL), "N^T torques accelerate the EE"
    assert np.allclose(L @ N, N.T @ L, atol=EXACT_TOL), "N is not Lambda-symmetric"


def test_world_axes_match_base_frame_model_appended_at_the_base(arm):
    """Pose, J, Jdot v, Lambda, Gamma equal those of the registry's base-frame model appended to
    an empty world model at ``base`` with world gravity (Pinocchio's own re-rooting)."""
    world = pin.appendModel(pin.Model(), robots.load_robot(arm.name).model, 0, TILTED)
    world.gravity = pin.Motion(arm.gravity, np.zeros(3))
    data, fid = world.createData(), world.getFrameId(arm.ee_frame)
    q, v = _state(arm, np.random.default_rng(6))
    pin.computeAllTerms(world, data, q, v)
    pin.updateFramePlacements(world, data)
    assert (data.oMf[fid].inverse() * arm.ee_pose(q)).isIdentity(1e-12), "wMee"
    assert np.allclose(arm.jacobian(q), pin.getFrameJacobian(world, data, fid, pin.LOCAL_WORLD_ALIGNED), atol=1e-12)
    assert np.allclose(arm.joint_inertia(q), np.triu(data.M) + np.triu(data.M, 1).T, atol=1e-12)
    assert np.allclose(arm.nonlinear_effects(q, v), data.nle, atol=1e-10), "gravity not in world axes"
    pin.forwardKinematics(world, data, q, v, np.zeros(arm.nv))
    bias = pin.getFrameClassicalAcceleration(world, data, fid, pin.LOCAL_WORLD_ALIGNED).vector
    assert np.allclose(arm.bias_acceleration(q, v), bias, atol=1e-12), "Jdot v"


def test_ee_state_is_pose_jacobian_and_classical_acceleration(arm):
    rng = np.random.default_rng(11)
    q, v = _state(arm, rng)
    a = rng.normal(size=arm.nv)
    wMee, J, acc = arm.ee_state(q, v, a)
    assert (wMee.inverse() * arm.ee_pose(q)).isIdentity(EXACT_TOL)
    assert np.allclose(J, arm.jacobian(q), atol=EXACT_TOL)
    assert np.allclose(acc, arm.jacobian(q) @ a + arm.bias_acceleration(q, v), atol=EXACT_TOL), "J a + Jdot v"


def test_caller_model_is_not_mutated():
    base_model = robots.load_robot("baxter_left").model
    before = pin.Model(base_model)
    arm = Arm(base_model, TILTED, "left_gripper", gravity=(0.5, -0.2, -9.7), name="baxter_left")
    assert base_model == before, "the model passed to Arm was modified"
    assert np.array_equal(arm.gravity, [0.5, -0.2, -9.7]), "the arm's gravity is the world vector given"
    assert arm.model.nframes == base_model.nframes and arm.ee_id == base_model.getFrameId("left_gripper")


def test_derived_arms_keep_base_visuals_and_own_their_data(arm):
    copy = arm.derived()
    assert copy.model is not arm.model and copy.data is not arm.data and copy.model == arm.model
    assert np.array_equal(copy.base.homogeneous, arm.base.homogeneous) and copy.ee_frame == arm.ee_frame
    q, _ = _state(arm, np.random.default_rng(12))
    assert np.array_equal(copy.ee_pose(q).homogeneous, arm.ee_pose(q).homogeneous), "same model, same pose"
    for derived in (copy, perturbed_arm(arm, mass_scale=1.1)):
        assert derived.visual_model() is arm.visual_model(), "derived arms draw the source's meshes"

    def double_first_link(model):
        model.inertias[1] = model.inertias[1] + model.inertias[1]

    heavier = arm.derived(double_first_link, name="heavier")
    assert heavier.name == "heavier" and heavier.model.inertias[1].mass == 2.0 * arm.model.inertias[1].mass
    assert arm.model == copy.model, "editing a derived arm's model changed the source"


def test_bare_arm_has_an_empty_visual_model():
    arm = Arm(robots.load_robot("panda").model, TILTED, "panda_hand_tcp")
    assert len(arm.visual_model().geometryObjects) == 0
    assert len(arm.derived().visual_model().geometryObjects) == 0


def test_singular_pose_raises_with_sigma_min():
    arm = Arm.from_robot("panda")
    with pytest.raises(SingularPoseError) as err:
        arm.task_inertia(np.zeros(7))
    assert err.value.arm == "panda" and err.value.tol == arm.singular_tol
    assert err.value.sigma_min == pytest.approx(arm.sigma_min(np.zeros(7)), abs=1e-15)
    damped = arm.task_inertia(np.zeros(7), damping=1e-2)
    assert np.all(np.isfinite(damped)) and np.linalg.eigvalsh(damped)[0] > 0


def test_regularity_test_agrees_with_singular_values():
    """check_regular_jacobians (batched Cholesky) raises exactly when an SVD finds sigma_min < tol."""
    rng = np.random.default_rng(13)
    tol = np.array([0.05, 0.1, 0.02])
    for _ in range(200):
        U, _r = np.linalg.qr(rng.normal(size=(3, 6, 6)))
        V, _r = np.linalg.qr(rng.normal(size=(3, 7, 7)))
        s = rng.uniform(0.5, 2.0, (3, 6))
        s[:, -1] = tol * rng.choice([0.0, 0.5, 0.98, 1.02, 3.0], 3)        # around the threshold
        J = U @ (s[:, :, None] * V[:, :6, :])                              # singular values s
        bad = [i for i in range(3) if s[i, -1] < tol[i]]
        if not bad:
            check_regular_jacobians(J, tol, ["a", "b", "c"])
            continue
        with pytest.raises(SingularPoseError) as err:
            check_regular_jacobians(J, tol, ["a", "b", "c"])
        i = bad[0]
        assert (err.value.arm, err.value.tol) == ("abc"[i], tol[i]), "not the first singular arm"
        assert err.value.sigma_min == pytest.approx(s[i, -1], abs=1e-14), "sigma_min of the SVD"


def test_inverse_kinematics_reaches_a_reachable_pose(arm):
    rng = np.random.default_rng(7)
    q_true, _ = _state(arm, rng)
    res = arm.inverse_kinematics(arm.ee_pose(q_true), q_true + 0.2 * rng.normal(size=arm.nq))
    assert res.success and res.residual <= 1e-10
    assert (arm.ee_pose(res.q).inverse() * arm.ee_pose(q_true)).isIdentity(1e-9)
    assert np.all(res.q >= arm.lower) and np.all(res.q <= arm.upper)


def test_unknown_robot_lists_known_ones():
    from coop_pin.model import robots
    from coop_pin.model.errors import InputError
    with pytest.raises(InputError) as err:
        Arm.from_robot("ur42")
    assert err.value.name == "robot" and err.value.value == "ur42"
    assert all(name in err.value.expected for name in robots.ROBOTS)


def test_bad_state_shape_names_the_arm():
    with pytest.raises(InputError) as err:
        Arm.from_robot("panda").jacobian(np.zeros(6))
    assert (err.value.name, err.value.value) == ("q", (6,)) and "'panda'" in err.value.expected
    with pytest.raises(InputError) as err:
        Arm(robots.load_robot("panda").model, None, "no_such_frame")
    assert (err.value.name, err.value.value) == ("ee_frame", "no_such_frame")


def test_from_urdf_locks_other_joints():
    arm = Arm.from_urdf(robots.urdf_path("panda"), [f"panda_joint{i}" for i in range(1, 8)], "panda_hand")
    assert arm.nq == 7 and arm.ee_frame == "panda_hand"
    with pytest.raises(ValueError) as err:
        Arm.from_urdf(robots.urdf_path("panda"), ["nope"], "panda_hand")
    assert err.value.name == "arm_joints" and err.value.value == "nope"


def test_baxter_base_is_the_arm_mount():
    """baxter_left's EE pose at its mount placement equals the full Baxter model's gripper pose."""
    full = pin.buildModelFromUrdf(str(robots.urdf_path("baxter_left")))
    data = full.createData()
    q_full = pin.neutral(full)
    rng = np.random.default_rng(8)
    arm = Arm.from_robot("baxter_left", base=robots.load_robot("baxter_left").urdf_M_base)
    q = rng.uniform(arm.lower, arm.upper)
    for k, name in enumerate(robots.spec("baxter_left").arm_joints):
        q_full[full.joints[full.getJointId(name)].idx_q] = q[k]
    pin.framesForwardKinematics(full, data, q_full)
    assert (data.oMf[full.getFrameId("left_gripper")].inverse() * arm.ee_pose(q)).isIdentity(1e-12)


@pytest.mark.parametrize("name", ["panda", "baxter_left"])
def test_visual_meshes_resolve(name):
    """Meshes of the reduced model resolve to files under example-robot-data's share dir."""
    from pathlib import Path
    visual = Arm.from_robot(name).visual_model()
    meshes = [g.meshPath for g in visual.geometryObjects if g.meshPath not in ("", "SPHERE", "BOX", "CYLINDER")]
    assert meshes, "no mesh geometry loaded"
    missing = [m for m in meshes if not Path(m).is_file()]
    assert not missing, f"unresolved meshes: {missing[:3]}"
