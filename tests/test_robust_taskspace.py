"""Task-space disturbance bound (3.80)-(3.82) against the Arm's own J_bar, sample by sample."""

import numpy as np
import pytest

from coop_pin.model.arm import Arm
from coop_pin.robust.sweep import sobol_points
from coop_pin.robust.task_space_disturbance import batch_jacobian, task_space_bound, task_space_map

EXACT_TOL = 1e-9   # relative: two formulations of the same 6x7 linear algebra


@pytest.fixture(scope="module")
def xarm():
    return Arm.from_robot("xarm7")


def test_gain_is_jbar_transpose_lambda(xarm):
    rng = np.random.default_rng(3)
    q = rng.uniform(xarm.lower, xarm.upper, (4, 7))
    tm = task_space_map(xarm, q)
    J = batch_jacobian(xarm, q)
    for i in range(4):
        JbarT_L = xarm.dynamically_consistent_inverse(q[i]).T @ xarm.joint_inertia(q[i])  # (3.81)-(3.82)
        assert tm.gain[i] == pytest.approx(np.linalg.norm(JbarT_L, 2), rel=1e-8), "||J_bar^T Lambda||"
        assert tm.force_gain[i] == pytest.approx(np.linalg.norm(JbarT_L[:3], 2), rel=1e-8)
        assert tm.sigma_min[i] == pytest.approx(xarm.sigma_min(q[i]), rel=1e-10)
        assert np.allclose(J[i], xarm.jacobian(q[i]), atol=1e-12), "batched J is not the arm's world-axes J"


def test_bound_is_the_worst_disturbance_over_the_kept_samples(xarm):
    """h_bound(s) is attained: the largest ||h_tilde|| = ||J_bar^T Lambda eta|| (3.80)-(3.81) over
    the Sobol samples with sigma_min(J) >= s, each at its worst eta (||eta|| = eta_bound), from the
    Arm's own J_bar (3.82); likewise for the force and torque rows."""
    eta_bound, thresholds, n = 2.0, [0.2, 0.1, 0.05], 256
    b = task_space_bound(xarm, eta_bound, thresholds, n_samples=n)
    q = xarm.lower + sobol_points(xarm.nv, 0, n, 0) * (xarm.upper - xarm.lower)   # the samples it used
    worst = np.zeros((len(thresholds), 3))
    for qi in q:
        smin = xarm.sigma_min(qi)
        if smin < min(thresholds):
            continue
        A = xarm.dynamically_consistent_inverse(qi).T @ xarm.joint_inertia(qi)     # h_tilde = A eta
        h = []
        for rows in (slice(0, 6), slice(0, 3), slice(3, 6)):
            eta = eta_bound * np.linalg.svd(A[rows])[2][0]                           # worst direction
            h.append(np.linalg.norm(A[rows] @ eta))
        kept = np.array(thresholds) <= smin
        worst[kept] = np.maximum(worst[kept], h)
    assert np.allclose(b.h_bound, worst[:, 0], rtol=EXACT_TOL), "||h_tilde|| bound (3.81)"
    assert np.allclose(b.force_bound, worst[:, 1], rtol=EXACT_TOL), "force rows"
    assert np.allclose(b.torque_bound, worst[:, 2], rtol=EXACT_TOL), "torque rows"
    assert np.all(np.diff(b.n_kept) >= 0) and np.all(np.diff(b.h_bound) >= 0), "bound not monotone in s"
    assert np.all(b.h_bound <= b.force_bound + b.torque_bound + 1e-9), "||[A; B]|| <= ||A|| + ||B||"
