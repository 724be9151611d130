"""The thesis' object-level ODE: Examples 1 and 2 of section 2.4.2 reproduced exactly, the
structured solve against the dense printed (2.47), and its simulation (coop_pin.sim.object_level_stepping)."""

import numpy as np
import pytest
from scipy.linalg import block_diag
from scipy.spatial.transform import Rotation

from coop_pin.dynamics import ObjectLevelModel, ObjectState, interaction_wrenches_dense, interaction_wrenches_lemma1
from coop_pin.model.errors import InputError
from coop_pin.model.grasp import constraint_matrix, constraint_vector
from coop_pin.model.spatial import quat_wxyz
from coop_pin.sim.object_level_stepping import simulate_object_level

EX = np.array([1.0, 0, 0, 0, 0, 0])       # force along world x only


def two_ee_model(m_o=2.0, m1=3.0, m2=5.0):
    """Object with EEs at -0.5 / +0.5 m on x: forces along x give no torque about the COM."""
    M = np.array([block_diag(m * np.eye(3), 0.1 * np.eye(3)) for m in (m1, m2)])
    return ObjectLevelModel(m_o, np.diag([0.1, 0.2, 0.3]), [[-0.5, 0, 0], [0.5, 0, 0]], M, gravity=(0, 0, 0))


REST = ObjectState(np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(6))


@pytest.mark.parametrize("alpha", [0.0, 0.3, 1.0])
def test_example1_load_distribution_253(alpha):
    """(2.49)-(2.53): h_o = m_o a_d, h_1 = -alpha h_o^d, h_2 = -(1 - alpha) h_o^d, x_dd = a_d.

    The desired forces are h1_bar^d = alpha h_o^d, h2_bar^d = (1 - alpha) h_o^d (what (2.53)
    needs; the printed (2.51) is inconsistent with it, see the next test)."""
    m_o, m1, m2, a_d = 2.0, 3.0, 5.0, 0.7
    h_od = m_o * a_d
    model = two_ee_model(m_o, m1, m2)
    h_sigma = np.array([(m1 * a_d + alpha * h_od) * EX, (m2 * a_d + (1 - alpha) * h_od) * EX])
    res = model.solve(REST, h_sigma)
    np.testing.assert_allclose(res.object_acceleration, a_d * EX, atol=1e-12)
    np.testing.assert_allclose(res.object_wrench, h_od * EX, atol=1e-12)
    np.testing.assert_allclose(res.wrenches, [-alpha * h_od * EX, -(1 - alpha) * h_od * EX], atol=1e-12)
    # the same example in the thesis' own 1-D form, (2.52) and dense (2.47)
    A = np.array([[1.0, -1, 0], [1, 0, -1]])
    h1d = np.array([0.0, m1 * a_d + alpha * h_od, m2 * a_d + (1 - alpha) * h_od])
    h_prime = interaction_wrenches_dense(np.diag([m_o, m1, m2]), h1d, A, np.zeros(2))
    np.testing.assert_allclose(h_prime, [h_od, -alpha * h_od, -(1 - alpha) * h_od], atol=1e-12)
    assert h_prime[0] == pytest.approx(-(h_prime[1] + h_prime[2]), abs=1e-12), "(2.54) with G = [1 1]"


def test_printed_251_does_not_give_253():
    """h1_bar^d = h2_bar^d = h_o^d satisfies the printed (2.51) for every alpha, but then the
    object over-accelerates and h_1 != -alpha h_o^d: (2.53) needs h1_bar^d = alpha h_o^d and
    h2_bar^d = (1 - alpha) h_o^d. Expected values from the momentum balance of the rigid
    1-D chain, x_dd = sum h^Sigma / (m_o + m_1 + m_2), h_1 = m_1 x_dd - h_1^Sigma."""
    m_o, m1, m2, a_d, alpha = 2.0, 3.0, 5.0, 0.7, 0.3
    h_od = m_o * a_d
    assert alpha * h_od + (1 - alpha) * h_od == pytest.approx(h_od)      # printed (2.51) holds
    A = np.array([[1.0, -1, 0], [1, 0, -1]])
    h_prime = interaction_wrenches_dense(np.diag([m_o, m1, m2]), np.array([0, m1 * a_d + h_od, m2 * a_d + h_od]),
                                         A, np.zeros(2))
    x_dd = ((m1 + m2) * a_d + 2 * h_od) / (m_o + m1 + m2)
    assert h_prime[1] == pytest.approx(m1 * x_dd - (m1 * a_d + h_od), abs=1e-12)
    assert abs(x_dd - a_d) > 0.1 and abs(h_prime[1] + alpha * h_od) > 0.1


