"""The one IK and the one closure error (coop_pin.model.ik), checked independently.

Expected values: forward kinematics of the returned configuration compared with the target by
translation distance and rotation angle; the closed-form left Jacobian of SO(3) for the
closure error's linear part; finite differences of the error along a joint motion against
the world-axes EE twist J v; joint limits for every restart.
"""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import Arm, UnreachableGraspError, load_scenario
from coop_pin.model.ik import closure_error, closure_residual, random_configuration, solve_ik
from coop_pin.sim.simulator import project_position

ROBOTS = Path(__file__).resolve().parents[1] / "robots"
IK_TOL = 1e-12          # residual asked of the solver (m and rad mixed)
FK_TOL = 1e-11          # |p - p_des| (m) and rotation angle (rad) of the forward kinematics
FD_STEP, FD_TOL = 1e-6, 1e-8
BASE = pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.2, 2.0), np.array([0.4, -0.7, 0.2]))   # a tilted, turned mount


def _pose_gap(a: pin.SE3, b: pin.SE3):
    """Translation distance (m) and rotation angle (rad) between two placements, without log6."""
    cos = np.clip((np.trace(a.rotation.T @ b.rotation) - 1) / 2, -1.0, 1.0)
    return float(np.linalg.norm(a.translation - b.translation)), float(np.arccos(cos))


def _left_jacobian(phi):
    """V(phi) = I + (1 - cos t)/t^2 S + (t - sin t)/t^3 S^2, t = |phi|: the left Jacobian of SO(3)."""
    t, S = np.linalg.norm(phi), pin.skew(phi)
    return np.eye(3) + (1 - np.cos(t)) / t**2 * S + (t - np.sin(t)) / t**3 * S @ S


@pytest.fixture(scope="module")
def arms():
    return [Arm.from_robot(name, BASE) for name in ("panda", "xarm7", "baxter_left")]


def test_closure_error_is_the_world_axes_screw_between_the_placements():
    """e = [V(phi)^-1 (p - p_des); phi], phi = log3(R R_des^T); ||e|| is frame-invariant."""
    rng = np.random.default_rng(0)
    for _ in range(20):
        wMdes = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
        wMee = pin.SE3(pin.exp3(0.8 * rng.normal(size=3)) @ wMdes.rotation, wMdes.translation + rng.normal(size=3))
        e = closure_error(wMee, wMdes)
        phi = pin.log3(wMee.rotation @ wMdes.rotation.T)
        assert np.allclose(e[3:], phi, atol=1e-12), "rotational part is not log3(R R_des^T)"
        assert np.allclose(_left_jacobian(phi) @ e[:3], wMee.translation - wMdes.translation, atol=1e-12)
        aMw = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))      # another world frame
        e_a = closure_error(aMw * wMee, aMw * wMdes)
        assert np.allclose(e_a, np.kron(np.eye(2), aMw.rotation) @ e, atol=1e-12), "not a world-axes vector"
        assert closure_residual(wMee, wMdes) == pytest.approx(np.linalg.norm(e), rel=1e-14)


def test_closure_error_rate_is_the_ee_twist(arms):
    """At a closed grasp the rate of e along a joint motion is the world-axes EE twist J v (Baumgarte)."""
    rng = np.random.default_rng(1)
    for arm in arms:
        q, v = 0.5 * (arm.lower + arm.upper), rng.normal(size=arm.nv)
        wMdes = arm.ee_pose(q)
        e_dot = (closure_error(arm.ee_pose(q + FD_STEP * v), wMdes)
                 - closure_error(arm.ee_pose(q - FD_STEP * v), wMdes)) / (2 * FD_STEP)
        assert np.allclose(e_dot, arm.jacobian(q) @ v, atol=FD_TOL), f"{arm.name}: de/dt != J v"


