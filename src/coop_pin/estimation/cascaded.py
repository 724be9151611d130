"""SE(3) cascaded grasp estimation from local velocity measurements (4.14)-(4.25), velocity form.

Beyond the thesis (which analyses identifiability only): the relative grasp of EE j with
respect to EE 1 -- rotation ``1R_j`` and displacement ``^1 r_1j`` -- from what each arm
measures in its own EE frame, with no common frame:

1. orientation, Wahba's problem for (4.14): ``^1 omega = 1R_j ^j omega`` at every sample, solved
   in closed form (SVD of the attitude profile matrix, equivalent to Davenport's q-method);
2. displacement, the velocity form of (4.22) (rigid-body transport (2.31)) with the estimated
   rotation: ``1R_j ^j v_j - ^1 v_1 = omega x r_1j = S(^1 omega) r_1j``, linear least squares.

Both regressors have Gram ``int S(omega)^T S(omega)`` (4.20): Propositions 2 and 3 share one
condition, so one PE monitor (A.12) guards both. Below ``min_excitation`` the estimate is
withheld (``excited=False``) instead of returning a meaningless number.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coop_pin.estimation.excitation import orientation_regressor, pe_measure
from coop_pin.model import checks as check
from coop_pin.model.errors import InputError


def ee_local_twists(system, q, v) -> np.ndarray:
    """Each end effector's twist ``[v; omega]`` in its own EE frame, shape (N, 6).

    What arm i measures from its own joint encoders and kinematics (Assumption 3).
    """
    out = np.empty((system.N, 6))
    for i, (arm, qi, vi) in enumerate(zip(system.arms, q, v)):
        Rt = arm.ee_pose(qi).rotation.T
        tw = arm.jacobian(qi) @ vi
        out[i] = np.concatenate([Rt @ tw[:3], Rt @ tw[3:]])
    return out


def wahba_rotation(a, b, weights=None) -> np.ndarray:
    """Rotation R minimizing ``sum_k w_k |a_k - R b_k|^2`` (Wahba's problem), shape (3, 3).

    SVD of ``B = sum w_k a_k b_k^T``: ``R = U diag(1, 1, det(U V^T)) V^T``.

    Parameters
    ----------
    a, b : ndarray, shape (T, 3)
        Observations in the target and source frames (here ``^1 omega``, ``^j omega``).
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    w = np.ones(len(a)) if weights is None else np.asarray(weights, float)
    U, _, Vt = np.linalg.svd(np.einsum("k,ka,kb->ab", w, a, b))
    return U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt


def relative_displacement(v_ref, v_j_ref_axes, omega_ref) -> np.ndarray:
    """Least-squares ``r`` (3,) of ``v_j - v_ref = omega x r`` over all samples, reference axes."""
    W = orientation_regressor(omega_ref).reshape(-1, 3)         # S(omega) stacked, (3T, 3)
    y = (np.asarray(v_j_ref_axes) - np.asarray(v_ref)).reshape(-1)
    return np.linalg.lstsq(W, y, rcond=None)[0]


@dataclass(frozen=True)
class CascadedEstimate:
    """Relative grasps of EE 2..N with respect to EE 1, or why there is none.

    Attributes
    ----------
    excited : bool
        The PE monitor's verdict ``alpha1 / max(alpha2, 1) >= min_excitation``; when False,
        ``R`` and ``r`` are None and :attr:`message` says why.
    alpha1, alpha2 : float
        (A.12) constants of ``S(^1 omega)`` over the record (windowed).
    R : ndarray, shape (N-1, 3, 3) or None
        ``1R_j``: EE j's axes in EE 1's frame.
    r : ndarray, shape (N-1, 3) or None
        ``^1 r_1j``: EE j's origin from EE 1's, EE 1 axes, m.
    window : float
        The PE window Delta T of (A.12), s.
    min_excitation : float
        The threshold on ``alpha1 / max(alpha2, 1)`` (dimensionless).
    """

    excited: bool
    alpha1: float
    alpha2: float
    R: np.ndarray | None
    r: np.ndarray | None
    window: float
    min_excitation: float

    @property
    def message(self) -> str:
        """The verdict in words."""
        if self.excited:
            return "persistently exciting"
        return (f"not persistently exciting: alpha_1 = {self.alpha1:.3e} (relative "
                f"{self.alpha1 / max(self.alpha2, 1.0):.2e}) of the {self.window} s windowed Gram of S(omega) "
                f"is below min_excitation = {self.min_excitation:.1e}; omega keeps one direction "
                "(Propositions 2/3), the relative grasp is not identifiable from this motion")


def cascaded_estimate(t, twists, window: float, min_excitation: float = 1e-3) -> CascadedEstimate:
    """Cascaded estimate from recorded local twists ``twists`` (T, N, 6), times ``t`` (T,).

    ``min_excitation`` bounds ``alpha_1 / max(alpha_2, 1)`` from below (dimensionless).
    """
    tw = check.array("twists", twists, (None, None, 6))
    if tw.shape[0] < 2 or tw.shape[1] < 2:
        raise InputError("twists", tw, "local EE twists of shape (T, N, 6) with T >= 2 samples and N >= 2 EEs")
    w1, v1 = tw[:, 0, 3:], tw[:, 0, :3]
    pe = pe_measure(orientation_regressor(w1), t, window)
    if not pe.alpha1 / max(pe.alpha2, 1.0) >= min_excitation:
        return CascadedEstimate(False, pe.alpha1, pe.alpha2, None, None, window, min_excitation)
    R = np.array([wahba_rotation(w1, tw[:, j, 3:]) for j in range(1, tw.shape[1])])
    r = np.array([relative_displacement(v1, tw[:, j, :3] @ R[j - 1].T, w1) for j in range(1, tw.shape[1])])
    return CascadedEstimate(True, pe.alpha1, pe.alpha2, R, r, window, min_excitation)
