"""Single-arm control laws checked against independent formulations (no closed-chain plant).

- stiffness (2.16): gradient of the potential (3.47) by central finite differences, and the
  rotation-matrix form kappa vee(R - R^T)/2;
- impedance (2.11) equals the generic form (2.20)-(2.22);
- feedback linearization (2.5)/(2.7) and task-space tracking (2.23): closed-loop accelerations
  from Pinocchio's ABA (not the CRBA/NLE the controllers use);
- position-based impedance: (2.17) reproduces the commanded EE acceleration (Pinocchio
  classical acceleration), and the admittance settles at the static deflection K^-1 (h - h^d).
"""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import Arm, InputError
from coop_pin.control import (
    ArmMeasurement,
    ArmSetpoint,
    ImpedanceParams,
    JointGains,
    PositionBasedImpedance,
    TaskGains,
    TaskSpaceTracking,
    feedback_linearization,
    impedance_acceleration,
    joint_pd,
    kinematic_wrench,
    stiffness_wrench,
)
from coop_pin.model.perturbation import perturbed_arm

FD_STEP = 1e-6
FD_TOL = 1e-7          # central differences of a smooth potential, O(h^2) plus roundoff
ALG_TOL = 1e-12        # two algebraic formulations of the same quantity (measured 1e-14 .. 1e-13, absolute)
Q = np.array([0.1, -0.4, 0.2, -2.0, 0.1, 1.8, 0.6])


def random_pose(rng, angle=None) -> pin.SE3:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = rng.uniform(0, np.pi * 0.999) if angle is None else angle
    return pin.SE3(pin.exp3(angle * axis), rng.normal(size=3))


def potential(wMee, wMdes, k, kappa) -> float:
    """U = k/2 |dp|^2 + 2 kappa |d eps|^2 (3.47), with d eps = sin(theta/2) axis, independently
    from the rotation angle of R R_d^T: |d eps|^2 = (1 - cos theta) / 2."""
    dp = wMee.translation - wMdes.translation
    cos_t = np.clip((np.trace(wMee.rotation @ wMdes.rotation.T) - 1) / 2, -1, 1)
    return 0.5 * k * dp @ dp + kappa * (1 - cos_t)


@pytest.mark.parametrize("seed", range(6))
def test_stiffness_is_gradient_of_potential(seed):
    rng = np.random.default_rng(seed)
    wMdes, wMee = random_pose(rng), random_pose(rng)
    k, kappa = rng.uniform(10, 500), rng.uniform(1, 100)
    grad = np.zeros(6)
    for j in range(6):
        d = np.zeros(6)
        d[j] = FD_STEP
        plus = pin.SE3(pin.exp3(d[3:]) @ wMee.rotation, wMee.translation + d[:3])    # world-axes displacement
        minus = pin.SE3(pin.exp3(-d[3:]) @ wMee.rotation, wMee.translation - d[:3])
        grad[j] = (potential(plus, wMdes, k, kappa) - potential(minus, wMdes, k, kappa)) / (2 * FD_STEP)
    hK = stiffness_wrench(wMee, wMdes, k, kappa)
    assert np.allclose(hK, grad, atol=FD_TOL * max(k, kappa)), f"h^K (2.16) {hK} != grad U (3.47) {grad}"


@pytest.mark.parametrize("angle", [1e-4, 0.5, 2.0, np.pi - 1e-3])
def test_stiffness_torque_matches_rotation_matrix_form(angle):
    rng = np.random.default_rng(1)
    wMdes = random_pose(rng)
    wMee = pin.SE3(random_pose(rng, angle).rotation @ wMdes.rotation, wMdes.translation)   # R R_d^T by `angle`
    R = wMee.rotation @ wMdes.rotation.T
    expected = 30.0 * 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    tK = stiffness_wrench(wMee, wMdes, 1.0, 30.0)[3:]
    assert np.allclose(tK, expected, rtol=0, atol=ALG_TOL), f"t^K {tK} != kappa vee(R - R^T)/2 {expected}"
    assert np.isclose(np.linalg.norm(tK), 30.0 * np.sin(angle), rtol=0, atol=ALG_TOL), "|t^K| != kappa sin(theta)"


