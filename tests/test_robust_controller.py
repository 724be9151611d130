"""Robust tracking controller (3.71)-(3.73) and the single-arm RK4 closed loop."""

import numpy as np
import pytest
from scipy.linalg import block_diag, expm

from coop_pin.model.arm import Arm
from coop_pin.model.errors import InputError
from coop_pin.robust import nominal_estimate
from coop_pin.robust.controllers import RobustTracker
from coop_pin.robust.gains import book_gain, gain_norm
from coop_pin.robust.sweep import UncertainSet, sweep_bounds
from coop_pin.robust.tracking_simulation import SineTrajectory, simulate_tracking

KP, KD = 100.0 * np.eye(7), 20.0 * np.eye(7)
P = block_diag(KP, np.eye(7))  # sliding surface xi_tilde_dot + 10 xi_tilde = 0 (see notebook 05)
ZOH_TOL = 1e-4  # torque held over each 0.1 ms step: O(dt) deviation from the continuous loop
Q0 = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 2.0, 0.8])


@pytest.fixture(scope="module")
def panda():
    return Arm.from_robot("panda")


def test_lyapunov_and_laws(panda):
    c = RobustTracker(panda, KP, KD, rho=2.0, P=P, epsilon=0.1)
    assert np.allclose(c.H.T @ c.Q + c.Q @ c.H, -P, atol=1e-9), "Q does not solve H^T Q + Q H = -P"
    assert np.all(np.linalg.eigvalsh(c.Q) > 0), "Q not positive definite"
    rng = np.random.default_rng(0)
    e = rng.normal(size=14)
    u = c.Q[7:] @ e
    d = RobustTracker(panda, KP, KD, rho=2.0, P=P)
    assert np.linalg.norm(d.robust_term(e)) == pytest.approx(2.0), "discontinuous law: ||w|| != rho"
    assert np.allclose(d.robust_term(e) / 2.0, u / np.linalg.norm(u)), "w not along u = D^T Q e"
    e_in = e * (0.5 * c.epsilon / np.linalg.norm(u))  # ||u|| = epsilon / 2: inside the layer
    assert np.allclose(c.robust_term(e_in), 2.0 * (c.Q[7:] @ e_in) / c.epsilon), "boundary layer law"
    for epsilon in (0.0, -1.0, float("nan")):
        with pytest.raises(InputError) as err:
            RobustTracker(panda, KP, KD, rho=1.0, epsilon=epsilon)
        assert err.value.name == "epsilon" and err.value.value is epsilon


def test_exact_model_gives_the_linear_error_dynamics(panda):
    """Lambda_hat = Lambda, rho = 0: e(t) -> expm(H t) e0 (2.6)-(2.8), at first order in dt (ZOH)."""
    traj = SineTrajectory(Q0, np.full(7, 0.2), np.linspace(1.0, 2.0, 7))
    c = RobustTracker(panda, KP, KD, rho=0.0)
    e0 = np.concatenate([np.full(7, 0.01), np.zeros(7)])
    errs = []
    for dt in (1e-3, 1e-4):
        run = simulate_tracking(panda, c, traj, duration=0.15, dt=dt, q0=traj(0.0)[0] - e0[:7])
        qd, vd, _ = traj(run.t[-1])
        e = np.concatenate([qd - run.q[-1], vd - run.v[-1]])
        errs.append(np.abs(e - expm(c.H * run.t[-1]) @ e0).max())
    assert errs[1] < ZOH_TOL, f"closed loop differs from expm(H t) e0 by {errs[1]:.2e}"
    assert 5.0 < errs[0] / errs[1] < 20.0, f"not first order in dt (zero-order hold): {errs}"


def test_boundary_layer_meets_the_predicted_ultimate_bound(panda):
    uset = UncertainSet(panda, (0.0, 0.0), link_error=0.05, seed=0)
    est = nominal_estimate(panda)
    b = sweep_bounds(uset, est, 512, n_starts=1, hops=0)
    traj = SineTrajectory(Q0, np.full(7, 0.2), np.linspace(1.0, 2.0, 7))
    a, K = b.alpha.refined, gain_norm(KP, KD)

    def rho(e_norm):  # the book condition at the current ||e||
        return book_gain(a, traj.acceleration_bound, K, e_norm, b.B_M.refined, b.phi.refined)

    c = RobustTracker(est, KP, KD, rho, P=P, epsilon=0.05)
    run = simulate_tracking(uset.ends[0], c, traj, duration=1.0, dt=5e-4, q0=traj(0.0)[0] + 0.01)
    assert np.all(run.eta_norm <= run.rho), "||eta|| > rho along the run: the gain is not sufficient"
    assert run.ultimate(0.5) <= c.ultimate_bound(run.rho.max()), "tracking error above the predicted bound"
    pd = simulate_tracking(uset.ends[0], RobustTracker(est, KP, KD, 0.0), traj, 1.0, 5e-4, q0=traj(0.0)[0] + 0.01)
    assert run.ultimate(0.5) < pd.ultimate(0.5), "the robust term did not reduce the tracking error"
