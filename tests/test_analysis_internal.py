"""Internal wrenches (3.10) against an independent KKT solve, Theorems 1-2, (3.12), Example 2,
and the link to the full Gauss-principle wrenches (2.47)."""

import numpy as np
import pytest
from hypothesis import given, settings
from scipy.linalg import block_diag, null_space

from analysis_strategies import ee_inertias, geometries
from coop_pin.analysis import classical_internal_wrenches, internal_wrenches
from coop_pin.model.errors import InputError
from coop_pin.model.grasp import (
    constraint_matrix,
    constraint_vector,
    grasp_matrix,
    relative_constraint_matrix,
    relative_constraint_vector,
)

TOL = 1e-8  # relative, on O(1) quantities
SETTINGS = settings(max_examples=25, deadline=None)


def _setup(r, seed):
    rng = np.random.default_rng(seed)
    N = len(r)
    return N, ee_inertias(rng, N), rng.normal(size=6 * N), rng.normal(size=3)


@SETTINGS
@given(geometries())
def test_image_of_A_transpose_is_kernel_of_G(geom):
    r, _ = geom
    N = len(r)
    G, A = grasp_matrix(r), relative_constraint_matrix(r)
    assert np.abs(G @ A.T).max() < TOL, "(3.13): G A^T must vanish"
    assert np.linalg.matrix_rank(A) == 6 * (N - 1), "A must have full row rank (Lemma 1)"
    kernel = null_space(G)
    assert kernel.shape[1] == 6 * (N - 1)
    assert np.linalg.matrix_rank(np.hstack([A.T, kernel]), tol=1e-8) == 6 * (N - 1), "(3.12)"


@SETTINGS
@given(geometries())
def test_internal_wrenches_match_kkt_and_lie_in_kernel(geom):
    r, seed = geom
    N, M, xdd, w = _setup(r, seed)
    h = internal_wrenches(r, M, xdd, w)
    # independent formulation: Gauss' principle for the end effectors alone as a KKT system
    A, b = relative_constraint_matrix(r), relative_constraint_vector(r, w)
    Mb = block_diag(*M)
    K = np.block([[Mb, -A.T], [A, np.zeros((len(A), len(A)))]])
    sol = np.linalg.solve(K, np.concatenate([Mb @ xdd, b]))
    h_kkt = A.T @ sol[6 * N:]
    scale = 1.0 + np.abs(h_kkt).max()
    assert np.abs(h - h_kkt).max() < TOL * scale, "(3.10) differs from the KKT solution"
    assert np.abs(A @ (xdd + np.linalg.solve(Mb, h)) - b).max() < TOL * scale, "not compatible"
    assert np.abs(grasp_matrix(r) @ h).max() < TOL * scale, "Theorem 2: G h_int = 0"
    for j in range(1, N):
        assert np.abs(internal_wrenches(r, M, xdd, w, j=j) - h).max() < TOL * scale, f"j={j}"


@SETTINGS
@given(geometries())
def test_theorem_1_virtual_work_equivalence(geom):
    r, seed = geom
    rng = np.random.default_rng(seed)
    N = len(r)
    G, A = grasp_matrix(r), relative_constraint_matrix(r)
    # admissible virtual displacements: Ker(A) == Im(G^T) (3.2)
    assert np.abs(A @ G.T).max() < TOL and np.linalg.matrix_rank(G.T) == 6
    h_int = A.T @ rng.normal(size=6 * (N - 1))
    dx = G.T @ rng.normal(size=(6, 5))
    assert np.abs(h_int @ dx).max() < TOL * (1 + np.abs(h_int).max()), "internal => zero work"
    h = rng.normal(size=6 * N)
    work = h @ (G.T @ (G @ h))  # displacement dx_o = G h
    assert work > 0 or np.allclose(G @ h, 0), "Gh != 0 => some admissible displacement does work"


@SETTINGS
@given(geometries())
def test_compatible_commands_give_no_internal_wrench(geom):
    r, seed = geom
    N, M, _, w = _setup(r, seed)
    rng = np.random.default_rng(seed + 1)
    xdd = grasp_matrix(r).T @ rng.normal(size=6) + constraint_vector(r, w)  # (2.32), (2.36)
    assert np.abs(internal_wrenches(r, M, xdd, w)).max() < TOL * (1 + np.abs(M).max())


@SETTINGS
@given(geometries())
def test_internal_part_of_gauss_wrenches(geom):
    """The EE wrenches of the full system (2.47) minus h_int lie in Im(M G^T): h_int is the
    (3.15) decomposition with the inertia-weighted inverse, not with pinv(G)."""
    r, seed = geom
    N, M, xdd, w = _setup(r, seed)
    rng = np.random.default_rng(seed + 2)
    M_o = block_diag(rng.uniform(0.5, 3.0) * np.eye(3), ee_inertias(rng, 1)[0, 3:, 3:])
    h_sigma_o = rng.normal(size=6)
    Mp = block_diag(M_o, *M)
    Ap, bp = constraint_matrix(r), constraint_vector(r, w)
    Mb, G = block_diag(*M), grasp_matrix(r)
    h_sigma = np.concatenate([h_sigma_o, Mb @ xdd])  # EE i: h_i^Sigma = M_i xdd_i^x (3.5)
    lam = np.linalg.solve(Ap @ np.linalg.solve(Mp, Ap.T), bp - Ap @ np.linalg.solve(Mp, h_sigma))
    h_full = (Ap.T @ lam)[6:]  # wrenches on the end effectors (2.47)
    G_dyn = Mb @ G.T @ np.linalg.inv(G @ Mb @ G.T)
    expected = internal_wrenches(r, M, xdd, w)
    got = classical_internal_wrenches(r, h_full, G_plus=G_dyn)
    assert np.abs(got - expected).max() < TOL * (1 + np.abs(h_full).max())


def test_example_2_squeeze():
    """Example 2 in 3-D: opposite commanded accelerations give (2.57), h_1 = -m a, h_2 = +m a."""
    m, a = 2.0, 0.7
    r = np.array([[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0]])
    M = np.tile(np.diag([m, m, m, 1.0, 1.0, 1.0]), (2, 1, 1))
    xdd = np.zeros(12)
    xdd[0], xdd[6] = a, -a
    h = internal_wrenches(r, M, xdd, np.zeros(3))
    expected = np.zeros(12)
    expected[0], expected[6] = -m * a, m * a
    assert np.allclose(h, expected, atol=1e-12)


def test_bad_input_is_named():
    r = np.zeros((2, 3))
    M = np.tile(np.eye(6), (2, 1, 1))
    for args, name in (((r, M, np.zeros(6), np.zeros(3)), "xdd_cmd"),                   # (6N,) = (12,)
                       ((r, np.stack([np.eye(6), -np.eye(6)]), np.zeros(12), np.zeros(3)), "M[1]"),  # not SPD
                       ((np.zeros((2, 2)), M, np.zeros(12), np.zeros(3)), "r")):           # (N, 3)
        with pytest.raises(InputError) as err:
            internal_wrenches(*args)
        assert err.value.name == name
    with pytest.raises(InputError) as err:
        classical_internal_wrenches(r, np.zeros(12), G_plus=np.zeros((12, 6)))
    assert err.value.name == "G_plus" and not err.value.value.any()
