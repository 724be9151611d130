"""Static compliance of position-based impedance with its joint PD in series (section 2.1.2).

Theorem 5's apparent stiffness K = sum G_i K_i G_i^T (3.39) assumes each end effector follows
its commanded pose x*_i exactly. The position-based impedance
(:class:`coop_pin.control.position_impedance.PositionBasedImpedance`) tracks x*_i with the
joint PD (2.7) ``mu = K_P (xi* - xi) + K_D (xid* - xid) + xidd^d`` behind feedback
linearization (2.5) with the model ``Lambda_hat, Gamma_hat``. At rest, with ``dh_i = h_i - h_i^d``
the unexpected EE wrench (world axes at the EE origin, on the EE) and ``x^d_i`` the setpoint:

- the impedance puts the commanded pose at ``x*_i - x^d_i = K_i^-1 dh_i`` (2.11);
- the arm sits off it by ``x_i - x*_i = K_P^-1 J Lambda_hat^-1 (J^T dh_i + Gamma_hat - Gamma)``
  minus ``K_P^-1 M_i^-1 dh_i`` where the acceleration feed-forward is ``"motion"`` (it leaves out
  ``J^+ M_i^-1 dh_i``, the part of xidd* driven by the wrench reading, which does not vanish at
  rest).

So each EE is a compliance ``C_i = K_i^-1 + K_P^-1 (J Lambda_hat^-1 J^T - M_i^-1)`` with an
offset ``d_i = K_P^-1 J Lambda_hat^-1 (Gamma_hat - Gamma)`` from the model's gravity error, and
the rigidly held object settles at ``(sum G_i C_i^-1 G_i^T) dx_o = w + sum G_i C_i^-1 d_i``, where
``w = sum G_i dh_i`` is the unexpected load (e.g. an unknown payload's weight ``[m g; 0]``) and
``dx_o = [dp_o; dtheta_o]`` the object's small displacement from its setpoint (world axes at the COM).
"""

from __future__ import annotations

import numpy as np

from coop_pin.control.position_impedance import FEEDFORWARDS
from coop_pin.model import checks as check
from coop_pin.model.errors import InputError
from coop_pin.model.impedance_params import ImpedanceParams


def ee_compliance(params: ImpedanceParams, J, Lambda_hat, kp: float, feedforward: str = "motion") -> np.ndarray:
    """Static compliance ``C_i`` of one impedance-controlled EE with its joint PD in series.

    Parameters
    ----------
    params : ImpedanceParams
        The EE's impedance (K_i, M_i of (2.13)-(2.15)).
    J : array_like, shape (6, nv)
        Geometric Jacobian (2.3) at the rest pose, world axes at the EE origin.
    Lambda_hat : array_like, shape (nv, nv)
        The controller's joint-space inertia model of (2.5), kg m^2.
    kp : float
        Joint PD gain K_P of (2.7), 1/s^2.
    feedforward : {"motion", "full", "none"}
        The controller's acceleration feed-forward; ``"motion"`` subtracts ``K_P^-1 M_i^-1``.

    Returns
    -------
    ndarray, shape (6, 6)
        ``dx_i = C_i dh_i``: EE displacement ``[dp; dtheta]`` (m, rad) per unexpected EE wrench
        ``[f; t]`` (N, N m), world axes.
    """
    J = check.array("J", J, (6, None))
    kp = check.positive_number("kp", kp, "1/s^2")
    check.one_of("feedforward", feedforward, FEEDFORWARDS)
    joint = J @ np.linalg.solve(check.array("Lambda_hat", Lambda_hat, (J.shape[1], J.shape[1])), J.T)
    if feedforward == "motion":
        joint = joint - params.M_inv
    K_inv = np.diag([1.0 / params.k] * 3 + [1.0 / params.kappa] * 3)
    return K_inv + joint / kp


def gravity_offset(J, Lambda_hat, torque_error, kp: float) -> np.ndarray:
    """EE offset ``d_i = K_P^-1 J Lambda_hat^-1 (Gamma_hat - Gamma)`` from a static model error.

    Parameters
    ----------
    J : array_like, shape (6, nv)
    Lambda_hat : array_like, shape (nv, nv)
    torque_error : array_like, shape (nv,)
        ``Gamma_hat - Gamma`` at rest (the gravity torques' error), N m.
    kp : float
        1/s^2.

    Returns
    -------
    ndarray, shape (6,)
        m and rad, world axes at the EE origin.
    """
    J = check.array("J", J, (6, None))
    nv = J.shape[1]
    tau = check.array("torque_error", torque_error, (nv,))
    kp = check.positive_number("kp", kp, "1/s^2")
    return J @ np.linalg.solve(check.array("Lambda_hat", Lambda_hat, (nv, nv)), tau) / kp


def object_displacement(Gb, C, load, offsets=None) -> np.ndarray:
    """Rest displacement of a rigidly held object under an unexpected load.

    Solves ``(sum G_i C_i^-1 G_i^T) dx_o = load + sum G_i C_i^-1 d_i`` (module docstring).

    Parameters
    ----------
    Gb : array_like, shape (N, 6, 6)
        Grasp blocks G_i (2.45) at the rest pose (:func:`coop_pin.model.grasp.grasp_blocks`).
    C : array_like, shape (N, 6, 6)
        EE compliances (:func:`ee_compliance`).
    load : array_like, shape (6,)
        ``w = sum G_i dh_i``, the unexpected wrench the EEs take up about the COM, world axes,
        N and N m (a payload of mass m: ``[0, 0, -m g, 0, 0, 0]`` with g = 9.81 m/s^2 down).
    offsets : array_like, shape (N, 6), optional
        EE offsets d_i (:func:`gravity_offset`); zero by default.

    Returns
    -------
    ndarray, shape (6,)
        ``[dp_o; dtheta_o]``, m and rad, world axes at the COM.
    """
    Gb, C = np.asarray(Gb, dtype=float), np.asarray(C, dtype=float)
    if Gb.ndim != 3 or Gb.shape[1:] != (6, 6) or C.shape != Gb.shape:
        raise InputError("C", C.shape, f"shape {Gb.shape} like the grasp blocks Gb")
    d = np.zeros((len(Gb), 6)) if offsets is None else check.array("offsets", offsets, (len(Gb), 6))
    stiff = np.linalg.inv(C)                                              # C_i^-1, (N, 6, 6)
    K_o = np.einsum("nij,njk,nlk->il", Gb, stiff, Gb)
    rhs = check.array("load", load, (6,)) + np.einsum("nij,njk,nk->i", Gb, stiff, d)
    return np.linalg.solve(K_o, rhs)
