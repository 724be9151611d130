"""Closed-chain dynamics: Gauss (2.47) vs the joint-space DAE (2.58) vs Pinocchio's constraintDynamics.

Expected values come from independent formulations (three solvers, the printed dense
(2.47), Lemma 1's closed form) or from statics (a known load distribution).
"""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import block_diag

from coop_pin.dynamics import chain_terms, constrained_dynamics, interaction_wrenches_dense, interaction_wrenches_lemma1
from coop_pin.dynamics.system import load_scenario
from coop_pin.model.errors import InputError, SingularPoseError
from coop_pin.model.grasp import constraint_matrix, constraint_vector, grasp_matrix
from interleaved import in_two_threads

ROBOTS = Path(__file__).resolve().parents[1] / "robots"
SCENARIOS = ("dual_panda_beam", "dual_baxter_box", "tri_hetero_plate")
N_STATES = 200
# Tolerances 15-25x the worst measured over every state of every test (compiled and reference Gauss alike)
TOL_KKT = 5e-12          # max |x_gauss - x_kkt| / max |x|; measured 3.2e-13
TOL_PIN = 1e-10          # max |x_gauss - x_pinocchio| / max |x|; measured 5.3e-12
TOL_CONSTRAINT = 5e-12   # A' x_dd' - b' and h_o + G h relative to their terms; measured 2.2e-13
TOL_STATIC_H = 2e-13     # |h - h*| / max |h*| at static equilibrium; measured 1.0e-14
TOL_STATIC_ACC = 5e-11   # ddq [rad/s^2] and object acceleration [m/s^2, rad/s^2] there; measured 1.3e-12, 3.2e-12
TOL_DENSE = 5e-12        # structured Gauss vs the dense (2.47) and Lemma 1; measured 3.0e-13
TOL_CONDITION = 1e-13    # reported condition number vs numpy's; measured 6.2e-15 relative


@pytest.fixture(scope="module", params=SCENARIOS)
def system(request):
    return load_scenario(ROBOTS / f"{request.param}.toml")


def random_states(system, n, seed=0):
    """Consistent states: object pose near object_pose0 (<= 3 cm, <= 3 deg), chain closed by IK,
    random joint velocities projected onto the grasp constraints, torques within 30 % of limits."""
    rng = np.random.default_rng(seed)
    q_prev = system.q0
    for _ in range(n):
        wMo = system.object_pose0 * pin.exp6(np.concatenate([rng.uniform(-0.03, 0.03, 3),
                                                               rng.uniform(-0.05, 0.05, 3)]))
        q = system.close_chain(q_guess=q_prev, object_pose=wMo)
        v = system.project_velocity(q, [rng.normal(scale=0.5, size=a.nv) for a in system.arms])
        tau = [rng.uniform(-0.3, 0.3, a.nv) * a.effort_limit for a in system.arms]
        yield q, v, tau


def rel(a, b):
    return np.abs(np.asarray(a) - np.asarray(b)).max() / max(np.abs(b).max(), 1e-300)


def test_three_methods_agree_on_random_consistent_states(system):
    worst = {"kkt": [0.0, 0.0, 0.0], "pinocchio": [0.0, 0.0, 0.0]}
    for q, v, tau in random_states(system, N_STATES):
        ref = constrained_dynamics(system, q, v, tau, method="gauss")
        for m in worst:
            other = constrained_dynamics(system, q, v, tau, method=m)
            errs = (rel(other.wrenches, ref.wrenches),
                    rel(np.concatenate(other.ddq), np.concatenate(ref.ddq)),
                    rel(other.object_acceleration, ref.object_acceleration))
            worst[m] = [max(w, e) for w, e in zip(worst[m], errs)]
    for m, tol in (("kkt", TOL_KKT), ("pinocchio", TOL_PIN)):
        assert max(worst[m]) <= tol, f"{system.name}: gauss vs {m} (wrench, ddq, object acc) = {worst[m]} > {tol}"


