"""The coordinator on grasp estimates (anchor=False, set_grasps) against the chapter-4 analysis.

Expected values come from :mod:`coop_pin.estimation.grasp_uncertainty`, an independent
formulation of (4.9)-(4.13) with stacked rotations and ``pinv(G)``: the coordinator's EE-frame
wrench commands, applied by arms whose true grasps differ from the estimates, must leak exactly
the internal wrench that analysis predicts, and nothing with exact estimates.
"""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin.control import ObjectCoordinator, desired_object_wrench
from coop_pin.control.tasks import make_oscillation, make_task
from coop_pin.estimation.grasp_uncertainty import (
    estimated_internal_wrench,
    external_wrench_leak,
    internal_wrench_leak,
    split_wrench,
    stacked_rotation,
)
from coop_pin.model.errors import InputError
from coop_pin.model.grasp import relative_constraint_matrix, relative_constraint_vector
from coop_pin.model.system import RigidObject

ALG_TOL = 1e-12   # absolute, rtol=0: the measured differences lie between 1e-14 and 1e-13
GRAVITY = np.array([0.0, 0.0, -9.81])


def _blocks(x, R):
    """Every 3-block of x (6N,) rotated by R."""
    return (np.asarray(x).reshape(-1, 3) @ R.T).ravel()


def _grasps(N, seed=0):
    rng = np.random.default_rng(seed)
    true = [pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3) * 0.3) for _ in range(N)]
    bias = [pin.SE3(pin.exp3(0.3 * rng.normal(size=3) / np.sqrt(3)), 0.03 * rng.normal(size=3) / np.sqrt(3))
            for _ in range(N)]
    return true, [M * B for M, B in zip(true, bias)]


def _coordinator(grasps, task):
    c = ObjectCoordinator(task, RigidObject(3.0, np.diag([0.09, 0.09, 0.18])), grasps, GRAVITY, anchor=False)
    c.start([pin.SE3.Identity()] * len(grasps))
    return c


def _leak(c, true, t):
    """Internal part, under the true grasps, of the coordinator's EE-frame commands, object axes."""
    sps, R_o = c(t), c.task(t).pose.rotation
    h_ee = np.concatenate([-_blocks(sp.wrench, sp.pose.rotation.T) for sp in sps])
    r, oR = np.array([M.translation for M in true]), np.array([M.rotation for M in true])
    return split_wrench(r, oR, h_ee), _blocks(desired_object_wrench(c.object, c.task(t), GRAVITY), R_o.T)


@pytest.mark.parametrize("N", [2, 3])
def test_biased_coordination_leak_equals_analysis_4_13(N):
    true, hat = _grasps(N, N)
    task = make_task("lift", pin.SE3(pin.exp3(np.array([0.1, -0.2, 0.3])), np.array([0.5, 0.0, 0.45])))
    c = _coordinator(hat, task)
    leak, h_o = _leak(c, true, 1.3)
    predicted = external_wrench_leak(np.array([M.translation for M in true]), np.array([M.rotation for M in true]),
                                     np.array([M.translation for M in hat]), np.array([M.rotation for M in hat]), h_o)
    assert np.linalg.norm(predicted.internal) > 0.1, "the case must leak for the comparison to mean anything"
    assert np.allclose(leak.internal, predicted.internal, rtol=0, atol=ALG_TOL), "leak != (4.13) under the true grasp"
    assert np.allclose(leak.object_wrench, predicted.object_wrench, rtol=0, atol=ALG_TOL), "(I + U) h_o^d of (4.11)"
    c.set_grasps(true)
    exact, _ = _leak(c, true, 1.3)
    assert np.allclose(exact.internal, 0.0, rtol=0, atol=ALG_TOL)
    assert np.allclose(exact.object_wrench, h_o, rtol=0, atol=ALG_TOL)


def test_setpoint_poses_follow_the_estimates():
    true, hat = _grasps(3)
    task = make_task("rotate", pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.45])))
    c = _coordinator(hat, task)
    for M, sp in zip(hat, c(1.0)):
        assert np.allclose((task(1.0).pose * M).homogeneous, sp.pose.homogeneous, rtol=0, atol=ALG_TOL)
    c.set_grasps(true)
    for M, sp in zip(true, c(1.0)):
        assert np.allclose((task(1.0).pose * M).homogeneous, sp.pose.homogeneous, rtol=0, atol=ALG_TOL)


def test_set_grasps_refused_when_anchored_and_wrong_count_named():
    true, _ = _grasps(2)
    task = make_task("hold", pin.SE3.Identity())
    anchored = ObjectCoordinator(task, RigidObject(1.0, np.eye(3)), true, GRAVITY)
    with pytest.raises(InputError) as e:
        anchored.set_grasps(true)
    assert e.value.name == "anchor"
    with pytest.raises(InputError) as e:
        _coordinator(true, task).set_grasps(true[:1])
    assert e.value.name == "grasps"


