"""Uncertain models and Lemma 3's per-sample terms against direct per-sample formulas."""

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import sqrtm

from coop_pin import InputError
from coop_pin.model.arm import Arm
from coop_pin.model.perturbation import perturbed_arm
from coop_pin.robust import DiagonalEstimate, model_error_terms, payload_estimate, perturbed

TOL = 1e-9  # relative, double-precision linear algebra on 7x7 matrices


@pytest.fixture(scope="module")
def panda():
    base = pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.2, 1.0), np.array([0.1, 0.2, 0.3]))  # tilted base
    return Arm.from_robot("panda", base=base)


def _samples(arm, B, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(arm.lower, arm.upper, (B, arm.nv)), rng.uniform(-1, 1, (B, arm.nv)) * arm.velocity_limit


def test_payload_is_a_point_mass_at_com(panda):
    m, com = 2.5, np.array([0.02, -0.01, 0.07])
    true = perturbed(panda, payload_mass=m, payload_com=com)
    for q in _samples(panda, 3)[0]:
        wMee = panda.ee_pose(q)
        J = panda.jacobian(q)
        r = wMee.rotation @ com  # EE origin -> payload, world axes
        Jp = J[:3] - pin.skew(r) @ J[3:]  # linear Jacobian of the payload point
        dL = true.joint_inertia(q) - panda.joint_inertia(q)
        assert np.allclose(dL, m * Jp.T @ Jp, atol=TOL * 10), "payload inertia != m Jp^T Jp"
        dg = true.nonlinear_effects(q, np.zeros(7)) - panda.nonlinear_effects(q, np.zeros(7))
        assert np.allclose(dg, -Jp.T @ (m * panda.gravity), atol=1e-9), "payload gravity torque != -Jp^T m g"


def test_link_scales_are_seeded_bounded_and_leave_nominal_alone(panda):
    masses = np.array([Y.mass for Y in panda.model.inertias[1:]])
    a = perturbed(panda, link_mass_scale=0.1, link_inertia_scale=0.2, seed=7)
    b = perturbed(panda, link_mass_scale=0.1, link_inertia_scale=0.2, seed=7)
    ma = np.array([Y.mass for Y in a.model.inertias[1:]])
    assert np.array_equal(ma, [Y.mass for Y in b.model.inertias[1:]]), "same seed, different factors"
    assert np.all(np.abs(ma / masses - 1) <= 0.1 + 1e-15), "mass factor outside [0.9, 1.1]"
    assert np.array_equal(masses, [Y.mass for Y in panda.model.inertias[1:]]), "nominal model was modified"
    same = perturbed(panda, link_mass_scale=np.ones(7))
    q, v = _samples(panda, 1)
    assert np.allclose(same.joint_inertia(q[0]), panda.joint_inertia(q[0]), atol=1e-14)


def test_drawn_factors_are_those_of_the_one_perturbation(panda):
    """perturbed = model.perturbation.perturbed_arm at mass factors, then inertia factors, drawn
    uniform in [1 - s, 1 + s] from default_rng(seed)."""
    rng = np.random.default_rng(5)
    fm, fi = rng.uniform(0.9, 1.1, 7), rng.uniform(0.8, 1.2, 7)
    drawn = perturbed(panda, 1.0, (0, 0, 0.1), 0.1, 0.2, seed=5)
    assert drawn.model == perturbed_arm(panda, fm, fi, 1.0, (0, 0, 0.1)).model


@pytest.mark.parametrize("call, name, value", [
    (lambda a: perturbed(a, payload_mass=-1.0), "payload_mass", -1.0),
    (lambda a: perturbed(a, link_mass_scale=1.5), "link_mass_scale", 1.5),
    (lambda a: perturbed(a, link_inertia_scale=-np.ones(7)), "link_inertia_scale", None),
    (lambda a: model_error_terms(a, a, np.zeros(7), np.zeros(7)), "q", (7,)),
    (lambda a: model_error_terms(a, a, np.zeros((2, 7)), np.zeros((3, 7))), "v", (3, 7)),
    (lambda a: DiagonalEstimate.from_bounds(2.0, 1.0), "B_M", 1.0),
    (lambda a: DiagonalEstimate.from_bounds(0.0, 1.0), "B_m", 0.0),
])
def test_bad_input_is_named(panda, call, name, value):
    with pytest.raises(InputError) as err:
        call(panda)
    assert err.value.name == name
    if value is not None:
        assert err.value.value == value


def test_terms_match_per_sample_formulas(panda):
    true = perturbed(panda, 1.5, (0, 0, 0.05), 0.1, 0.1, seed=3)
    est = payload_estimate(panda, (0.0, 3.0), (0, 0, 0.05))
    q, v = _samples(panda, 6, seed=1)
    t = model_error_terms(true, est, q, v)
    for i in range(len(q)):
        L, Lh = true.joint_inertia(q[i]), est.arm.joint_inertia(q[i])
        dG = est.arm.nonlinear_effects(q[i], v[i]) - true.nonlinear_effects(q[i], v[i])
        Linv = np.linalg.inv(L)
        assert t.alpha[i] == pytest.approx(np.linalg.norm(np.eye(7) - Linv @ Lh, 2), rel=TOL), "alpha (3.75)"
        assert t.phi[i] == pytest.approx(np.linalg.norm(dG), rel=TOL), "Phi (3.76)"
        assert t.inv_inertia_norm[i] == pytest.approx(np.linalg.norm(Linv, 2), rel=TOL), "||Lambda^-1||"
        assert t.inertia_norm[i] == pytest.approx(np.linalg.norm(L, 2), rel=TOL), "||Lambda||"
        assert t.inv_phi[i] == pytest.approx(np.linalg.norm(Linv @ dG), rel=TOL), "||Lambda^-1 dGamma||"
        radius = np.abs(np.linalg.eigvals(np.eye(7) - Linv @ Lh)).max()
        assert t.alpha_radius[i] == pytest.approx(radius, rel=1e-7), "spectral radius of I - Lambda^-1 Lambda_hat"
        assert t.alpha_radius[i] <= t.alpha[i] * (1 + 1e-12), "spectral radius above the norm"
        assert t.cond[i] == pytest.approx(np.linalg.cond(L), rel=1e-7), "cond(Lambda)"
        assert t.inertia_error[i] == pytest.approx(np.linalg.norm(Lh - L, 2), rel=TOL), "||Lambda_hat - Lambda||"
        S = Linv @ Lh
        assert t.sym_deficit[i] == pytest.approx(-np.linalg.eigvalsh(S + S.T).min() / 2, rel=1e-7, abs=1e-12)
        assert t.estimate_norm[i] == pytest.approx(np.linalg.norm(Lh, 2), rel=TOL), "||Lambda_hat||"
        Lh_half = np.real(sqrtm(Lh))
        assert t.inv_phi_weighted[i] == pytest.approx(np.linalg.norm(Lh_half @ Linv @ dG), rel=1e-7)


def test_uniform_scaling_gives_the_scaling_error_in_the_weighted_norm(panda):
    """Lambda = f Lambda_hat for every link scaled by f: radius = |1 - 1/f| exactly, any q."""
    f = 1.08
    true = perturbed(panda, link_mass_scale=np.full(7, f))  # mass and rotational inertia scaled by f
    q, v = _samples(panda, 5, seed=4)
    t = model_error_terms(true, panda, q, v)
    assert np.allclose(t.alpha_radius, 1 - 1 / f, rtol=1e-9) and np.allclose(t.alpha, 1 - 1 / f, rtol=1e-9)


def test_exact_model_gives_zero_error(panda):
    q, v = _samples(panda, 4)
    t = model_error_terms(panda, panda, q, v)
    assert np.all(t.alpha < 1e-10) and np.all(t.phi < 1e-10), "alpha = Phi = 0 for Lambda_hat = Lambda"


def test_diagonal_choice_meets_its_a_priori_bound(panda):
    q, v = _samples(panda, 200, seed=2)
    t = model_error_terms(panda, panda, q, v)
    B_M, B_m = t.inv_inertia_norm.max(), (1.0 / t.inertia_norm).min()
    d = model_error_terms(panda, DiagonalEstimate.from_bounds(B_m, B_M, gamma_arm=panda), q, v)
    assert np.all(d.alpha <= (B_M - B_m) / (B_M + B_m) + 1e-12), "alpha > (B_M - B_m)/(B_M + B_m)"
    assert np.all(d.phi < 1e-10), "Gamma_hat from the same model"
