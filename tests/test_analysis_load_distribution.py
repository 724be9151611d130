"""Load distribution G_M^+ (3.17) and the Moore-Penrose inverse (3.25): right inverse of G,
weighted pseudo-inverse, numpy.linalg.pinv, no internal wrench (3.10), Examples 3 and 4."""

import numpy as np
import pytest
from hypothesis import given, settings
from scipy.linalg import block_diag

from analysis_strategies import geometries, random_spd
from coop_pin.analysis import (
    balancing_weights,
    classical_internal_wrenches,
    internal_wrenches,
    load_distribution,
    moore_penrose,
    weighted_centre,
)
from coop_pin.model.errors import InputError
from coop_pin.model.grasp import grasp_matrix
from coop_pin.model.spatial import skew

TOL = 1e-12   # measured below 1e-14 on the drawn grasps; margin for the ill-conditioned draws Hypothesis may find
SETTINGS = settings(max_examples=25, deadline=None)


def _weights(r, seed):
    rng = np.random.default_rng(seed)
    N = len(r)
    m = rng.uniform(0.5, 5.0, N)
    return r - weighted_centre(r, m), m, random_spd(rng, N, 3)


def _printed_3_17(r, m, J):
    """(3.17) exactly as printed: torque-to-force block m_i J_o*^-1 S(r_i)^T."""
    S = skew(r)
    J_o = J.sum(0) + sum(mi * Si @ Si.T for mi, Si in zip(m, S))
    blocks = [np.block([[mi / m.sum() * np.eye(3), mi * np.linalg.inv(J_o) @ Si.T],
                        [np.zeros((3, 3)), Ji @ np.linalg.inv(J_o)]]) for mi, Si, Ji in zip(m, S, J)]
    return np.vstack(blocks)


@SETTINGS
@given(geometries())
def test_load_distribution_is_weighted_right_inverse(geom):
    r, m, J = _weights(*geom)
    G, Gp = grasp_matrix(r), load_distribution(r, m, J)
    assert Gp.shape == (6 * len(r), 6)
    assert np.abs(G @ Gp - np.eye(6)).max() < TOL, "G G_M^+ != I"
    W = block_diag(*[block_diag(mi * np.eye(3), Ji) for mi, Ji in zip(m, J)])
    assert np.abs(Gp - W @ G.T @ np.linalg.inv(G @ W @ G.T)).max() < TOL, "not W G^T (G W G^T)^-1"


def test_printed_3_17_is_not_a_right_inverse_on_3d_geometry():
    r, m, J = _weights(np.random.default_rng(3).normal(size=(3, 3)), 4)
    err = np.abs(grasp_matrix(r) @ _printed_3_17(r, m, J) - np.eye(6)).max()
    assert err > 1e-2, f"printed (3.17) unexpectedly satisfies G G^+ = I (err {err:.1e})"


@SETTINGS
@given(geometries())
def test_load_distribution_applies_no_internal_wrench(geom):
    """Theorem 3: the virtual EE accelerations M*^-1 G_M^+ h_o are compatible, so (3.10) = 0."""
    r, m, J = _weights(*geom)
    N = len(r)
    h_o = np.random.default_rng(geom[1]).normal(size=6)
    M_star = np.array([block_diag(mi * np.eye(3), Ji) for mi, Ji in zip(m, J)])
    h_bar = load_distribution(r, m, J) @ h_o
    xdd = np.concatenate([np.linalg.solve(Mi, hi) for Mi, hi in zip(M_star, h_bar.reshape(N, 6))])
    h_int = internal_wrenches(r, M_star, xdd, np.zeros(3))
    assert np.abs(h_int).max() < 1e-8 * (1 + np.abs(h_bar).max())


@SETTINGS
@given(geometries())
def test_moore_penrose_equals_pinv(geom):
    r, _ = geom
    assert np.abs(moore_penrose(r) - np.linalg.pinv(grasp_matrix(r))).max() < 1e-8