@pytest.mark.parametrize("name", ["wobble", "swing"])
def test_oscillation_twist_and_acceleration_are_finite_differences(name):
    task = make_oscillation(name, pin.SE3(pin.exp3(np.array([0.2, 0.1, -0.3])), np.array([0.5, 0.0, 0.45])), 4.0)
    h = 1e-5
    for t in (0.0, 0.37, 1.9):
        sp, sm, s0 = task(t + h), task(t - h), task(t)
        w_fd = pin.log3(sp.pose.rotation @ sm.pose.rotation.T) / (2 * h)
        dw_fd = (sp.twist[3:] - sm.twist[3:]) / (2 * h)
        assert np.allclose(s0.twist[3:], w_fd, atol=1e-6) and np.allclose(s0.acceleration[3:], dw_fd, atol=1e-5)
        assert np.allclose(s0.twist[:3], 0.0) and np.allclose(sp.pose.translation, task.wMo0.translation)
    assert np.allclose(task(0.0).pose.homogeneous, task.wMo0.homogeneous) and np.allclose(task(0.0).twist, 0.0)
    w = np.array([task(t).twist[3:] for t in np.linspace(0.1, 3.9, 40)])
    fixed_axis = np.allclose(np.cross(w, w[:1]), 0.0, atol=1e-12)
    assert fixed_axis == (name == "swing")


def test_make_oscillation_names_bad_input():
    for kw, name in ((dict(name="spin", T=1.0), "name"), (dict(name="wobble", T=0.0), "T")):
        with pytest.raises(InputError) as e:
            make_oscillation(wMo0=pin.SE3.Identity(), **kw)
        assert e.value.name == name


def _blended(hat, task, poses0, blend):
    c = ObjectCoordinator(task, RigidObject(3.0, np.diag([0.09, 0.09, 0.18])), hat, GRAVITY, anchor=False, blend=blend)
    c.start(poses0)
    return c


def test_start_blend_goes_from_measured_poses_to_the_estimates_smoothly():
    """The ramp starts at the measured EE poses at rest (relative to the task), ends on the
    estimate-based setpoints of a blend-free coordinator, and its twists and classical
    accelerations (2.31)-(2.32) are the finite differences of its poses and twists."""
    true, hat = _grasps(3, 4)
    task = make_oscillation("wobble", pin.SE3(pin.exp3(np.array([0.2, 0.1, -0.3])), np.array([0.5, 0.0, 0.45])), 4.0)
    poses0 = [task(0.0).pose * M for M in true]
    c, plain = _blended(hat, task, poses0, 1.5), _coordinator(hat, task)
    for sp, M in zip(c(0.0), poses0):
        assert np.allclose(sp.pose.homogeneous, M.homogeneous, rtol=0, atol=ALG_TOL), "starts at the measured pose"
        assert np.allclose(sp.twist, 0.0, rtol=0, atol=ALG_TOL), "at rest (the wobble starts at rest)"
    for a, b in zip(c(1.5), plain(1.5)):
        assert np.allclose(a.pose.homogeneous, b.pose.homogeneous, rtol=0, atol=ALG_TOL)
        assert np.allclose(a.twist, b.twist, rtol=0, atol=ALG_TOL)
        assert np.allclose(a.acceleration, b.acceleration, rtol=0, atol=ALG_TOL)
    h = 1e-5
    for t in (0.2, 0.75, 1.3):
        for sp, sm, s0 in zip(c(t + h), c(t - h), c(t)):
            v_fd = (sp.pose.translation - sm.pose.translation) / (2 * h)
            w_fd = pin.log3(sp.pose.rotation @ sm.pose.rotation.T) / (2 * h)
            assert np.allclose(s0.twist, np.concatenate([v_fd, w_fd]), atol=1e-6), "twist != d/dt pose"
            assert np.allclose(s0.acceleration, (sp.twist - sm.twist) / (2 * h), atol=1e-5), "acc != d/dt twist"


def test_start_blend_input_named():
    true, _ = _grasps(2)
    task = make_task("hold", pin.SE3.Identity())
    for kw in (dict(blend=-1.0), dict(blend=float("nan")), dict(blend=1.0, anchor=True)):
        with pytest.raises(InputError) as e:
            ObjectCoordinator(task, RigidObject(1.0, np.eye(3)), true, GRAVITY, **{"anchor": False, **kw})
        assert e.value.name == "blend"


