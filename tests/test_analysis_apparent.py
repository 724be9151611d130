"""Theorem 5 checked from first principles: M from the kinetic energy, D from the dissipation,
K by finite differences of the springs (2.16), the full Gauss-principle model (2.47), Example 5,
the nominal values (3.54)/(3.57)/(3.59), Corollary 2 and the commutation of Theorem 7."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from scipy.linalg import block_diag

from analysis_strategies import geometries, random_spd
from coop_pin.analysis import (
    apparent_dynamics,
    commutation_residual,
    coriolis_matrix,
    moore_penrose,
    spring_potential,
    stiffness_wrench,
)
from coop_pin.model.errors import InputError
from coop_pin.model.grasp import constraint_matrix, constraint_vector
from coop_pin.model.spatial import skew, transport_twist

SETTINGS = settings(max_examples=20, deadline=None)
TOL = 1e-9
FD_STEP, FD_TOL = 1e-6, 1e-6  # central differences: truncation O(step^2), round-off O(eps/step)


def _params(rng, N):
    """Random impedance gains (2.13)-(2.15) and object inertia, world axes."""
    return dict(m=rng.uniform(1, 10, N), J=random_spd(rng, N, 3, 0.1, 1.0), d=rng.uniform(10, 200, N),
                delta=rng.uniform(1, 20, N), k=rng.uniform(100, 600, N), kappa=rng.uniform(10, 100, N),
                m_o=rng.uniform(0.5, 3.0), J_o=random_spd(rng, 1, 3, 0.01, 0.5)[0])


def _hessian_of_quadratic(f, n=6):
    """Symmetric matrix Q of a quadratic form f(x) = 1/2 x^T Q x by polarization."""
    E = np.eye(n)
    return np.array([[f(E[a] + E[b]) - f(E[a]) - f(E[b]) for b in range(n)] for a in range(n)])


def _random_pose(rng, scale=1.0):
    return pin.SE3(pin.exp3(scale * rng.normal(size=3)), scale * rng.normal(size=3))


def _perturbed(wMo, dx):
    """Object pose displaced by the world-axes twist increment dx = [dp; dtheta]."""
    return pin.SE3(pin.exp3(dx[3:]) @ wMo.rotation, wMo.translation + dx[:3])


@SETTINGS
@given(geometries(n_min=1))
def test_inertia_and_damping_from_energy_and_dissipation(geom):
    r, seed = geom
    p = _params(np.random.default_rng(seed), len(r))
    dyn = apparent_dynamics(r, **p)
    M_o = block_diag(p["m_o"] * np.eye(3), p["J_o"])
    M_i = [block_diag(mi * np.eye(3), Ji) for mi, Ji in zip(p["m"], p["J"])]
    D_i = [block_diag(di * np.eye(3), de * np.eye(3)) for di, de in zip(p["d"], p["delta"])]

    def kinetic(xd):  # (3.41): object plus EE masses moving with the grasp points (2.31)
        return 0.5 * xd @ M_o @ xd + sum(0.5 * transport_twist(xd, ri) @ Mi @ transport_twist(xd, ri)
                                         for ri, Mi in zip(r, M_i))

    def rayleigh(xd):
        return sum(0.5 * transport_twist(xd, ri) @ Di @ transport_twist(xd, ri) for ri, Di in zip(r, D_i))

    scale = 1 + np.abs(dyn.M).max()
    assert np.abs(dyn.M - _hessian_of_quadratic(kinetic)).max() < TOL * scale, "M vs kinetic energy"
    assert np.abs(dyn.D - _hessian_of_quadratic(rayleigh)).max() < TOL * (1 + np.abs(dyn.D).max())
    S = skew(r)  # (3.36) and (3.37) block by block as printed
    printed_M = np.block([[(p["m_o"] + p["m"].sum()) * np.eye(3), sum(mi * Si.T for mi, Si in zip(p["m"], S))],
                          [sum(Si * mi for mi, Si in zip(p["m"], S)),
                           p["J_o"] + p["J"].sum(0) + sum(Si @ (mi * Si.T) for mi, Si in zip(p["m"], S))]])
    printed_D = np.block([[p["d"].sum() * np.eye(3), sum(di * Si.T for di, Si in zip(p["d"], S))],
                          [sum(Si * di for di, Si in zip(p["d"], S)),
                           p["delta"].sum() * np.eye(3) + sum(Si @ (di * Si.T) for di, Si in zip(p["d"], S))]])
    assert np.abs(dyn.M - printed_M).max() < TOL * scale, "(3.36) as printed"
    assert np.abs(dyn.D - printed_D).max() < TOL * (1 + np.abs(dyn.D).max()), "(3.37) as printed"


def _fd_stiffness(wMo_eq, o_r, k, kappa):
    cols = [(stiffness_wrench(_perturbed(wMo_eq, FD_STEP * e), wMo_eq, o_r, k, kappa)
             - stiffness_wrench(_perturbed(wMo_eq, -FD_STEP * e), wMo_eq, o_r, k, kappa)) / (2 * FD_STEP)
            for e in np.eye(6)]
    return np.array(cols).T


def _printed_3_39(r, k, kappa):
    S = skew(r)
    return sum(np.block([[ki * np.eye(3), np.zeros((3, 3))], [Si.T * ki, Si.T @ (ki * Si) + kai * np.eye(3)]])
               for Si, ki, kai in zip(S, k, kappa))


@SETTINGS
@given(geometries(n_min=1))
def test_stiffness_is_finite_difference_jacobian_of_springs(geom):
    o_r, seed = geom
    rng = np.random.default_rng(seed)
    p = _params(rng, len(o_r))
    wMo_eq = _random_pose(rng)
    r = o_r @ wMo_eq.rotation.T
    K = apparent_dynamics(r, **p).K
    K_fd = _fd_stiffness(wMo_eq, o_r, p["k"], p["kappa"])
    assert np.abs(K - K_fd).max() < FD_TOL * np.abs(K).max(), "(3.39) vs FD of (2.16) springs"
    assert np.allclose(K, K.T, atol=1e-9 * np.abs(K).max()), "K is symmetric at the unloaded equilibrium"
    assert np.linalg.eigvalsh(K).min() > 0


def test_printed_3_39_differs_from_spring_jacobian():
    rng = np.random.default_rng(11)
    o_r, p = rng.normal(size=(3, 3)), _params(rng, 3)
    K_fd = _fd_stiffness(pin.SE3.Identity(), o_r, p["k"], p["kappa"])
    err = np.abs(_printed_3_39(o_r, p["k"], p["kappa"]) - K_fd).max()
    assert err > 0.1 * np.abs(K_fd).max(), f"printed (3.39) unexpectedly matches (err {err:.2e})"


@SETTINGS
@given(geometries(n_min=1))
def test_spring_wrench_is_gradient_of_potential(geom):
    """(3.48): h_o^K = dU/dx_o, at finite (not infinitesimal) displacements."""
    o_r, seed = geom
    rng = np.random.default_rng(seed)
    p = _params(rng, len(o_r))
    wMo_eq = _random_pose(rng)
    wMo = _perturbed(wMo_eq, np.concatenate([0.2 * rng.normal(size=3), 0.8 * rng.normal(size=3)]))
    U = lambda dx: spring_potential(_perturbed(wMo, dx), wMo_eq, o_r, p["k"], p["kappa"])
    grad = np.array([(U(FD_STEP * e) - U(-FD_STEP * e)) / (2 * FD_STEP) for e in np.eye(6)])
    h = stiffness_wrench(wMo, wMo_eq, o_r, p["k"], p["kappa"])
    assert np.abs(grad - h).max() < 1e-5 * (1 + np.abs(h).max())


def test_printed_3_38_misses_rotation_and_torque_sign():
    rng = np.random.default_rng(2)
    o_r, k, kappa = rng.normal(size=(2, 3)), np.array([300.0, 200.0]), np.array([50.0, 40.0])
    wMo = _perturbed(pin.SE3.Identity(), np.array([0.01, -0.02, 0.0, 0.05, 0.1, -0.05]))
    exact = stiffness_wrench(wMo, pin.SE3.Identity(), o_r, k, kappa)
    dq = pin.Quaternion(wMo.rotation)
    d_eps, d_eta = np.array([dq.x, dq.y, dq.z]), dq.w
    r = o_r @ wMo.rotation.T
    printed = sum(np.concatenate([ki * wMo.translation, skew(ri).T @ (ki * wMo.translation) + 2 * kai * d_eta * d_eps])
                  for ri, ki, kai in zip(r, k, kappa))
    assert np.abs(printed - exact).max() > 0.1 * np.abs(exact).max()


def _full_gauss_object_acceleration(wMo, xd_o, o_r, p, h_tilde, gravity):
    """Object acceleration of object + N impedance EEs (2.11) by Gauss' principle (2.47)."""
    N, R = len(o_r), wMo.rotation
    r = o_r @ R.T
    J_o = R @ p["J_o"] @ R.T
    M_o = block_diag(p["m_o"] * np.eye(3), J_o)
    h_g = np.concatenate([-p["m_o"] * gravity, np.zeros(3)])
    h_d = -(moore_penrose(r) @ h_g).reshape(N, 6)                 # h_o^d = h_g (3.16), h_i^d = -h_bar_i^d
    h_sigma = [h_tilde - np.concatenate([np.zeros(3), np.cross(xd_o[3:], J_o @ xd_o[3:])]) - h_g]
    M = [M_o]
    for i in range(N):
        xd_i = transport_twist(xd_o, r[i])
        D_i = block_diag(p["d"][i] * np.eye(3), p["delta"][i] * np.eye(3))
        hK_i = stiffness_wrench(wMo, pin.SE3.Identity(), o_r[i:i + 1], p["k"][i:i + 1], p["kappa"][i:i + 1])
        hK_i[3:] -= np.cross(r[i], hK_i[:3])                     # back to EE i's origin
        h_sigma.append(-D_i @ xd_i - hK_i - h_d[i])              # (2.21), (2.22) with x^d const
        M.append(block_diag(p["m"][i] * np.eye(3), p["J"][i]))
    Mp, h_sigma = block_diag(*M), np.concatenate(h_sigma)
    Ap, bp = constraint_matrix(r), constraint_vector(r, xd_o[3:])
    lam = np.linalg.solve(Ap @ np.linalg.solve(Mp, Ap.T), bp - Ap @ np.linalg.solve(Mp, h_sigma))
    return np.linalg.solve(Mp, h_sigma + Ap.T @ lam)[:6]


