"""Result records of the constrained-dynamics solvers (one dataclass per result)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class ConstrainedDynamics:
    """Accelerations and interaction wrenches of the closed chain at one state.

    Attributes
    ----------
    ddq : list of ndarray, shape (nv_i,)
        Joint accelerations per arm, rad/s^2.
    object_acceleration : ndarray, shape (6,)
        ``[p_dd_o; w_dot_o]`` of the object COM, world axes, classical (2.32).
    wrenches : ndarray, shape (N, 6)
        ``h_i``: wrench acting ON end effector i (what a wrist F/T sensor reads), ``[f; t]``
        at the EE origin, world axes, N and N m. The object receives ``-h_i`` (2.42).
    object_wrench : ndarray, shape (6,)
        ``h_o = M_o x_dd_o - h_o^Sigma`` (2.27), the wrench the arms exert on the object at its
        COM, world axes. Physics requires ``h_o + G h = 0`` (2.43).
    ee_accelerations : ndarray, shape (N, 6)
        Classical EE accelerations ``J_i ddq_i + Jdot_i v_i``, world axes.
    method : str
        ``"gauss"``, ``"kkt"`` or ``"pinocchio"``.
    object_matrix : ndarray, shape (6, 6) or None
        Gauss only: ``M_o + sum_i G_i M_i G_i^T``, the object-level inertia that the
        structured solve of (2.47) inverts.
    """

    ddq: list
    object_acceleration: np.ndarray
    wrenches: np.ndarray
    object_wrench: np.ndarray
    ee_accelerations: np.ndarray
    method: str
    object_matrix: np.ndarray | None = None

    @property
    def condition(self) -> float:
        """2-norm condition number of :attr:`object_matrix` (SPD: lambda_max / lambda_min).

        ``nan`` for methods that do not form it.
        """
        if self.object_matrix is None:
            return float("nan")
        ev = np.linalg.eigvalsh(self.object_matrix)
        return float(ev[-1] / ev[0])


@dataclass
class ObjectLevelResult:
    """Solution of the object-level Gauss problem (2.46)-(2.47) with given M_i, h_i^Sigma.

    Attributes
    ----------
    object_acceleration : ndarray, shape (6,)   ``x_dd_o`` world axes
    ee_accelerations : ndarray, shape (N, 6)    ``x_dd_i`` world axes
    wrenches : ndarray, shape (N, 6)            ``h_i`` on EE i, world axes at the EE origin
    object_wrench : ndarray, shape (6,)         ``h_o = -G h`` (2.42)-(2.43)
    object_matrix : ndarray, shape (6, 6)       ``M_o + sum_i G_i M_i G_i^T``
    """

    object_acceleration: np.ndarray
    ee_accelerations: np.ndarray
    wrenches: np.ndarray
    object_wrench: np.ndarray
    object_matrix: np.ndarray


@dataclass
class GaussBatchResult:
    """Closed-chain dynamics at B states (:func:`coop_pin.dynamics.batched_gauss.gauss_batch`), world axes,
    the fields of :class:`ConstrainedDynamics` stacked.

    Attributes
    ----------
    ddq : ndarray, shape (B, sum nv)            joint accelerations, arms stacked, rad/s^2
    object_acceleration : ndarray, shape (B, 6) ``[p_dd_o; w_dot_o]`` at the COM, classical
    wrenches : ndarray, shape (B, N, 6)         ``h_i`` on end effector i, ``[f; t]`` at its origin
    object_wrench : ndarray, shape (B, 6)       ``h_o = M_o x_dd_o - h_o^Sigma`` (2.27)
    """

    ddq: np.ndarray
    object_acceleration: np.ndarray
    wrenches: np.ndarray
    object_wrench: np.ndarray


@dataclass
class DynamicsDerivatives:
    """Values of the Gauss closed-chain dynamics (2.46)-(2.47) at one state and their partial
    derivatives w.r.t. the stacked joint positions ``Q``, velocities ``V`` and torques ``T`` of all
    arms (nv = sum of the arms' nv), world axes, SI units (docs/derivatives.md).

    Attributes
    ----------
    ddq : ndarray, shape (nv,)                  joint accelerations, arms stacked, rad/s^2
    object_acceleration : ndarray, shape (6,)   ``x_dd_o = [p_dd_o; w_dot_o]`` at the COM, classical
    wrenches : ndarray, shape (N, 6)            ``h_i`` on end effector i, ``[f; t]`` at its origin
    ddq_dq, ddq_dv, ddq_dtau : ndarray, shape (nv, nv)
    dh_dq, dh_dv, dh_dtau : ndarray, shape (6N, nv)     rows: ``wrenches.ravel()``
    da_o_dq, da_o_dv, da_o_dtau : ndarray, shape (6, nv)
    """

    ddq: np.ndarray
    object_acceleration: np.ndarray
    wrenches: np.ndarray
    ddq_dq: np.ndarray
    ddq_dv: np.ndarray
    ddq_dtau: np.ndarray
    dh_dq: np.ndarray
    dh_dv: np.ndarray
    dh_dtau: np.ndarray
    da_o_dq: np.ndarray
    da_o_dv: np.ndarray
    da_o_dtau: np.ndarray
