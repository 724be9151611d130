"""External object wrench h_tilde_o (2.25), (2.28) in all three formulations, and the cheap
pieces of the Gauss path (regularity by a trace bound, grasp blocks by a linear map) checked
against their plain definitions."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from coop_pin.dynamics import constrained_dynamics, stack_for
from coop_pin.dynamics.pinocchio_ref import chain_for
from coop_pin.dynamics.regularity import regular_by_trace_bound
from coop_pin.dynamics.system import load_scenario
from coop_pin.model.errors import InputError, SingularPoseError
from coop_pin.model.grasp import grasp_blocks, grasp_blocks_and_bias, grasp_matrix
from coop_pin.model.spatial import skew

ROBOTS = Path(__file__).resolve().parents[1] / "robots"
SCENARIOS = ("dual_panda_beam", "dual_baxter_box", "tri_hetero_plate")
TOL_KKT, TOL_PIN = 1e-9, 1e-8          # as in test_dynamics.py
N_STATES = 20


@pytest.fixture(scope="module", params=SCENARIOS)
def system(request):
    return load_scenario(ROBOTS / f"{request.param}.toml")


def rel(a, b):
    return np.abs(np.asarray(a) - np.asarray(b)).max() / max(np.abs(b).max(), 1e-300)


def random_states(system, n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        wMo = system.object_pose0 * pin.exp6(np.concatenate([rng.uniform(-0.03, 0.03, 3), rng.uniform(-0.05, 0.05, 3)]))
        q = system.close_chain(q_guess=system.q0, object_pose=wMo)
        v = system.project_velocity(q, [rng.normal(scale=0.5, size=a.nv) for a in system.arms])
        tau = [rng.uniform(-0.3, 0.3, a.nv) * a.effort_limit for a in system.arms]
        yield q, v, tau, np.concatenate([rng.normal(scale=20.0, size=3), rng.normal(scale=3.0, size=3)])


def test_three_methods_agree_with_an_object_wrench(system):
    """Random consistent states and random object wrenches: kkt and pinocchio vs gauss, and
    h_o + G h = 0 (2.43) still holds (h_o is the arms' wrench on the object only)."""
    for q, v, tau, w in random_states(system, N_STATES, seed=7):
        ref = constrained_dynamics(system, q, v, tau, method="gauss", object_wrench=w)
        free = constrained_dynamics(system, q, v, tau, method="gauss")
        assert rel(ref.object_acceleration, free.object_acceleration) > 1e-3, "the wrench must act"
        for m, tol in (("kkt", TOL_KKT), ("pinocchio", TOL_PIN)):
            other = constrained_dynamics(system, q, v, tau, method=m, object_wrench=w)
            for name in ("wrenches", "object_acceleration", "object_wrench"):
                assert rel(getattr(other, name), getattr(ref, name)) <= tol, f"{system.name}: {name} gauss vs {m}"
            assert rel(np.concatenate(other.ddq), np.concatenate(ref.ddq)) <= tol, f"{system.name}: ddq gauss vs {m}"
            G = grasp_matrix(system.grasp_vectors(system.object_pose(q)))
            h = other.wrenches.ravel()
            assert np.abs(other.object_wrench + G @ h).max() <= 1e-9 * np.abs(h).max(), f"{m}: h_o + G h != 0"


@pytest.mark.parametrize("method", ["gauss", "kkt", "pinocchio"])
def test_object_wrench_that_carries_the_weight_leaves_the_arms_unloaded(system, method):
    """Statics: h_tilde_o = [-m g; 0] holds the object up by itself, so with gravity torques
    tau_i = Gamma_i(q, 0) (each arm holding only itself) nothing accelerates and h = 0.
    Without the wrench the same torques let the chain sag."""
    q, v = system.q0, [np.zeros(a.nv) for a in system.arms]
    tau = [a.nonlinear_effects(qi, vi) for a, qi, vi in zip(system.arms, q, v)]
    weight = system.object.mass * np.asarray(system.gravity, float)
    cd = constrained_dynamics(system, q, v, tau, method=method, object_wrench=np.concatenate([-weight, np.zeros(3)]))
    scale = system.object.mass * np.linalg.norm(system.gravity)
    assert np.abs(np.concatenate(cd.ddq)).max() <= 1e-8, f"{method}: arms accelerate"
    assert np.abs(cd.object_acceleration).max() <= 1e-8, f"{method}: object accelerates"
    assert np.abs(cd.wrenches).max() <= 1e-8 * scale, f"{method}: arms carry load {np.abs(cd.wrenches).max():.1e}"
    sag = constrained_dynamics(system, q, v, tau, method=method)
    assert sag.object_acceleration[2] < -0.1, f"{method}: without the wrench the object must sag"


def test_free_flyer_force_through_tau_equals_pinocchio_fext_in_local_frame():
    """constraintDynamics (Python, Pinocchio 4.1) takes no fext; the object wrench enters as the
    free-flyer's generalized force [R^T f; R^T t]. On the unconstrained combined model that
    equals ABA with fext on the object joint in its LOCAL frame."""
    system = load_scenario(ROBOTS / "dual_panda_beam.toml")
    ch = chain_for(system)
    model, data, n = ch.model, ch.model.createData(), ch.n
    rng = np.random.default_rng(3)
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    v, tau = rng.normal(size=model.nv), rng.normal(size=model.nv)
    w = np.array([3.0, -2.0, 5.0, 0.4, 0.1, -0.7])
    R = pin.Quaternion(q[n + 3:]).toRotationMatrix()            # XYZQUAT (x, y, z, w)
    fext = pin.StdVec_Force()
    for _ in range(model.njoints):
        fext.append(pin.Force.Zero())
    fext[model.getJointId("object")] = pin.Force(R.T @ w[:3], R.T @ w[3:])
    expected = pin.aba(model, data, q, v, tau, fext).copy()
    tau_w = tau.copy()
    tau_w[n:n + 3] += R.T @ w[:3]
    tau_w[n + 3:] += R.T @ w[3:]
    assert np.allclose(pin.aba(model, data, q, v, tau_w), expected, rtol=1e-12, atol=1e-10)


def test_bad_object_wrench_is_rejected():
    system = load_scenario(ROBOTS / "dual_panda_beam.toml")
    z = [np.zeros(7)] * 2
    for bad in (np.zeros(5), [0, 0, np.inf, 0, 0, 0], "push"):
        with pytest.raises(InputError) as e:
            system.constrained_dynamics(system.q0, z, z, object_wrench=bad)
        assert e.value.name == "object_wrench" and e.value.value is bad


def test_trace_bound_never_accepts_a_singular_arm_and_gauss_raises_exactly_at_singular_poses():
    """Random poses over the joint ranges with singular_tol raised to 0.01 (about 5 % of the
    arm poses fall below it, about half of the arm pairs pass the bound): whenever the trace
    bound of the Gauss path accepts a pose, the SVD of every J_i agrees; gauss raises
    SingularPoseError iff some sigma_min(J_i) < tol, also where only the exact test decides."""
    system = load_scenario(ROBOTS / "dual_panda_beam.toml")
    tol = 0.01
    for arm in system.arms:
        arm.singular_tol = tol
    stack = stack_for(system)
    rng = np.random.default_rng(11)
    z = [np.zeros(7)] * 2
    counts = {"accepted": 0, "singular": 0, "exact test, regular": 0}
    for _ in range(200):
        q = [a.lower + rng.uniform(size=a.nv) * (a.upper - a.lower) for a in system.arms]
        smin = [np.linalg.svd(a.jacobian(qi), compute_uv=False)[-1] for a, qi in zip(system.arms, q)]
        J = np.array([a.jacobian(qi) for a, qi in zip(system.arms, q)])
        Linv = np.array([np.linalg.inv(a.joint_inertia(qi)) for a, qi in zip(system.arms, q)])
        M = np.linalg.inv(J @ Linv @ J.transpose(0, 2, 1))
        singular = min(smin) < tol
        if regular_by_trace_bound(stack, M, Linv):
            counts["accepted"] += 1
            assert not singular, f"trace bound accepted sigma_min = {min(smin):.3f} < {tol}"
        else:
            counts["singular" if singular else "exact test, regular"] += 1
        if singular:
            with pytest.raises(SingularPoseError, match="singular pose"):
                constrained_dynamics(system, q, z, z, method="gauss")
        else:
            constrained_dynamics(system, q, z, z, method="gauss")
    assert counts["accepted"] > 50 and counts["singular"] > 5 and counts["exact test, regular"] > 5, counts


def test_grasp_blocks_by_linear_map_equal_the_grasp_module():
    system = load_scenario(ROBOTS / "tri_hetero_plate.toml")
    rng = np.random.default_rng(4)
    r, w = rng.normal(size=(system.N, 3)), rng.normal(size=3)
    Gb, b = grasp_blocks_and_bias(r, skew(w))
    assert np.array_equal(Gb, grasp_blocks(r)), "G_i by the linear map differ from coop_pin.model.grasp.grasp_blocks"
    expected = np.hstack([np.cross(w, np.cross(w, r)), np.zeros((system.N, 3))])   # w x (w x r_i) = S(w)^2 r_i
    assert np.allclose(b, expected, rtol=0, atol=1e-13), "b_i differ from w x (w x r_i)"