@SETTINGS
@given(geometries(n_min=1))
def test_theorem_5_reproduces_gauss_principle(geom):
    """(3.35) with M, D, h_o^K and C gives the same object acceleration as (2.46)-(2.47)."""
    o_r, seed = geom
    rng = np.random.default_rng(seed)
    p = _params(rng, len(o_r))
    wMo = _perturbed(pin.SE3.Identity(), np.concatenate([0.1 * rng.normal(size=3), 0.5 * rng.normal(size=3)]))
    xd_o, h_tilde = rng.normal(size=6), rng.normal(size=6)
    R = wMo.rotation
    r, J_o = o_r @ R.T, R @ p["J_o"] @ R.T
    dyn = apparent_dynamics(r, **{**p, "J_o": J_o})
    C = coriolis_matrix(r, p["m"], J_o, xd_o[3:])
    hK = stiffness_wrench(wMo, pin.SE3.Identity(), o_r, p["k"], p["kappa"])
    xdd = np.linalg.solve(dyn.M, h_tilde - C @ xd_o - dyn.D @ xd_o - hK)
    expected = _full_gauss_object_acceleration(wMo, xd_o, o_r, p, h_tilde, np.array([0, 0, -9.81]))
    assert np.abs(xdd - expected).max() < 1e-8 * (1 + np.abs(expected).max())