@pytest.mark.parametrize("method", ["gauss", "kkt", "pinocchio"])
def test_solution_satisfies_constraints_and_newton_euler(system, method):
    """A' x_dd' = b' (2.39) with A', b' from coop_pin.model.grasp, and h_o + G h = 0 (2.42)-(2.43)."""
    for q, v, tau in random_states(system, 5, seed=1):
        cd = constrained_dynamics(system, q, v, tau, method=method)
        wMo = system.object_pose(q)
        r = system.grasp_vectors(wMo)
        x_dd = np.concatenate([cd.object_acceleration, cd.ee_accelerations.ravel()])
        b = constraint_vector(r, system.object_twist(q, v)[3:])
        scale = np.abs(x_dd).max()
        assert np.abs(constraint_matrix(r) @ x_dd - b).max() <= TOL_CONSTRAINT * scale, "A' x_dd' != b'"
        h = cd.wrenches.ravel()
        assert np.abs(cd.object_wrench + grasp_matrix(r) @ h).max() <= TOL_CONSTRAINT * np.abs(h).max(), \
            "h_o + G h != 0"


@pytest.mark.parametrize("method", ["gauss", "kkt", "pinocchio"])
def test_static_load_distribution_is_reproduced(system, method):
    """Torques holding a chosen EE wrench distribution h* at rest: ddq = 0, x_dd_o = 0, h = h*.

    h* = G^+ [m g; 0] plus an internal squeeze from Ker(G); tau_i = Gamma_i(q, 0) - J_i^T h*_i.
    This fixes the sign of Pinocchio's lambda_c independently of the other methods.
    """
    q = system.q0
    v = [np.zeros(a.nv) for a in system.arms]
    r = system.grasp_vectors(system.object_pose(q))
    G = grasp_matrix(r)
    h_star = np.linalg.pinv(G) @ np.concatenate([system.object.mass * system.gravity, np.zeros(3)])
    h_star += (np.eye(6 * system.N) - np.linalg.pinv(G) @ G) @ np.linspace(-5, 5, 6 * system.N)
    h_star = h_star.reshape(system.N, 6)
    tau = [a.nonlinear_effects(qi, vi) - a.jacobian(qi).T @ hi for a, qi, vi, hi in zip(system.arms, q, v, h_star)]
    cd = constrained_dynamics(system, q, v, tau, method=method)
    assert np.abs(cd.wrenches - h_star).max() <= TOL_STATIC_H * np.abs(h_star).max(), f"{method}: h != h*"
    assert np.abs(np.concatenate(cd.ddq)).max() <= TOL_STATIC_ACC, f"{method}: arms accelerate at static equilibrium"
    assert np.abs(cd.object_acceleration).max() <= TOL_STATIC_ACC, \
        f"{method}: object accelerates at static equilibrium"


def test_structured_gauss_matches_dense_247_and_lemma1(system):
    """The O(N) Schur solve equals the printed (2.47) with P' and Lemma 1's closed form."""
    for q, v, tau in random_states(system, 3, seed=2):
        cd = constrained_dynamics(system, q, v, tau, method="gauss")
        t = chain_terms(system, np.concatenate(q), np.concatenate(v))
        Ms, hs = [t.M_o], [t.h_o_sigma]
        for arm, qi, vi, ti, Ji in zip(system.arms, q, v, tau, t.J):
            M_i = arm.task_inertia(qi)
            Ms.append(M_i)
            hs.append(M_i @ (Ji @ np.linalg.solve(arm.joint_inertia(qi), ti - arm.nonlinear_effects(qi, vi))
                             + arm.bias_acceleration(qi, vi)))
        M_prime, h_sigma = block_diag(*Ms), np.concatenate(hs)
        A, b = constraint_matrix(t.r), constraint_vector(t.r, t.twist_o[3:])
        expected = np.concatenate([cd.object_wrench, cd.wrenches.ravel()])
        for name, f in (("(2.47) P'", interaction_wrenches_dense), ("Lemma 1", interaction_wrenches_lemma1)):
            h_prime = f(M_prime, h_sigma, A, b)
            assert rel(h_prime, expected) <= TOL_DENSE, f"{system.name}: structured Gauss vs dense {name}"