def test_impedance_acceleration_solves_2_11():
    rng = np.random.default_rng(3)
    p = ImpedanceParams()
    sp = ArmSetpoint(random_pose(rng), rng.normal(size=6), rng.normal(size=6), rng.normal(size=6))
    wMee, twist, h = random_pose(rng), rng.normal(size=6), rng.normal(size=6)
    x_dd = impedance_acceleration(p, wMee, twist, sp, h)
    lhs = p.M @ (x_dd - sp.acceleration) + p.D @ (twist - sp.twist) + stiffness_wrench(wMee, sp.pose, p.k, p.kappa)
    assert np.allclose(lhs, h - sp.wrench, rtol=0, atol=ALG_TOL), "generic form (2.20)-(2.22) does not satisfy (2.11)"
    assert np.allclose(p.M @ x_dd, kinematic_wrench(p, wMee, twist, sp) - sp.wrench + h, rtol=0, atol=ALG_TOL)


def aba_ee_acceleration(arm: Arm, q, v, tau, h):
    """Forward dynamics by Pinocchio's ABA with EE wrench h (world, at EE origin): (ddq, EE accel,
    world axes: the arm's model is rooted in the world)."""
    J = arm.jacobian(q)
    ddq = pin.aba(arm.model, arm.data, q, v, tau + J.T @ h)
    pin.forwardKinematics(arm.model, arm.data, q, v, ddq)
    return ddq, pin.getFrameClassicalAcceleration(arm.model, arm.data, arm.ee_id, pin.LOCAL_WORLD_ALIGNED).vector


def test_feedback_linearization_decouples_joints(panda):
    rng = np.random.default_rng(4)
    v, mu, h_d = rng.normal(size=7), rng.normal(size=7), rng.normal(size=6) * 5
    ctrl = panda.derived()
    tau = feedback_linearization(ctrl, Q, v, mu, -panda.jacobian(Q).T @ h_d)
    ddq, _ = aba_ee_acceleration(panda, Q, v, tau, h_d)
    assert np.allclose(ddq, mu, atol=1e-8), "exact model + payload feed-forward must give ddq = mu (2.6)"
    J = panda.jacobian(Q)
    ddq_printed, _ = aba_ee_acceleration(panda, Q, v, feedback_linearization(ctrl, Q, v, mu, J.T @ h_d), h_d)
    doubled = mu + 2 * np.linalg.solve(panda.joint_inertia(Q), J.T @ h_d)
    assert np.allclose(ddq_printed, doubled, atol=1e-8), "printed tau^d = +J^T h^d doubles the payload (erratum)"
    est = perturbed_arm(panda, mass_scale=1.2)                               # mass and inertia 20 % high
    ddq_est, _ = aba_ee_acceleration(panda, Q, v, feedback_linearization(est, Q, v, mu), np.zeros(6))
    expected = mu + np.linalg.solve(panda.joint_inertia(Q), (est.joint_inertia(Q) - panda.joint_inertia(Q)) @ mu
                                    + est.nonlinear_effects(Q, v) - panda.nonlinear_effects(Q, v))
    assert np.allclose(ddq_est, expected, atol=1e-8), "ddq != mu + Lambda^-1 ((Lambda_hat - Lambda) mu + dGamma)"
    assert np.linalg.norm(ddq_est - mu) > 1e-2, "a 20 % mass error must disturb the linearization"


def test_joint_pd_error_dynamics():
    g = JointGains.critically_damped(400.0)
    assert g.kd == pytest.approx(40.0)
    mu = joint_pd(np.ones(7), np.zeros(7), np.zeros(7), np.ones(7), np.full(7, 2.0), g)
    assert np.allclose(mu, 2.0 - 400.0 + 40.0), "(2.7): mu = a_d + K_P (q_d - q) + K_D (v_d - v)"
    for bad in (lambda: JointGains(kp=0.0, kd=1.0), lambda: JointGains.critically_damped(np.nan),
                lambda: TaskGains(kp=-1.0)):
        with pytest.raises(InputError) as err:
            bad()
        assert err.value.name == "kp"