@SETTINGS
@given(geometries(n_min=1))
def test_coriolis_matrix_makes_mdot_minus_2c_skew(geom):
    o_r, seed = geom
    rng = np.random.default_rng(seed)
    p = _params(rng, len(o_r))
    R, w = pin.exp3(rng.normal(size=3)), rng.normal(size=3)

    def M_at(Rt):
        return apparent_dynamics(o_r @ Rt.T, **{**p, "J_o": Rt @ p["J_o"] @ Rt.T}).M

    M_dot = (M_at(pin.exp3(FD_STEP * w) @ R) - M_at(pin.exp3(-FD_STEP * w) @ R)) / (2 * FD_STEP)
    C = coriolis_matrix(o_r @ R.T, p["m"], R @ p["J_o"] @ R.T, w)
    N_skew = M_dot - 2 * C
    assert np.abs(N_skew + N_skew.T).max() < 1e-5 * (1 + np.abs(M_dot).max())


def test_printed_3_40_gives_twice_the_gyroscopic_torque():
    """(3.40) read as C xd = Mdot xd - 1/2 d/dx (xd^T M xd), x along world-axes rotations:
    for a free rigid body it yields 2 w x J w instead of Euler's w x J w."""
    rng = np.random.default_rng(4)
    J_b, R, w = random_spd(rng, 1, 3)[0], pin.exp3(rng.normal(size=3)), rng.normal(size=3)
    J_w = lambda Rt: Rt @ J_b @ Rt.T
    J_dot = (J_w(pin.exp3(FD_STEP * w) @ R) - J_w(pin.exp3(-FD_STEP * w) @ R)) / (2 * FD_STEP)
    grad = np.array([(w @ J_w(pin.exp3(FD_STEP * e) @ R) @ w - w @ J_w(pin.exp3(-FD_STEP * e) @ R) @ w)
                     / (2 * FD_STEP) for e in np.eye(3)])
    printed = J_dot @ w - 0.5 * grad
    euler = np.cross(w, J_w(R) @ w)
    assert np.allclose(printed, 2 * euler, atol=1e-6 * (1 + np.abs(euler).max()))
    assert np.allclose(coriolis_matrix(np.zeros((1, 3)), [1.0], J_w(R), w)[3:, 3:] @ w, euler, atol=1e-12)


