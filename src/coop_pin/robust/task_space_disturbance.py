"""Lemma 3's disturbance mapped to the end effector, eqs. (3.80)-(3.82).

``tau_tilde = Lambda eta`` (3.80) and ``h_tilde = J_bar^T tau_tilde`` (3.81) with the
dynamically consistent inverse ``J_bar = Lambda^-1 J^T M^Lambda`` (3.82), hence
``h_tilde = M^Lambda J eta`` and ``||h_tilde|| <= ||M^Lambda J|| ||eta|| <= ||M^Lambda J|| rho``.
``||M^Lambda J||`` grows without bound near singular poses, so the bound is taken over the
part of the joint box where ``sigma_min(J) >= s``. Wrenches are ``[f; t]`` at the EE origin in
world axes (N, N m); the force and torque rows are bounded separately too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from coop_pin.model.arm import Arm
from coop_pin.robust.sweep import sobol_points
from coop_pin.robust.uncertain_models import batch_inertia, check_batch


@dataclass
class TaskSpaceMap:
    """Per-sample factors of (3.81) at B configurations; arrays of shape (B,).

    Attributes
    ----------
    sigma_min : smallest singular value of J (world axes)
    gain : ||M^Lambda J|| = ||J_bar^T Lambda||, (N or N m) per (rad/s^2)
    force_gain, torque_gain : the same for the force rows / torque rows of ``M^Lambda J``
    """

    sigma_min: np.ndarray
    gain: np.ndarray
    force_gain: np.ndarray
    torque_gain: np.ndarray


def batch_jacobian(arm: Arm, q) -> np.ndarray:
    """EE Jacobians (2.3) per sample, shape (B, 6, n), world axes at the EE origin (the arm's
    model is rooted in the world)."""
    q = check_batch(arm, q, "q")
    out = np.empty((q.shape[0], 6, arm.nv))
    for i, qi in enumerate(q):
        out[i] = pin.computeFrameJacobian(arm.model, arm.data, qi, arm.ee_id, pin.LOCAL_WORLD_ALIGNED)
    return out


def task_space_map(arm: Arm, q) -> TaskSpaceMap:
    """``sigma_min(J)`` and ``||M^Lambda J||`` of (3.81)-(3.82) at ``q`` (B, n); singular poses
    give a large but finite gain (the inverse is taken in least squares form)."""
    J = batch_jacobian(arm, q)
    L = batch_inertia(arm, q)
    JLinvJt = J @ np.linalg.solve(L, np.swapaxes(J, 1, 2))
    MJ = np.linalg.solve(JLinvJt, J)  # M^Lambda J
    sv = np.linalg.svd(J, compute_uv=False)
    norms = [np.linalg.svd(X, compute_uv=False)[:, 0] for X in (MJ, MJ[:, :3], MJ[:, 3:])]
    return TaskSpaceMap(sv[:, -1], *norms)


@dataclass
class TaskSpaceBound:
    """``sup ||h_tilde||`` over ``sigma_min(J) >= s`` for each threshold; arrays of shape (S,).

    Attributes
    ----------
    s : thresholds;  n_kept : samples with sigma_min >= s
    gain : sup ||M^Lambda J|| there;  h_bound : ``gain * eta_bound`` (mixed N, N m)
    force_bound, torque_bound : N and N m
    eta_bound : the joint-acceleration bound used (rho of (3.72)), rad/s^2
    n_samples : Sobol samples of the joint box
    """

    s: np.ndarray
    n_kept: np.ndarray
    gain: np.ndarray
    h_bound: np.ndarray
    force_bound: np.ndarray
    torque_bound: np.ndarray
    eta_bound: float
    n_samples: int


def task_space_bound(arm: Arm, eta_bound: float, thresholds, n_samples: int = 4096, seed: int = 0) -> TaskSpaceBound:
    """Bound of ``||h_tilde||`` (3.81) over the joint box restricted to ``sigma_min(J) >= s``."""
    x = sobol_points(arm.nv, 0, n_samples, seed)
    tm = task_space_map(arm, arm.lower + x * (arm.upper - arm.lower))
    s = np.asarray(thresholds, dtype=float)
    sup = {k: np.array([getattr(tm, k)[tm.sigma_min >= si].max(initial=0.0) for si in s])
           for k in ("gain", "force_gain", "torque_gain")}
    kept = np.array([np.count_nonzero(tm.sigma_min >= si) for si in s])
    return TaskSpaceBound(s, kept, sup["gain"], sup["gain"] * eta_bound, sup["force_gain"] * eta_bound,
                          sup["torque_gain"] * eta_bound, float(eta_bound), n_samples)
