"""Designs beyond Lemma 3 (docs/lemma3.md): the weighted-norm proof step, the torque-level gain
against the exact per-sample requirement, and dV/dt along a simulated run with the true model."""

import numpy as np
import pytest
from scipy.linalg import block_diag, sqrtm

from coop_pin.model.arm import Arm
from coop_pin.model.errors import InputError
from coop_pin.robust import nominal_estimate, payload_estimate
from coop_pin.robust.controllers import RobustTracker, sliding_drift, sliding_term
from coop_pin.robust.gains import exact_gain, gain_norm, torque_gain, weighted_gain
from coop_pin.robust.model_errors import error_terms
from coop_pin.robust.studies import proof_step
from coop_pin.robust.sweep import UncertainSet, sobol_points, sweep_bounds
from coop_pin.robust.tracking_simulation import SineTrajectory, simulate_tracking

KP, KD = 100.0 * np.eye(7), 20.0 * np.eye(7)
R = 1.358 + gain_norm(KP, KD) * 0.1  # ||v0|| bound of the README numbers (Q_M + ||K|| e_max), rad/s^2
LINALG_TOL = 1e-9  # relative, 7x7 double-precision linear algebra
OPT_TOL = 1e-6     # relative: a local maximum found by L-BFGS-B against a closed-form bound


@pytest.fixture(scope="module")
def samples():
    """Panda, links 10 %, payload 0-3 kg at 5 cm: the true model and both estimates at 256 states."""
    arm = Arm.from_robot("panda")
    uset = UncertainSet(arm, (0.0, 3.0), (0, 0, 0.05), 0.1, seed=0)
    x = sobol_points(uset.dim, 0, 256, seed=3)
    q, v, m = uset.states(x)
    L, G = uset.true_model(q, v, m)
    out = {}
    for est in (nominal_estimate(arm), payload_estimate(arm, (0.0, 3.0), (0, 0, 0.05))):
        Lh, Gh = est.inertia(q), est.nonlinear(q, v)
        out[est.name] = (L, Lh, Gh - G, error_terms(L, G, Lh, Gh))
    return out


def test_weighted_norms_of_E_are_the_spectral_radius():
    """||I - Lambda^-1 Lambda_hat|| in the Lambda- and in the Lambda_hat-weighted norm, by matrix
    square roots, both equal alpha_radius (the max |1 - eig(Lambda_hat, Lambda)|)."""
    rng = np.random.default_rng(1)
    for _ in range(5):
        A, B = rng.normal(size=(2, 7, 7))
        L, Lh = A @ A.T + 0.1 * np.eye(7), B @ B.T + 0.1 * np.eye(7)
        E = np.eye(7) - np.linalg.solve(L, Lh)
        t = error_terms(L[None], np.zeros((1, 7)), Lh[None], np.zeros((1, 7)))
        for W in (L, Lh):
            S = np.real(sqrtm(W))
            assert np.linalg.norm(S @ E @ np.linalg.inv(S), 2) == pytest.approx(t.alpha_radius[0], rel=LINALG_TOL)


def test_euclidean_step_fails_where_the_weighted_one_holds(samples):
    """At a sampled state where sym(Lambda^-1 Lambda_hat) is indefinite, the drift of (3.72) along
    its negative eigenvector grows with rho (no gain works), while the Lambda_hat-weighted term
    with rho_W gives u^T (eta - w) <= 0 for that u and for random u, ||v0|| <= r."""
    L, Lh, dG, t = samples["nominal"]
    assert np.mean(t.sym_deficit > 0) > 0.5, "the relaxation was expected to fail at most states"
    i = int(np.argmax(t.sym_deficit))
    step = proof_step(L[i], Lh[i], dG[i], R)
    assert step.sym_min < 0 and step.alpha > 1 and step.alpha_L < 1
    assert np.all(np.diff(step.book_drift) > 0) and step.book_drift[-1] > 0, "(3.72)'s drift should grow with rho"
    assert step.weighted_drift <= 0
    rng = np.random.default_rng(0)
    u = rng.normal(size=(200, 7))
    v0 = rng.normal(size=(200, 7))
    v0 *= R * rng.uniform(0, 1, (200, 1)) / np.linalg.norm(v0, axis=1, keepdims=True)
    stack = [np.repeat(a[None], 200, axis=0) for a in (L[i], Lh[i], dG[i])]
    w = sliding_term("weighted", stack[1], u, step.rho_W)
    assert np.all(sliding_drift(*stack, v0, u, w) <= 0), "weighted design: u^T (eta - w) > 0 at rho_W"
    with pytest.raises(InputError) as err:
        weighted_gain(1.0, 1.0, R, 1.0)
    assert err.value.name == "alpha_L"


@pytest.mark.parametrize("design", ["nominal", "nominal+1.5kg"])
def test_exact_torque_requirement_never_exceeds_the_sufficient_gain(samples, design):
    L, Lh, dG, t = samples[design]
    exact, suff = exact_gain(L, Lh, dG, R), torque_gain(t.cond, t.inertia_error, R, t.phi)
    assert np.all(exact <= suff * (1 + LINALG_TOL)), "the exact requirement exceeds sqrt(cond)(Delta r + Phi)"
    sup = torque_gain(t.cond.max(), t.inertia_error.max(), R, t.phi.max())
    assert suff.max() <= sup * (1 + LINALG_TOL), "a per-sample gain exceeds the gain from the suprema"
    # at rho' = exact the torque term makes z^T Lambda^-1 (tau_r + d) >= 0 for random z, ||v0|| <= r
    rng = np.random.default_rng(2)
    for k in rng.choice(len(L), 8, replace=False):
        z, v0 = rng.normal(size=(2, 4000, 7))
        v0 *= R / np.linalg.norm(v0, axis=1, keepdims=True)
        stack = [np.repeat(a[None], 4000, axis=0) for a in (L[k], Lh[k], dG[k])]
        w = sliding_term("torque", stack[1], z, exact[k])
        s = sliding_drift(*stack, v0, z, w)
        assert s.max() <= OPT_TOL * exact[k] * np.linalg.norm(z, axis=1).max(), "exact gain misses a direction"