def test_example_5_apparent_stiffness():
    r = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    K = _fd_stiffness(pin.SE3.Identity(), r, np.array([100.0, 100.0]), np.array([100.0, 100.0]))
    assert np.allclose(K, np.diag([200, 200, 200, 200, 400, 400]), atol=1e-4), "Example 5"
    dyn = apparent_dynamics(r, m=[1, 1], J=np.tile(np.eye(3), (2, 1, 1)), d=[1, 1], delta=[1, 1],
                            k=[100, 100], kappa=[100, 100], m_o=1.0, J_o=np.eye(3))
    assert np.allclose(dyn.K, np.diag([200, 200, 200, 200, 400, 400]), atol=1e-12)


EXPERIMENT = dict(m=[10.0, 10.0], J=np.tile(0.5 * np.eye(3), (2, 1, 1)), d=[180.0, 180.0], delta=[10.0, 10.0],
                  k=[300.0, 300.0], kappa=[50.0, 50.0], m_o=1.75, J_o=np.diag([0.055, 0.0, 0.055]))
EXPERIMENT_R = np.array([[0.0, -0.40, 0.0], [0.0, 0.40, 0.0]])


def test_nominal_values_of_section_3_4_1():
    """(3.54), (3.57) and (3.59) from the gains of 3.4.1 (J_o = diag(0.055, 0, 0.055) kg m^2 is
    what 4.255 and 1 kg m^2 in (3.59) imply)."""
    dyn = apparent_dynamics(EXPERIMENT_R, **EXPERIMENT)
    assert np.allclose(dyn.M, np.diag([21.75] * 3 + [4.255, 1.0, 4.255]), atol=1e-12), "(3.54)/(3.59) M"
    assert np.allclose(dyn.D, np.diag([360.0] * 3 + [77.6, 20.0, 77.6]), atol=1e-12), "(3.57) D (78 in 3.59)"
    assert np.allclose(dyn.K, np.diag([600.0] * 3 + [196.0, 100.0, 196.0]), atol=1e-12), "(3.54)/(3.57)/(3.59) K"
    assert commutation_residual(dyn) < 1e-14


@SETTINGS
@given(geometries(n_min=2))
def test_corollary_2_decoupling(geom):
    r, seed = geom
    r = r - r.mean(0)
    rng = np.random.default_rng(seed)
    N = len(r)
    p = _params(rng, N)
    p.update(m=np.full(N, 4.0), d=np.full(N, 90.0), k=np.full(N, 250.0))  # (3.52); J, delta, kappa free
    dyn = apparent_dynamics(r, **p)
    for name, X in (("M", dyn.M), ("D", dyn.D), ("K", dyn.K)):
        assert np.abs(X[:3, 3:]).max() < 1e-9 * np.abs(X).max(), f"{name} not block diagonal"


def test_commutation_holds_and_fails():
    """D M^-1 K = K M^-1 D holds for the symmetric, homogeneous experiment; it fails for
    heterogeneous gains, an asymmetric grasp, or a symmetric grasp with a tilted object."""
    base = apparent_dynamics(EXPERIMENT_R, **EXPERIMENT)
    assert commutation_residual(base) < 1e-14
    hetero = apparent_dynamics(EXPERIMENT_R, **{**EXPERIMENT, "k": [300.0, 600.0]})
    asym = apparent_dynamics(np.array([[0.0, -0.4, 0.0], [0.1, 0.6, 0.05]]), **EXPERIMENT)
    Rx = pin.exp3(np.array([0.3, 0.0, 0.0]))
    tilted = apparent_dynamics(EXPERIMENT_R, **{**EXPERIMENT, "J_o": Rx @ np.diag([0.5, 0.1, 0.3]) @ Rx.T})
    for name, dyn in (("heterogeneous k", hetero), ("asymmetric grasp", asym), ("tilted J_o", tilted)):
        assert commutation_residual(dyn) > 1e-3, name


def test_bad_input_is_named():
    for name, bad in (("m", [10.0, -1.0]), ("J", np.ones((2, 3))), ("kappa", [1.0, 1.0, 1.0]), ("m_o", 0.0)):
        with pytest.raises(InputError) as err:
            apparent_dynamics(EXPERIMENT_R, **{**EXPERIMENT, name: bad})
        assert err.value.name == name and np.array_equal(err.value.value, bad), name
