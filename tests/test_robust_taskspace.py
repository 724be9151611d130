"""Task-space disturbance bound (3.80)-(3.82) against the Arm's own J_bar."""

import numpy as np
import pytest

from coop_pin.model.arm import Arm
from coop_pin.robust.taskspace import task_space_bound, task_space_map


@pytest.fixture(scope="module")
def xarm():
    return Arm.from_robot("xarm7")


def test_gain_is_jbar_transpose_lambda(xarm):
    rng = np.random.default_rng(3)
    q = rng.uniform(xarm.lower, xarm.upper, (4, 7))
    tm = task_space_map(xarm, q)
    for i in range(4):
        JbarT_L = xarm.dynamically_consistent_inverse(q[i]).T @ xarm.joint_inertia(q[i])  # (3.81)-(3.82)
        assert tm.gain[i] == pytest.approx(np.linalg.norm(JbarT_L, 2), rel=1e-8), "||J_bar^T Lambda||"
        assert tm.force_gain[i] == pytest.approx(np.linalg.norm(JbarT_L[:3], 2), rel=1e-8)
        assert tm.sigma_min[i] == pytest.approx(xarm.sigma_min(q[i]), rel=1e-10)


def test_bound_grows_as_threshold_shrinks(xarm):
    b = task_space_bound(xarm, eta_bound=2.0, thresholds=[0.2, 0.1, 0.05, 0.01], n_samples=512)
    assert np.all(np.diff(b.n_kept) >= 0) and np.all(np.diff(b.h_bound) >= 0), "bound not monotone in s"
    assert b.h_bound == pytest.approx(2.0 * b.gain)
    assert np.all(b.h_bound <= b.force_bound + b.torque_bound + 1e-9), "||[A; B]|| <= ||A|| + ||B||"
