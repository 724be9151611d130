"""Joint-space dynamics of one arm over a batch of states, for sweeps of millions of samples.

One Pinocchio call per sample for ``crba`` (its upper triangle, symmetrized here in numpy),
and Pinocchio's threaded ``rneaInParallel`` over a ``ModelPool`` for ``Gamma = rnea(q, v, 0)``
(this Pinocchio 4.1 build has no ``crbaInParallel``). One thread by default: on this shared
2-core machine a second OpenMP thread gained nothing at 50k samples and cost ~1 ms per call
on small batches (spinning threads). Arrays are ``(B, n)`` and ``(B, n, n)``; joint space has
no frame, gravity is the arm model's (world axes). With the compiled extension built, the sweep
computes the same models with the same Pinocchio calls inside its kernel
(:mod:`coop_pin.robust.compiled_terms`); this module is the reference it is tested against, and
``N_THREADS`` / ``PARALLEL_MIN_BATCH`` set the kernel's threads too.
"""

from __future__ import annotations

import weakref

import numpy as np
import pinocchio as pin

from coop_pin.model.arm import Arm
from coop_pin.model.errors import InputError

N_THREADS = 1
PARALLEL_MIN_BATCH = 1024  # below this, always one thread
_POOLS: weakref.WeakKeyDictionary[Arm, pin.ModelPool] = weakref.WeakKeyDictionary()


def check_batch(arm: Arm, x, what: str) -> np.ndarray:
    """``x`` as a float array of shape (B, n); a wrong shape raises naming it."""
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != arm.nv:
        raise InputError(what, x.shape, f"shape (B, {arm.nv}) for arm {arm.name!r}")
    return x


def batch_inertia(arm: Arm, q) -> np.ndarray:
    """Joint-space inertia Lambda(q) of (2.4) per sample, shape (B, n, n), symmetric, kg m^2."""
    q = check_batch(arm, q, "q")
    model, data = arm.model, arm.data
    M = np.empty((q.shape[0], arm.nv, arm.nv))
    for i, qi in enumerate(q):
        M[i] = pin.crba(model, data, qi)  # upper triangle only
    return np.triu(M) + np.swapaxes(np.triu(M, 1), 1, 2)


def batch_nonlinear(arm: Arm, q, v, num_threads: int = N_THREADS) -> np.ndarray:
    """Gamma(q, v) of (2.4) per sample (Coriolis, centrifugal, gravity), shape (B, n), N m."""
    q, v = check_batch(arm, q, "q"), check_batch(arm, v, "v")
    if q.shape != v.shape:
        raise InputError("v", v.shape, f"the shape of q, {q.shape}")
    if q.shape[0] < PARALLEL_MIN_BATCH:
        num_threads = 1
    pool = _POOLS.get(arm)
    if pool is None:
        pool = _POOLS[arm] = pin.ModelPool(arm.model, max(2, num_threads))
    zeros = np.zeros((arm.nv, q.shape[0]))
    tau = pin.rneaInParallel(num_threads, pool, np.ascontiguousarray(q.T), np.ascontiguousarray(v.T), zeros)
    return np.ascontiguousarray(np.reshape(tau, (arm.nv, q.shape[0])).T)  # a 1-column result comes back 1-D