def test_exact_requirement_matches_a_grid_in_two_dimensions():
    """n = 2: the maximum over a 10^5-angle grid of the closed-form requirement at each z."""
    rng = np.random.default_rng(4)
    A, B = rng.normal(size=(2, 2, 2))
    L, Lh, dG, r = A @ A.T + 0.2 * np.eye(2), B @ B.T + 0.2 * np.eye(2), rng.normal(size=2), 3.0
    th = np.linspace(0, 2 * np.pi, 100_000, endpoint=False)
    Z = np.stack([np.cos(th), np.sin(th)], axis=1)
    Ai = np.linalg.inv(L)
    num = r * np.linalg.norm(Z @ ((Lh - L) @ Ai).T, axis=1) + Z @ (Ai @ dG)
    grid = (num / np.einsum("bi,ij,bj->b", Z, Ai, Z)).max()
    assert exact_gain(L[None], Lh[None], dG[None], r)[0] == pytest.approx(grid, rel=1e-6)


def test_torque_design_decreases_V_outside_the_layer():
    """One true Panda (5 % links) under the torque-level term with the stated gain
    sqrt(kappa)(Delta (Q_M + ||K|| ||e||) + Phi): dV/dt <= -e^T P e wherever the state is outside
    the boundary layer, with dV/dt from the true acceleration. The layer is as narrow as a 50 us
    zero-order hold allows (``epsilon = 2 dt Q_22 B_M rho'``: z moves by at most about epsilon/2
    per step); a narrower one diverges. PD on the same arm violates the inequality, so the
    check can fail."""
    arm = Arm.from_robot("panda")
    uset = UncertainSet(arm, (0.0, 0.0), link_error=0.05, seed=0)
    est = nominal_estimate(arm)
    b = sweep_bounds(uset, est, 512, n_starts=1, hops=0)
    traj = SineTrajectory(np.array([0.0, -0.3, 0.0, -2.0, 0.0, 2.0, 0.8]), np.full(7, 0.2), np.linspace(1.0, 2.0, 7))
    K = gain_norm(KP, KD)

    def rho(e_norm):
        return torque_gain(b.cond.refined, b.inertia_error.refined, traj.acceleration_bound + K * e_norm, b.phi.refined)

    P, dt, e0 = block_diag(KP, np.eye(7)), 5e-5, 0.5
    q22 = RobustTracker(est, KP, KD, 0.0, P=P).Q[7, 7]  # Q does not depend on the gain
    c = RobustTracker(est, KP, KD, rho, P=P, design="torque",
                      epsilon=2.0 * dt * q22 * b.B_M.refined * rho(np.sqrt(7) * e0))
    run = simulate_tracking(uset.ends[0], c, traj, duration=0.03, dt=dt, q0=traj(0.0)[0] + e0)
    out = ~run.in_layer
    assert out.sum() >= 10, "the run never left the layer: nothing was checked"
    assert np.all(run.v_dot[out] <= -run.e_P[out]), "dV/dt > -e^T P e outside the layer"
    pd = simulate_tracking(uset.ends[0], RobustTracker(est, KP, KD, 0.0, P=P, design="torque"), traj, 0.03, dt)
    assert np.any(pd.v_dot > -pd.e_P), "PD (from e = 0, where the model error dominates) should violate it"


def test_design_switch_commands_the_stated_torques():
    """tau - (Lambda_hat v0 + Gamma_hat) is rho u/||u|| for "torque", Lambda_hat rho u/||u|| for
    "book" and rho u / sqrt(u^T Lambda_hat^-1 u) for "weighted"; an unknown design is refused."""
    arm = Arm.from_robot("panda")
    rng = np.random.default_rng(6)
    q, v = rng.uniform(arm.lower, arm.upper), rng.normal(size=7)
    qd, vd, ad = q + 0.01 * rng.normal(size=7), v + 0.1 * rng.normal(size=7), rng.normal(size=7)
    e = np.concatenate([qd - q, vd - v])
    base = RobustTracker(arm, KP, KD, 0.0)
    u = base.Q[7:] @ e
    Lh = arm.joint_inertia(q)
    nominal = base.torque(q, v, qd, vd, ad)
    expect = {"torque": 3.0 * u / np.linalg.norm(u), "book": Lh @ (3.0 * u / np.linalg.norm(u)),
              "weighted": 3.0 * u / np.sqrt(u @ np.linalg.solve(Lh, u))}
    for design, extra in expect.items():
        tau = RobustTracker(arm, KP, KD, 3.0, design=design).torque(q, v, qd, vd, ad)
        assert np.allclose(tau - nominal, extra, rtol=LINALG_TOL, atol=1e-9), design
    with pytest.raises(InputError) as err:
        RobustTracker(arm, KP, KD, 1.0, design="sliding")
    assert err.value.name == "design" and err.value.value == "sliding"