def test_ik_reaches_reachable_targets_by_forward_kinematics(arms):
    """Targets from forward kinematics of random configurations, solved from 0.3 rad away."""
    rng = np.random.default_rng(2)
    for arm in arms:
        for _ in range(5):
            q_true = random_configuration(arm, rng)
            target = arm.ee_pose(q_true)
            res = arm.inverse_kinematics(target, np.clip(q_true + 0.3 * rng.normal(size=arm.nq), arm.lower, arm.upper))
            dist, angle = _pose_gap(arm.ee_pose(res.q), target)
            assert res.success and res.residual <= IK_TOL, f"{arm.name}: residual {res.residual:.1e}"
            assert dist <= FK_TOL and angle <= FK_TOL, f"{arm.name}: FK of the IK result misses by {dist}, {angle}"
            assert np.all(res.q >= arm.lower) and np.all(res.q <= arm.upper), f"{arm.name}: outside limits"
            assert res.residual == pytest.approx(closure_residual(arm.ee_pose(res.q), target), abs=1e-15)


def test_restarts_draw_valid_configurations_within_limits(arms):
    """An unreachable target exhausts every restart; each run stays within the joint limits."""
    arm = arms[0]
    far = pin.SE3(np.eye(3), BASE.translation + np.array([3.0, 0.0, 0.0]))     # 3 m away: out of reach
    res = arm.inverse_kinematics(far, restarts=3, max_iter=30)
    assert not res.success and res.residual > 1.0 and res.iterations == 30
    assert np.all(res.q >= arm.lower) and np.all(res.q <= arm.upper)
    rng = np.random.default_rng(3)
    for a in arms:
        for _ in range(50):
            q = random_configuration(a, rng)
            assert np.all(q >= a.lower) and np.all(q <= a.upper), f"{a.name}: sample outside limits"


def test_random_configuration_normalizes_unbounded_joints():
    """A continuous joint (unit complex, no finite limits) gets a point on the unit circle."""
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelRUBZ(), pin.SE3.Identity(), "wheel")
    model.addJoint(j, pin.JointModelRX(), pin.SE3.Identity(), "hinge")
    model.lowerPositionLimit = np.array([-np.inf, -np.inf, -0.5])
    model.upperPositionLimit = np.array([np.inf, np.inf, 0.5])
    arm = SimpleNamespace(model=model, lower=model.lowerPositionLimit, upper=model.upperPositionLimit)
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = random_configuration(arm, rng)
        assert abs(np.hypot(q[0], q[1]) - 1.0) < 1e-14 and -0.5 <= q[2] <= 0.5


def test_ik_without_limits_does_not_clip():
    """within_limits=False (the projection) keeps iterates outside the limits where the start is."""
    arm = Arm.from_robot("panda")
    q0 = 0.5 * (arm.lower + arm.upper)
    q0[0] = arm.upper[0] + 0.1                                  # a simulated state past a limit
    target = arm.ee_pose(q0)
    res = solve_ik(arm, target, q0 + 1e-4, tol=IK_TOL, within_limits=False)
    assert res.success and res.q[0] > arm.upper[0], "the plain iteration must not clip"


def test_close_chain_reports_an_unreachable_grasp():
    system = load_scenario(ROBOTS / "dual_panda_beam.toml")
    far = pin.SE3(np.eye(3), np.array([0.5, 0.0, 3.0])) * system.object_pose0      # 3 m up
    with pytest.raises(UnreachableGraspError) as err:
        system.close_chain(object_pose=far)
    assert err.value.index == 0 and err.value.arm == "panda" and err.value.residual > err.value.tol == 1e-10


def test_projection_closes_the_chain_with_a_small_step():
    """project_position: arm 1 kept, arms 2..N on their grasps, moved by about the perturbation."""
    system = load_scenario(ROBOTS / "tri_hetero_plate.toml")
    rng = np.random.default_rng(5)
    q = [qi + 1e-6 * rng.normal(size=qi.shape) for qi in system.q0]
    out = project_position(system, q)
    assert np.array_equal(out[0], q[0]), "arm 1 carries the object: it must not move"
    res = system.closure_residual(out)
    assert res.max() <= 1e-13, f"closure residual after projection {res}"
    assert max(np.abs(a - b).max() for a, b in zip(out, q)) < 1e-4
