"""The analysis' task-space model (3.35) against the dynamics package's object-level Gauss model
(2.46)-(2.47) driven by impedance end effectors (2.21)-(2.22) with gravity compensation."""

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import block_diag

from coop_pin.analysis import moore_penrose, simulate_task_space, stiffness_wrench
from coop_pin.dynamics.object_level_model import ObjectLevelModel, ObjectState
from coop_pin.model.errors import InputError
from coop_pin.model.spatial import quat_wxyz, transport_twist
from coop_pin.sim.integrators import solve_ivp_step
from coop_pin.sim.object_level_stepping import simulate_object_level
from test_analysis_stability import asymmetric_model

DT, DURATION = 0.004, 0.8
ORDER_STEPS, ORDER_T = (0.02, 0.01, 0.005), 0.5    # s: the steps halved, and the span
RK4_RATIO = (13.0, 19.0)                           # order 4: 16 per halving (measured 17.7, 16.8)


def _impedance_h_sigma(model, gravity):
    """EE wrenches h_i^Sigma = -D_i xd_i - h_i^K - h_i^d (2.21)-(2.22), x^d const, h_o^d = h_g."""
    h_g = np.concatenate([-model.m_o * gravity, np.zeros(3)])

    def h_sigma(_t, s):
        R = s.rotation
        wMo, r = pin.SE3(R, s.p), model.o_r @ R.T
        h_d = -(moore_penrose(r) @ h_g).reshape(-1, 6)
        out = []
        for i in range(len(r)):
            hK = stiffness_wrench(wMo, model.wMo_eq, model.o_r[i:i + 1], model.k[i:i + 1], model.kappa[i:i + 1])
            hK[3:] -= np.cross(r[i], hK[:3])                       # about EE i's origin
            D_i = block_diag(model.d[i] * np.eye(3), model.delta[i] * np.eye(3))
            out.append(-D_i @ transport_twist(s.twist, r[i]) - hK - h_d[i])
        return np.array(out)
    return h_sigma


def test_task_space_model_matches_object_level_gauss_model():
    model = asymmetric_model()
    gravity = np.array([0.0, 0.0, -9.81])
    wMo0 = pin.SE3(pin.exp3(np.array([0.3, -0.4, 0.2])) @ model.wMo_eq.rotation,
                   model.wMo_eq.translation + np.array([0.05, -0.03, 0.08]))
    xd0 = np.array([0.1, 0.0, -0.2, 0.5, -0.3, 0.4])
    ours = simulate_task_space(model, wMo0, xd0, None, DT, DURATION)
    M_ee = np.array([block_diag(mi * np.eye(3), Ji) for mi, Ji in zip(model.m, model.J)])
    gauss = ObjectLevelModel(model.m_o, model.o_J_o, model.o_r, M_ee, gravity=gravity)
    state0 = ObjectState(wMo0.translation.copy(), quat_wxyz(wMo0.rotation), xd0.copy())
    run = simulate_object_level(gauss, state0, _impedance_h_sigma(model, gravity), DURATION, DT)
    end = pin.XYZQUATToSE3(run.object_pose[-1])
    assert np.linalg.norm(ours.pose[-1].translation - end.translation) < 1e-7, "positions differ"
    assert np.linalg.norm(pin.log3(ours.pose[-1].rotation.T @ end.rotation)) < 1e-7, "orientations differ"
    assert np.abs(ours.twist[-1] - run.object_twist[-1]).max() < 1e-6, "twists differ"


def test_task_space_step_is_fourth_order_when_the_rotation_axis_turns():
    """From a twist off every principal axis (the axis turns under the springs and the
    gyroscopic torque), the final pose and twist against DOP853 on ``(p, R, xd)`` with R as nine
    numbers: the error ratio per halved step is ~16 in the orientation too (dexp^-1 on every stage;
    the plain retraction gives 4 here)."""
    model = asymmetric_model()
    wMo0 = pin.SE3(pin.exp3(np.array([0.3, -0.4, 0.2])) @ model.wMo_eq.rotation,
                   model.wMo_eq.translation + np.array([0.05, -0.03, 0.08]))
    xd0 = np.array([0.1, 0.0, -0.2, 2.5, -1.3, 1.4])

    def f(_t, x):
        R, xd = x[3:12].reshape(3, 3), x[12:]
        return np.concatenate([xd[:3], (pin.skew(xd[3:]) @ R).ravel(),
                               model.acceleration(pin.SE3(R, x[:3]), xd, np.zeros(6))])
    ref = solve_ivp_step(f, 0.0, np.concatenate([wMo0.translation, wMo0.rotation.ravel(), xd0]), ORDER_T,
                         "DOP853", 1e-13, 1e-14)
    errors = []
    for dt in ORDER_STEPS:
        end = simulate_task_space(model, wMo0, xd0, None, dt, ORDER_T)
        errors.append([np.linalg.norm(pin.log3(end.pose[-1].rotation.T @ ref[3:12].reshape(3, 3))),
                       np.linalg.norm(end.pose[-1].translation - ref[:3]), np.abs(end.twist[-1] - ref[12:]).max()])
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((RK4_RATIO[0] < ratios) & (ratios < RK4_RATIO[1])), f"orientation, position, twist: {ratios}"


@pytest.mark.parametrize("dt, duration, name", [(0.0, 1.0, "dt"), (np.nan, 1.0, "dt"), (0.1, 0.05, "duration")])
def test_bad_step_is_named(dt, duration, name):
    model = asymmetric_model()
    with pytest.raises(InputError) as err:
        simulate_task_space(model, model.wMo_eq, np.zeros(6), None, dt, duration)
    assert err.value.name == name
