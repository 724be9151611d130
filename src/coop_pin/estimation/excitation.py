"""Persistent excitation (A.12) and the identifiability conditions of Propositions 2-4.

- :func:`pe_measure`: the windowed Gram ``int_t^{t+dT} W^T W dr`` of a sampled regressor and
  its extreme eigenvalues ``alpha_1(t) <= alpha_2(t)`` (A.12);
- :func:`orientation_regressor` ``S(^i omega_o)`` (4.19) and :func:`displacement_regressor`
  ``S(omega_dot) + S(omega)^2`` (4.25) for SE(3); Propositions 2 and 3 both ask
  ``omega_dot not in Im(omega)`` (4.15)/(4.23), i.e. ``omega x omega_dot != 0``;
- :func:`planar_sensitivity` (4.33) for SE(2) and :func:`proposition4_margin`, the
  non-collinearity (4.29) of two body-frame twists.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coop_pin.estimation.planar.kinematics import S90, rot2, s_op
from coop_pin.model import checks as check
from coop_pin.model.errors import InputError
from coop_pin.model.spatial import skew


@dataclass(frozen=True)
class PEMeasure:
    """Windowed-Gram excitation of a regressor, (A.12).

    Attributes
    ----------
    t : ndarray, shape (K,)
        Window start times, s.
    lambda_min, lambda_max : ndarray, shape (K,)
        Extreme eigenvalues of the Gram over ``[t, t + window]``.
    alpha1, alpha2 : float
        ``min lambda_min`` and ``max lambda_max``: the constants of (A.12) on this record;
        ``alpha1 > 0`` means excited over every window of the record.
    """

    t: np.ndarray
    lambda_min: np.ndarray
    lambda_max: np.ndarray
    alpha1: float
    alpha2: float


def pe_measure(W, t, window: float) -> PEMeasure:
    """Persistent-excitation measure (A.12) of sampled regressors ``W(t_k)``.

    The Gram is integrated by the trapezoidal rule; windows start at every sample whose
    window end lies in the record (end interpolated linearly between samples).

    Parameters
    ----------
    W : ndarray, shape (T, m, d)
    t : ndarray, shape (T,)
    window : float
        ``Delta T`` of (A.12), s.

    Raises
    ------
    InputError
        ``name`` ``"W"``, ``"t"`` or ``"window"``: fewer than 2 or non-finite samples, times
        not strictly increasing, a window outside ``(0, t[-1] - t[0]]``.
    """
    W = check.array("W", W, (None, None, None))
    if len(W) < 2:
        raise InputError("W", W, "regressor samples of shape (T, m, d) with T >= 2")
    t = check.array("t", t, (len(W),))
    if np.any(np.diff(t) <= 0):
        raise InputError("t", t, f"{len(W)} strictly increasing times (s)")
    span = t[-1] - t[0]
    if not (0.0 < window <= span):
        raise InputError("window", window, f"a length in (0, {span:.6g}] s, the span of t")
    WtW = np.einsum("kmi,kmj->kij", W, W)
    cum = np.concatenate([np.zeros((1,) + WtW.shape[1:]),
                          np.cumsum(0.5 * (WtW[1:] + WtW[:-1]) * np.diff(t)[:, None, None], axis=0)])
    starts = t[t + window <= t[-1] + 1e-12 * span]
    end = np.stack([np.interp(starts + window, t, cum[:, i, j])
                    for i in range(cum.shape[1]) for j in range(cum.shape[2])], -1)
    gram = end.reshape(len(starts), *cum.shape[1:]) - cum[:len(starts)]
    eig = np.linalg.eigvalsh(0.5 * (gram + np.swapaxes(gram, 1, 2)))
    return PEMeasure(t=starts, lambda_min=eig[:, 0], lambda_max=eig[:, -1],
                     alpha1=float(eig[:, 0].min()), alpha2=float(eig[:, -1].max()))


def orientation_regressor(omega_i) -> np.ndarray:
    """Regressor ``S(^i omega_o)`` of (4.19) for the linearized orientation error, shape (..., 3, 3)."""
    return skew(omega_i)


def displacement_regressor(omega, omega_dot) -> np.ndarray:
    """Regressor ``W_r = S(omega_dot) + S(omega) S(omega)`` of (4.25), object frame, shape (..., 3, 3).

    ``det W_r = -|omega x omega_dot|^2``: full rank exactly when Proposition 3's (4.23) holds.
    """
    S = skew(omega)
    return skew(omega_dot) + S @ S


def proposition2_margin(omega, omega_dot) -> np.ndarray:
    """``|omega x omega_dot|``, shape (...): zero exactly when (4.15)/(4.23) fails
    (``omega_dot`` in ``Im(omega)``), the condition of Propositions 2 and 3."""
    return np.linalg.norm(np.cross(omega, omega_dot), axis=-1)


def planar_sensitivity(v_o, omega, r, phi) -> np.ndarray:
    """Output sensitivity (4.33) of ``^i pdot_i`` with respect to ``(r_i, phi_i)``, shape (2, 3).

    Model (4.30) in this package's convention (``R(phi)`` maps {i} into {o}):
    ``^i pdot_i = R(phi)^T [^o pdot_o + omega s(r)]``. Its derivatives are
    ``omega R(phi)^T S90`` and ``-R(phi)^T S90 (^o pdot_o + omega s(r))``; (4.33) prints
    ``R(phi - pi/2)`` for both, which differs by a sign per column (rank unchanged).
    """
    Rt = rot2(phi).T
    vbar = np.asarray(v_o, dtype=float) + omega * s_op(r)
    return np.column_stack([omega * Rt @ S90, -Rt @ S90 @ vbar])


def proposition4_margin(twist1, twist2) -> float:
    """Non-collinearity (4.29) of two planar body-frame twists ``[v_x, v_y, omega]``.

    The norm of ``Q twist2`` of (4.36), ``Q = [omega_1 I_2, -pdot_1]``, whose kernel is
    ``span(twist1)`` (4.37); zero exactly when the twists are collinear.
    """
    t1, t2 = np.asarray(twist1, dtype=float), np.asarray(twist2, dtype=float)
    Q = np.column_stack([t1[2] * np.eye(2), -t1[:2]])
    return float(np.linalg.norm(Q @ t2))