def _internal_command_leak(hat, true, task, z, t):
    """The part of the coordinator's EE-frame commands that its internal wrench command z (3.84)
    adds, split under the true grasps (the load distribution's leak subtracted)."""
    with_z = ObjectCoordinator(task, RigidObject(3.0, np.diag([0.09, 0.09, 0.18])), hat, GRAVITY, z=z, anchor=False)
    with_z.start([pin.SE3.Identity()] * len(hat))
    leak, _ = _leak(with_z, true, t)
    base, _ = _leak(_coordinator(hat, task), true, t)
    return leak.object_wrench - base.object_wrench, leak.internal - base.internal


def _accelerations_for_multiplier(M, r_hat, oR_hat, omega, z):
    """EE-frame accelerations for which (4.12)'s multiplier ``(A M^-1 A^T)^-1 (b - A calR^T xdd)`` is z."""
    A, b = relative_constraint_matrix(r_hat), relative_constraint_vector(r_hat, omega)
    xdd_o = np.linalg.pinv(A) @ (b - A @ np.linalg.solve(M, A.T) @ z)
    return stacked_rotation(oR_hat) @ xdd_o


@pytest.mark.parametrize("N", [2, 3])
def test_biased_internal_wrench_command_leak_equals_analysis_4_12(N):
    """The coordinator's internal wrench command ``A(^o r_hat)^T z`` (3.84), sent as EE-frame
    wrenches through the estimated orientations, is (4.12)'s ``h_int_hat`` for the accelerations
    whose multiplier is z; under the true grasps it leaks out of ker G(r) exactly as
    :func:`~coop_pin.estimation.grasp_uncertainty.internal_wrench_leak` predicts, and not at all
    with exact estimates (Theorem 2)."""
    true, hat = _grasps(N, 10 + N)
    rng = np.random.default_rng(N)
    z, omega = rng.normal(size=6 * (N - 1)), rng.normal(size=3)
    L = rng.normal(size=(6 * N, 6 * N))
    M = L @ L.T + 6 * N * np.eye(6 * N)
    task = make_task("lift", pin.SE3(pin.exp3(np.array([0.1, -0.2, 0.3])), np.array([0.5, 0.0, 0.45])))
    object_wrench, internal = _internal_command_leak(hat, true, task, z, 1.3)
    r, oR = np.array([M_.translation for M_ in true]), np.array([M_.rotation for M_ in true])
    r_hat, oR_hat = np.array([M_.translation for M_ in hat]), np.array([M_.rotation for M_ in hat])
    xdd = _accelerations_for_multiplier(M, r_hat, oR_hat, omega, z)
    assert np.allclose(estimated_internal_wrench(M, r_hat, oR_hat, omega, xdd), relative_constraint_matrix(r_hat).T @ z,
                       atol=ALG_TOL), "(4.12) at these accelerations is A_hat^T z"
    predicted = internal_wrench_leak(M, r, oR, r_hat, oR_hat, omega, xdd)
    assert np.linalg.norm(predicted.object_wrench) > 0.1, "the case must leak for the comparison to mean anything"
    assert np.allclose(object_wrench, predicted.object_wrench, atol=ALG_TOL), "net object wrench != (4.12) leak"
    assert np.allclose(internal, predicted.internal, atol=ALG_TOL), "ker G(r) part != (4.12) under the true grasp"
    exact_wrench, _ = _internal_command_leak(true, true, task, z, 1.3)
    assert np.allclose(exact_wrench, 0.0, atol=ALG_TOL), "exact estimates: A^T z is internal (Theorem 2)"


def test_common_grasp_shift_leaves_4_12_internal():
    """A(r) depends on the grasp vectors only through ``r_i - r_j`` (3.7), so estimates shifted
    by one common vector (a misplaced COM, exact orientations) leave (4.12)'s internal command
    internal; the load distribution (4.13) then squeezes nothing either, but its net wrench is
    off (``G(r) G^+(r + c)`` is the transport of the wrench by -c, not I)."""
    true, _ = _grasps(3, 7)
    hat = [pin.SE3(M.rotation, M.translation + np.array([0.02, -0.03, 0.01])) for M in true]
    task = make_task("lift", pin.SE3(pin.exp3(np.array([0.1, -0.2, 0.3])), np.array([0.5, 0.0, 0.45])))
    z = np.random.default_rng(7).normal(size=12)
    object_wrench, internal = _internal_command_leak(hat, true, task, z, 1.3)
    assert np.allclose(object_wrench, 0.0, atol=ALG_TOL), "(4.12)'s command must not reach the object"
    assert np.linalg.norm(internal) > 0.1, "it still squeezes: the comparison means something"
    load, h_o = _leak(_coordinator(hat, task), true, 1.3)
    assert np.allclose(load.internal, 0.0, atol=ALG_TOL), "(4.13) under a common shift: no squeeze"
    assert np.linalg.norm(load.object_wrench - h_o) > 0.1, "(4.13) under a common shift: the net torque is off"
