"""Definition 1 internal wrenches (3.10) along a closed-loop run: the analysis of chapter 3 applied
to what the controllers of :mod:`coop_pin.control` did."""

from __future__ import annotations

import numpy as np

from coop_pin.analysis.internal import internal_wrenches
from coop_pin.control.impedance_laws import kinematic_wrench
from coop_pin.control.loop import LoopResult
from coop_pin.model.impedance_params import ImpedanceParams


def definition1_internal_wrenches(system, result: LoopResult, coordinator, params: ImpedanceParams) -> np.ndarray:
    """Internal wrenches of Definition 1, (3.10), along a run, shape (T, N, 6).

    ``h_int = A^T (A M^-1 A^T)^-1 (b - A xdd^x)`` (:func:`coop_pin.analysis.internal.internal_wrenches`)
    with the virtual inertias M_i and the motion-controller accelerations
    ``xdd^x_i = M_i^-1 h^x_i`` (3.5), (2.22) evaluated at the measured EE states (Assumption 1:
    ``x_i ~ x_i*``) and the setpoints of ``coordinator`` (the one that ran, already started).
    """
    M = np.array([params.M] * system.N)
    out = np.empty_like(result.trajectory.wrenches)
    for k, (t, q, v) in enumerate(zip(result.trajectory.t, result.trajectory.q, result.trajectory.v)):
        q, v = [qi[:a.nq] for a, qi in zip(system.arms, q)], [vi[:a.nv] for a, vi in zip(system.arms, v)]
        xdd = [params.M_inv @ kinematic_wrench(params, arm.ee_pose(qi), arm.jacobian(qi) @ vi, sp)
               for arm, qi, vi, sp in zip(system.arms, q, v, coordinator(t))]
        r = system.grasp_vectors(system.object_pose(q))
        out[k] = internal_wrenches(r, M, np.concatenate(xdd), system.object_twist(q, v)[3:]).reshape(-1, 6)
    return out