def test_example2_internal_forces_257():
    """(2.55)-(2.57): opposite setpoints with equal gains squeeze the object, which stays at rest."""
    m_int, a_int = 4.0, 1.3
    model = two_ee_model(2.0, m_int, m_int)
    res = model.solve(REST, np.array([m_int * a_int * EX, -m_int * a_int * EX]))
    np.testing.assert_allclose(res.object_acceleration, 0, atol=1e-12)
    np.testing.assert_allclose(res.object_wrench, 0, atol=1e-12)
    np.testing.assert_allclose(res.wrenches, [-m_int * a_int * EX, m_int * a_int * EX], atol=1e-12)
    A = np.array([[1.0, -1, 0], [1, 0, -1]])
    h_prime = interaction_wrenches_dense(np.diag([2.0, m_int, m_int]), np.array([0, m_int * a_int, -m_int * a_int]),
                                         A, np.zeros(2))
    np.testing.assert_allclose(h_prime, [0, -m_int * a_int, m_int * a_int], atol=1e-12)


@pytest.mark.parametrize("N", [1, 2, 5, 8])
def test_structured_solve_matches_dense_247_in_6d(N):
    rng = np.random.default_rng(N)
    M = []
    for _ in range(N):
        X = rng.normal(size=(6, 6))
        M.append(X @ X.T + 6 * np.eye(6))
    model = ObjectLevelModel(1.5, np.diag([0.1, 0.2, 0.25]), rng.uniform(-0.5, 0.5, (N, 3)), np.array(M))
    state = ObjectState(rng.normal(size=3), quat_wxyz(Rotation.random(random_state=N).as_matrix()), rng.normal(size=6))
    h_sigma = rng.normal(scale=10, size=(N, 6))
    res = model.solve(state, h_sigma)
    R = state.rotation
    r = model.grasp_points @ R.T
    M_o = block_diag(model.mass * np.eye(3), R @ model.inertia @ R.T)
    w = state.twist[3:]
    h_o_sigma = np.concatenate([model.mass * model.gravity, -np.cross(w, M_o[3:, 3:] @ w)])
    args = (block_diag(M_o, *M), np.concatenate([h_o_sigma, h_sigma.ravel()]), constraint_matrix(r),
            constraint_vector(r, w))
    expected = np.concatenate([res.object_wrench, res.wrenches.ravel()])
    for f in (interaction_wrenches_dense, interaction_wrenches_lemma1):
        np.testing.assert_allclose(f(*args), expected, rtol=0, atol=1e-9 * np.abs(expected).max())


def test_ode_conserves_energy_without_external_wrenches():
    """Gravity-free, h_sigma = 0: the kinetic energy of object plus EEs is conserved to RK4 order."""
    rng = np.random.default_rng(0)
    M = np.array([block_diag(m * np.eye(3), np.diag(rng.uniform(0.05, 0.2, 3))) for m in (1.0, 2.0, 3.0)])
    model = ObjectLevelModel(2.0, np.diag([0.1, 0.2, 0.3]), rng.uniform(-0.4, 0.4, (3, 3)), M, gravity=(0, 0, 0))
    s0 = ObjectState(np.zeros(3), np.array([1.0, 0, 0, 0]), np.array([0.1, 0, 0, 0.5, -1.0, 2.0]))

    def energy(s):
        res = model.solve(s, np.zeros((3, 6)))
        r = model.grasp_points @ s.rotation.T
        R = s.rotation
        M_o = block_diag(model.mass * np.eye(3), R @ model.inertia @ R.T)
        tw = [np.concatenate([s.twist[:3] + np.cross(s.twist[3:], ri), s.twist[3:]]) for ri in r]
        assert np.abs(res.wrenches).max() > 0, "the EEs must carry wrenches while spinning"
        return 0.5 * (s.twist @ M_o @ s.twist + sum(t @ Mi @ t for t, Mi in zip(tw, model.M)))

    errors = []
    for dt in (0.01, 0.005):
        run = simulate_object_level(model, s0, lambda t, st: np.zeros((3, 6)), 0.5, dt)
        xyzw = run.object_pose[-1, 3:]
        s = ObjectState(run.object_pose[-1, :3], np.r_[xyzw[3], xyzw[:3]], run.object_twist[-1])
        errors.append(abs(energy(s) - energy(s0)))
    assert 10 < errors[0] / errors[1] < 24, f"RK4 energy error ratio {errors[0] / errors[1]}"


def test_bad_inertia_shape_is_rejected():
    with pytest.raises(InputError) as err:
        ObjectLevelModel(1.0, np.eye(3), np.zeros((2, 3)), np.eye(6)[None])
    assert err.value.name == "M" and err.value.value.shape == (1, 6, 6) and "(2, 6, 6)" in err.value.expected
