"""Gauss' closed-chain dynamics (2.47) at B states in one call: the compiled kernel's batch.

The reference is :func:`coop_pin.dynamics.gauss.gauss_dynamics` row by row, which is also what
runs where ``coop_pin.kernels.compiled("gauss_batch")`` is False (the extension not built, or
switched to the reference: :func:`coop_pin.reference`, ``COOP_PIN_REFERENCE``).
"""

from __future__ import annotations

import numpy as np

from coop_pin import kernels
from coop_pin.dynamics import compiled
from coop_pin.dynamics.gauss import gauss_dynamics
from coop_pin.dynamics.records import GaussBatchResult
from coop_pin.dynamics.solve import check_baumgarte
from coop_pin.dynamics.stack import stack_for
from coop_pin.model import checks as check
from coop_pin.model.errors import InputError


def gauss_batch(system, Q, V, T, baumgarte=None, object_wrench=None, threads: int = 1,
                check_regular: bool = True) -> GaussBatchResult:
    """Gauss (2.47) at the rows of ``Q, V, T``, shape (B, sum nv) each (arms stacked).

    Parameters
    ----------
    system : CooperativeSystem
    Q, V, T : array_like, shape (B, sum nv)   joint positions (rad), velocities (rad/s), torques (N m)
    baumgarte : (alpha, beta) or None        as in :func:`~coop_pin.dynamics.solve.constrained_dynamics`
    object_wrench : array_like, shape (B, 6) or (6,), optional
        ``h_tilde_o`` (2.28) per row, or one for all rows: ``[f; t]`` at the COM, world axes.
    threads : int
        Worker threads of the kernel, each with its own ``pinocchio.Data`` and scratch.
    check_regular : bool                     as in ``constrained_dynamics``

    Returns
    -------
    GaussBatchResult

    Raises
    ------
    InputError
        Naming ``"Q"``, ``"V"``, ``"T"``, ``"object_wrench"``, ``"baumgarte"`` or ``"threads"``, before any work.
    SingularPoseError
        For the first row at which an arm is singular (with ``check_regular``).
    """
    Q, V, T, W = batch_inputs(system, Q, V, T, object_wrench)
    baumgarte = check_baumgarte(baumgarte)
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise InputError("threads", threads, "an integer >= 1")
    if not kernels.compiled("gauss_batch"):
        return _reference_batch(system, Q, V, T, W, baumgarte, check_regular)
    stack = stack_for(system)
    alpha, beta = (0.0, 0.0) if baumgarte is None else baumgarte
    out = compiled.kernel_for(system, stack).solve_batch(
        Q, V, T, alpha, beta, baumgarte is not None, np.empty((0, 6)) if W is None else W, int(threads))
    for k in np.flatnonzero(out.status):        # the single solve decides and raises the error, or solves the row
        row = compiled.compiled_gauss_dynamics(system, Q[k], V[k], T[k], baumgarte, check_regular,
                                               None if W is None else W[k], stack)
        out.ddq[k], out.a_o[k], out.h[k], out.h_o[k] = (np.concatenate(row.ddq), row.object_acceleration,
                                                        row.wrenches.ravel(), row.object_wrench)
    return GaussBatchResult(out.ddq, out.a_o, out.h.reshape(len(Q), stack.N, 6), out.h_o)


def batch_inputs(system, Q, V, T, object_wrench):
    """Checked C-contiguous float (B, sum nv) arrays and the (B, 6) wrenches or None (errors name
    ``"Q"``, ``"V"``, ``"T"``, ``"object_wrench"``); also the batched derivatives' check."""
    nv = sum(arm.nv for arm in system.arms)
    Q = np.ascontiguousarray(check.array("Q", Q, (None, nv)))
    V = np.ascontiguousarray(check.array("V", V, (len(Q), nv)))
    T = np.ascontiguousarray(check.array("T", T, (len(Q), nv)))
    if object_wrench is None:
        return Q, V, T, None
    W = check.array("object_wrench", object_wrench, (6,) if np.ndim(object_wrench) == 1 else (len(Q), 6))
    return Q, V, T, np.ascontiguousarray(np.broadcast_to(W, (len(Q), 6)))


def _reference_batch(system, Q, V, T, W, baumgarte, check_regular) -> GaussBatchResult:
    """:func:`gauss_batch` by the Python reference, row by row."""
    stack = stack_for(system)
    rows = [gauss_dynamics(system, Q[k], V[k], T[k], baumgarte, check_regular, None if W is None else W[k], stack)
            for k in range(len(Q))]
    B = len(Q)
    return GaussBatchResult(np.array([np.concatenate(r.ddq) for r in rows]).reshape(B, -1),
                            np.array([r.object_acceleration for r in rows]).reshape(B, 6),
                            np.array([r.wrenches for r in rows]).reshape(B, stack.N, 6),
                            np.array([r.object_wrench for r in rows]).reshape(B, 6))