def test_condition_of_object_level_matrix_is_reported(system):
    cd = constrained_dynamics(system, system.q0, [np.zeros(a.nv) for a in system.arms],
                              [np.zeros(a.nv) for a in system.arms])
    K = cd.object_matrix
    assert np.allclose(K, K.T) and np.linalg.eigvalsh(K)[0] > 0, "object-level matrix must be SPD"
    assert cd.condition == pytest.approx(np.linalg.cond(K), rel=TOL_CONDITION)


@pytest.mark.parametrize("method", ["gauss", "kkt", "pinocchio"])
def test_singular_arm_pose_raises(method):
    system = load_scenario(ROBOTS / "dual_panda_beam.toml")
    q = [np.zeros(7), system.q0[1]]          # Panda q = 0 is singular (elbow stretched)
    zeros = [np.zeros(7)] * 2
    with pytest.raises(SingularPoseError, match="singular pose"):
        constrained_dynamics(system, q, zeros, zeros, method=method)


def test_bad_input_is_rejected_with_the_offending_argument_named():
    system = load_scenario(ROBOTS / "dual_panda_beam.toml")
    z = [np.zeros(7)] * 2
    bad_v = [np.zeros(7), np.array([0, 0, np.nan, 0, 0, 0, 0])]
    cases = [(dict(method="rk"), "method", "rk"),
             (dict(v=z[:1]), "v", z[:1]),                                  # one array per arm
             (dict(v=[z[0], np.zeros(6)]), "v[1]", np.zeros(6)),           # arm 1 has 7 joints
             (dict(v=bad_v), "v[1]", bad_v[1]),                            # not finite
             (dict(q=[system.q0[0][:, None], system.q0[1]]), "q[0]", system.q0[0][:, None]),
             (dict(baumgarte=(-1.0, 2.0)), "baumgarte", (-1.0, 2.0))]
    for change, name, value in cases:
        args = {"q": system.q0, "v": z, "tau": z, **change}
        with pytest.raises(InputError) as err:
            system.constrained_dynamics(**args)
        got = err.value.value
        assert err.value.name == name, change
        assert got == value if isinstance(value, str) else np.array_equal(got, value, equal_nan=True), change


def test_arms_with_different_joint_counts_agree():
    """A 7-DoF and a 6-DoF Panda (joint 7 locked) exercise the padded stacks of every method."""
    from coop_pin.dynamics.system import CooperativeSystem
    from coop_pin.model.arm import Arm
    from coop_pin.model.robots import urdf_path

    beam = load_scenario(ROBOTS / "dual_panda_beam.toml")
    six = Arm.from_urdf(urdf_path("panda"), [f"panda_joint{i}" for i in range(1, 7)], "panda_hand_tcp",
                        base=beam.arms[1].base, name="panda6")
    system = CooperativeSystem([beam.arms[0], six], beam.object, beam.grasps, name="mixed")
    q = system.close_chain(q_guess=[beam.q0[0], beam.q0[1][:6]], object_pose=beam.object_pose0)
    rng = np.random.default_rng(5)
    v = system.project_velocity(q, [rng.normal(size=7), rng.normal(size=6)])
    tau = [rng.uniform(-5, 5, 7), rng.uniform(-5, 5, 6)]
    ref = constrained_dynamics(system, q, v, tau, method="gauss")
    assert [len(x) for x in ref.ddq] == [7, 6]
    for m, tol in (("kkt", TOL_KKT), ("pinocchio", TOL_PIN)):
        other = constrained_dynamics(system, q, v, tau, method=m)
        assert rel(other.wrenches, ref.wrenches) <= tol, f"mixed nv: wrenches gauss vs {m}"
        assert rel(np.concatenate(other.ddq), np.concatenate(ref.ddq)) <= tol, f"mixed nv: ddq gauss vs {m}"


