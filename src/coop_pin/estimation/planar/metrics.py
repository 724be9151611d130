"""Convergence measures of an :class:`~coop_pin.estimation.planar.adaptive.AdaptiveRun`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Default tolerances for "converged": 1 cm, 0.01 rad, 0.1 N.
R_TOL, PHI_TOL, FORCE_TOL = 0.01, 0.01, 0.1


def settling_time(t, err, tol: float) -> float:
    """First time after which ``|err| <= tol`` until the end of the record, s.

    ``inf`` when the last sample still exceeds ``tol`` (or it is not finite); 0 when never exceeded.
    """
    bad = np.nonzero(~(np.abs(np.asarray(err)) <= tol))[0]
    if len(bad) == 0:
        return 0.0
    return float(np.inf) if bad[-1] == len(t) - 1 else float(t[bad[-1] + 1])


@dataclass(frozen=True)
class Convergence:
    """Settling times (s, ``inf`` = not settled) and end-of-run errors of one run.

    Attributes
    ----------
    r_time, phi_time : ndarray, shape (N-1,)
        Settling of ``|r_tilde_1j|`` to ``r_tol`` and ``|phi_tilde_1j|`` to ``phi_tol``.
    force_time : float
        Settling of ``max_i |f_i|`` to ``force_tol``.
    r_final, phi_final : ndarray, shape (N-1,)
        ``|r_tilde_1j|`` (m) and ``|phi_tilde_1j|`` (rad) at the end.
    force_final : float
        ``max_i |f_i|`` at the end, N.
    goal_miss : ndarray, shape (2,)
        Final object position error (m) and orientation error (rad) against the integral of
        the desired twist (the goal pose (4.87) for the thesis example).
    """

    r_time: np.ndarray
    phi_time: np.ndarray
    force_time: float
    r_final: np.ndarray
    phi_final: np.ndarray
    force_final: float
    goal_miss: np.ndarray


def convergence(run, goal_pose, r_tol=R_TOL, phi_tol=PHI_TOL, force_tol=FORCE_TOL) -> Convergence:
    """Settling times and final errors of ``run`` against ``goal_pose`` (3,) world ``(x, y, theta)``."""
    r_err = np.linalg.norm(run.r_error, axis=-1)
    phi_err = np.abs(run.phi_error)
    f_max = np.linalg.norm(run.forces, axis=-1).max(axis=1)
    goal = np.asarray(goal_pose, dtype=float)
    miss = np.array([np.linalg.norm(run.object_pose[-1, :2] - goal[:2]), run.object_pose[-1, 2] - goal[2]])
    return Convergence(
        r_time=np.array([settling_time(run.t, e, r_tol) for e in r_err.T]),
        phi_time=np.array([settling_time(run.t, e, phi_tol) for e in phi_err.T]),
        force_time=settling_time(run.t, f_max, force_tol),
        r_final=r_err[-1], phi_final=phi_err[-1], force_final=float(f_max[-1]), goal_miss=miss)