def test_printed_3_25_differs_from_pinv_on_centred_3d_geometry():
    r = np.random.default_rng(5).normal(size=(3, 3))
    r -= r.mean(0)
    N, S = len(r), skew(r)
    J_bar_inv = np.linalg.inv(np.eye(3) + sum(Si @ Si.T for Si in S) / N)
    printed = np.vstack([np.block([[np.eye(3), J_bar_inv @ Si.T], [np.zeros((3, 3)), J_bar_inv]]) / N
                         for Si in S])
    assert np.abs(printed - np.linalg.pinv(grasp_matrix(r))).max() > 1e-2
    assert np.abs(moore_penrose(r) - np.linalg.pinv(grasp_matrix(r))).max() < 1e-10


def test_example_3_heterogeneous_load_distribution():
    """Fig. 3.3: m*_1 = 3 kg, m*_2 = 7 kg, r_1 = r_2 = 0, f_o = 10 N -> 3 N and 7 N; (3.15)
    with G^dagger reports +-2 N internal force, (3.10) reports none."""
    r = np.zeros((2, 3))
    m, J = np.array([3.0, 7.0]), np.tile(np.eye(3), (2, 1, 1))
    h_o = np.array([10.0, 0, 0, 0, 0, 0])
    h_bar = load_distribution(r, m, J) @ h_o
    assert np.allclose(h_bar[[0, 6]], [3.0, 7.0], atol=1e-12)
    classical = classical_internal_wrenches(r, h_bar)
    assert np.allclose(classical[[0, 6]], [-2.0, 2.0], atol=1e-12), "+-2 N of Example 3"
    M_star = np.array([block_diag(mi * np.eye(3), np.eye(3)) for mi in m])
    xdd = np.concatenate([np.linalg.solve(Mi, hi) for Mi, hi in zip(M_star, h_bar.reshape(2, 6))])
    assert np.abs(internal_wrenches(r, M_star, xdd, np.zeros(3))).max() < 1e-12


def test_example_4_balancing():
    """Fig. 3.4 (|r_i| = L = 1 m, tau = 1 N m about z): (3.30) and (3.31)."""
    r = np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    h_o = np.array([0, 0, 0, 0, 0, 1.0])
    mp = moore_penrose(r) @ h_o
    assert np.allclose(mp[[1, 7, 5, 11]], [-0.25, 0.25, 0.25, 0.25], atol=1e-12), "(3.30)"
    gm = load_distribution(r, [4.0, 4.0], np.tile(np.eye(3), (2, 1, 1))) @ h_o
    assert np.allclose(gm[[1, 7, 5, 11]], [-0.4, 0.4, 0.1, 0.1], atol=1e-12), "(3.31)"


@SETTINGS
@given(geometries(n_min=3))
def test_balancing_weights_satisfy_3_20(geom):
    r, seed = geom
    r = r - r.mean(0)  # the centroid lies inside the hull, so positive weights exist
    m_d = np.random.default_rng(seed).uniform(0.5, 2.0, len(r))
    m = balancing_weights(r, m_d, m_min=1e-3)
    assert np.all(m >= 1e-3 - 1e-12)
    assert np.linalg.norm(m @ r) < 1e-8 * m.sum()
    load_distribution(r, m, np.tile(np.eye(3), (len(r), 1, 1)))  # accepted


def test_bad_input_is_named():
    r, J = np.array([[0.0, -0.4, 0], [0.0, 0.5, 0]]), np.tile(np.eye(3), (2, 1, 1))
    with pytest.raises(InputError) as err:      # (3.20): sum m*_i r_i = (0, 0.1, 0) != 0
        load_distribution(r, [1.0, 1.0], J)
    assert err.value.name == "r" and np.array_equal(err.value.value, r)
    with pytest.raises(InputError) as err:
        load_distribution(r, [1.0, -1.0], J)
    assert err.value.name == "m_star" and np.array_equal(err.value.value, [1.0, -1.0])
    with pytest.raises(InputError) as err:
        load_distribution(r, [1.0, 1.0], np.ones((2, 3)))
    assert err.value.name == "J_star" and err.value.value.shape == (2, 3)
    outside = np.array([[1.0, 0, 0], [2.0, 1.0, 0], [1.5, -1.0, 0]])    # the origin is not in their hull
    with pytest.raises(InputError) as err:
        balancing_weights(outside)
    assert err.value.name == "r" and np.array_equal(err.value.value, outside)