def test_replacing_a_grasp_or_the_mass_rebuilds_the_cached_models():
    system = load_scenario(ROBOTS / "dual_panda_beam.toml")
    q, z = system.q0, [np.zeros(7)] * 2
    before = {m: constrained_dynamics(system, q, z, z, method=m).wrenches for m in ("gauss", "pinocchio")}
    system.object.mass *= 2.0
    after = {m: constrained_dynamics(system, q, z, z, method=m).wrenches for m in ("gauss", "pinocchio")}
    for m in before:
        assert rel(after[m], before[m]) > 0.01, f"{m}: a heavier object must change the wrenches"
    assert rel(after["pinocchio"], after["gauss"]) <= TOL_PIN


def test_the_stack_cache_rebuilds_on_replaced_parts_and_forgets_collected_systems():
    """stack_for's cheap key (dynamics.stack.signature): a replaced arm, grasp, object, inertia
    array or gravity array gives a new stack, an equal copy of a grasp keeps it, and the entry of
    a collected system is dropped."""
    import gc

    from coop_pin.dynamics.stack import _CACHE, stack_for
    system = load_scenario(ROBOTS / "dual_panda_beam.toml")
    first = stack_for(system)
    assert stack_for(system) is first
    system.grasps[1] = pin.SE3(system.grasps[1])
    assert stack_for(system) is first, "an equal grasp must keep the cached stack"
    shift = pin.SE3(np.eye(3), np.array([0.0, 0.0, 1e-3]))
    replacements = [
        lambda s: s.grasps.__setitem__(1, s.grasps[1] * shift),
        lambda s: s.arms.__setitem__(1, s.arms[1]),          # the same arm: no rebuild expected
        lambda s: setattr(s.object, "inertia", s.object.inertia.copy()),
        lambda s: setattr(s, "gravity", s.gravity.copy()),
        lambda s: setattr(s.object, "mass", s.object.mass * 2.0),
    ]
    rebuilt = []
    for replace in replacements:
        before = stack_for(system)
        replace(system)
        rebuilt.append(stack_for(system) is not before)
    assert rebuilt == [True, False, True, True, True], f"rebuilds after each replacement: {rebuilt}"
    key = id(system)
    del system
    gc.collect()
    assert key not in _CACHE._entries, "a collected system's stack must not stay cached"


@pytest.mark.parametrize("method", ["gauss", "kkt", "pinocchio"])
def test_threads_on_one_system_get_the_sequential_results(method):
    """Two threads evaluating one system, switching every microsecond (so they interleave inside
    calls), reproduce the sequential results: a call writes no scratch shared with another
    thread (the cached stack and Pinocchio chain keep their Data per thread). The states are off
    the constraint manifold and Baumgarte is on, so the closure-error path runs too."""
    system = load_scenario(ROBOTS / "dual_panda_beam.toml")
    rng = np.random.default_rng(7)
    states = [[([qi + 0.05 * rng.normal(size=7) for qi in system.q0], list(rng.normal(size=(2, 7))),
                list(rng.uniform(-5, 5, (2, 7)))) for _ in range(500)] for _ in range(2)]

    def evaluate(xs):
        return [constrained_dynamics(system, *x, method=method, baumgarte=(20.0, 100.0)).wrenches for x in xs]

    expected = [evaluate(xs) for xs in states]
    got = in_two_threads(evaluate, states)
    wrong = sum(not np.array_equal(a, b) for k in range(2) for a, b in zip(got[k], expected[k]))
    assert wrong == 0, f"{method}: {wrong} of 1000 threaded results differ from the sequential ones"