def test_task_space_tracking_realizes_2_23_with_physical_inertia(panda):
    rng = np.random.default_rng(5)
    v, h = rng.normal(size=7) * 0.3, rng.normal(size=6) * 3
    ctrl = TaskSpaceTracking(panda.derived(), TaskGains(kp=100.0, kd=20.0))
    ctrl.reset(Q + 0.1)                                                       # posture torque is active
    sp = ArmSetpoint(random_pose(rng) * panda.ee_pose(Q), rng.normal(size=6), rng.normal(size=6), rng.normal(size=6))
    tau = ctrl(ArmMeasurement(0.0, Q, v, h), sp)
    _, x_dd = aba_ee_acceleration(panda, Q, v, tau, h)
    a = ctrl.task_acceleration(panda.ee_pose(Q), panda.jacobian(Q) @ v, sp)
    expected = a + np.linalg.solve(panda.task_inertia(Q), h - sp.wrench)
    assert np.allclose(x_dd, expected, atol=1e-7), "M^Lambda xdd != M^Lambda a - h^d + h (2.20), (2.23)"


@pytest.mark.parametrize("inverse", ["pinv", "dynamic"])
def test_position_impedance_maps_commanded_acceleration(panda, inverse):
    rng = np.random.default_rng(6)
    c = PositionBasedImpedance(panda.derived(), ImpedanceParams(), JointGains.critically_damped(1e3), 1e-3,
                               jacobian_inverse=inverse)
    c.reset(Q, rng.normal(size=7) * 0.2)
    c.rest = Q + 0.2                                                          # null-space term active
    sp = ArmSetpoint(panda.ee_pose(Q + 0.05), rng.normal(size=6), rng.normal(size=6), rng.normal(size=6))
    h = rng.normal(size=6)
    a_cmd, _ = c._commanded_acceleration(h, sp)
    pin.forwardKinematics(panda.model, panda.data, c.q_cmd, c.v_cmd, a_cmd)
    x_dd = pin.getFrameClassicalAcceleration(panda.model, panda.data, panda.ee_id, pin.LOCAL_WORLD_ALIGNED).vector
    expected = impedance_acceleration(c.params, panda.ee_pose(c.q_cmd), panda.jacobian(c.q_cmd) @ c.v_cmd, sp, h)
    assert np.allclose(x_dd, expected, atol=1e-8), "(2.17) must reproduce xdd* of (2.11) at xi*"


def test_admittance_settles_at_static_deflection(panda):
    """Constant wrench h - h^d on a still setpoint: x* - x^d -> K^-1 (h - h^d) (translation exact,
    rotation |t| = kappa sin(theta))."""
    params = ImpedanceParams(m=2.0, d=60.0, k=300.0, inertia=0.05 * np.eye(3), delta=3.0, kappa=50.0)
    c = PositionBasedImpedance(panda.derived(), params, JointGains.critically_damped(1e3), 1e-3)
    c.reset(Q)
    sp = ArmSetpoint(panda.ee_pose(Q), np.zeros(6), np.zeros(6), np.zeros(6))
    h = np.array([3.0, -1.5, 6.0, 0.5, 0.0, -1.0])
    for k in range(3000):
        c(ArmMeasurement(k * 1e-3, c.q_cmd, c.v_cmd, h), sp)
    wMc = c.commanded_pose()
    dp = wMc.translation - sp.pose.translation
    assert np.allclose(dp, h[:3] / params.k, atol=1e-5), f"translational deflection {dp} != f/k {h[:3] / params.k}"
    R = wMc.rotation @ sp.pose.rotation.T
    t = params.kappa * 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    assert np.allclose(t, h[3:], atol=1e-4), f"rotational spring torque {t} != applied torque {h[3:]}"


@pytest.mark.parametrize("name, value", [("feedforward", "bogus"), ("jacobian_inverse", "transpose"), ("dt", 0.0)])
def test_position_impedance_rejects_bad_settings(panda, name, value):
    kwargs = {"dt": 1e-3, name: value}
    with pytest.raises(InputError) as err:
        PositionBasedImpedance(panda, ImpedanceParams(), JointGains(1.0, 1.0), **kwargs)
    assert (err.value.name, err.value.value) == (name, value)
