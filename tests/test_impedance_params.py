"""The one impedance-parameter record (2.13)-(2.15): its blocks against the printed matrices,
its defaults against section 3.4.1, its per-EE stacks against Theorem 5 summed by hand, and
bad values named by type and field."""

import numpy as np
import pytest
from scipy.linalg import block_diag

from coop_pin.analysis import apparent_dynamics
from coop_pin.model.errors import InputError
from coop_pin.model.grasp import grasp_matrix
from coop_pin.model.impedance_params import ImpedanceParams, per_ee_arrays

TOL = 1e-12


def test_blocks_are_the_printed_2_13_to_2_15():
    p = ImpedanceParams(m=2.0, d=60.0, k=400.0, inertia=np.diag([0.1, 0.2, 0.3]), delta=3.0, kappa=40.0)
    assert np.array_equal(p.M, block_diag(2.0 * np.eye(3), np.diag([0.1, 0.2, 0.3]))), "(2.13)"
    assert np.array_equal(p.D, block_diag(60.0 * np.eye(3), 3.0 * np.eye(3))), "(2.14)"
    assert np.array_equal(p.K, block_diag(400.0 * np.eye(3), 40.0 * np.eye(3))), "(2.15)"
    assert np.allclose(p.M_inv @ p.M, np.eye(6), atol=TOL)


def test_defaults_are_the_gains_of_section_3_4_1():
    p = ImpedanceParams()
    # thesis 3.4.1: m_i = 10 kg, d_i = 180 N s/m, k_i = 300 N/m, J_i = 0.5 I kg m^2,
    # delta_i = 10 N m s/rad, kappa_i = 50 N m/rad
    assert (p.m, p.d, p.k, p.delta, p.kappa) == (10.0, 180.0, 300.0, 10.0, 50.0)
    assert np.array_equal(p.inertia, 0.5 * np.eye(3))


def test_per_ee_stacks_give_theorem_5_as_a_sum_of_congruences():
    """M = M_o + sum G_i M_i G_i^T, D = sum G_i D_i G_i^T, K = sum G_i K_i G_i^T (proof of
    Theorem 5), with G_i the grasp matrix (2.45) of EE i alone."""
    rng = np.random.default_rng(5)
    r = rng.normal(scale=0.4, size=(3, 3))
    params = [ImpedanceParams(m=rng.uniform(1, 10), d=rng.uniform(10, 200), k=rng.uniform(100, 600),
                              inertia=np.diag(rng.uniform(0.1, 1.0, 3)), delta=rng.uniform(1, 20),
                              kappa=rng.uniform(10, 100)) for _ in r]
    m_o, J_o = 1.5, np.diag([0.05, 0.08, 0.1])
    dyn = apparent_dynamics(r, **per_ee_arrays(params), m_o=m_o, J_o=J_o)
    G = [grasp_matrix(ri[None]) for ri in r]
    M = block_diag(m_o * np.eye(3), J_o) + sum(Gi @ p.M @ Gi.T for Gi, p in zip(G, params))
    for name, expected in (("M", M), ("D", sum(Gi @ p.D @ Gi.T for Gi, p in zip(G, params))),
                           ("K", sum(Gi @ p.K @ Gi.T for Gi, p in zip(G, params)))):
        assert np.allclose(getattr(dyn, name), expected, atol=TOL * np.abs(expected).max()), name


@pytest.mark.parametrize("field, bad", [("m", 0.0), ("d", -1.0), ("k", float("nan")), ("delta", float("inf")),
                                        ("kappa", "50"), ("inertia", -np.eye(3)),
                                        ("inertia", np.array([[1.0, 0.5, 0], [0, 1.0, 0], [0, 0, 1.0]])),
                                        ("inertia", np.eye(2))])
def test_bad_values_are_named(field, bad):
    with pytest.raises(InputError) as err:
        ImpedanceParams(**{field: bad})
    assert err.value.name == field
    assert np.array_equal(err.value.value, bad) if field == "inertia" else err.value.value is bad
