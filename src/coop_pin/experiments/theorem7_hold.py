"""Theorem 7 against a cooperative simulation in which every arm uses its estimated model.

Each arm holds its grasp with a compliance law that needs no force sensor,

    tau_i = Gamma_hat_i(q, v) + J_i^T (W_i + F_i) + N_hat_i^T (-k_n (q - q_rest) - d_n v),

``F_i = [-k (p - p_d) - d p_dot; -kappa log3(R R_d^T) - delta w]`` (world axes, the spring-
damper of (2.11) with the experiment's gains), ``W = G^+ [-m_o g; 0]`` the static object-weight
share (``h_o^d = h_g`` of Lemma 2) and a null-space spring through the estimated model's
projector. Without inertia shaping the end-effector inertias in (3.36) are the arms' own
``M^Lambda_i`` (2.10), not virtual masses ``m_i, J_i``. With the true arm the task-space
disturbance of (2.11) is ``h_tilde_i = J_bar_i^T (Gamma_hat_i - Gamma_i)`` (plus the leak
``J_bar_i^T N_hat_i^T tau_null``), the (3.81) map of the torque error; Lambda_hat does not
enter this law, so alpha (3.75) plays no role here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from coop_pin.analysis import ApparentDynamics
from coop_pin.dynamics.system import CooperativeSystem
from coop_pin.experiments.theorem7_bound import hold_dynamics
from coop_pin.model.grasp import grasp_matrix, grasp_pinv
from coop_pin.model.impedance_params import ImpedanceParams


def with_arms(system: CooperativeSystem, arms) -> CooperativeSystem:
    """The same object, grasps and state as ``system`` with other arms (e.g. the true robots)."""
    other = CooperativeSystem(list(arms), system.object, system.grasps, name=system.name + "~",
                              gravity=system.gravity)
    other.q0, other.object_pose0 = system.q0, system.object_pose0
    return other


def weight_share(system: CooperativeSystem, q) -> np.ndarray:
    """``W = G^+ [-m_o g; 0]``, shape (N, 6): wrenches the EEs apply to hold the object still."""
    G = system.grasp_matrix(q)
    need = np.concatenate([-system.object.mass * system.gravity, np.zeros(3)])
    return (grasp_pinv(G) @ need).reshape(system.N, 6)


@dataclass
class ComplianceHold:
    """The holding law above for the controller's models ``arms`` (one per EE), callable as
    ``tau_fn(t, q, v)`` for :func:`coop_pin.sim.simulator.simulate`."""

    arms: list
    impedance: ImpedanceParams
    wMee_des: list
    q_rest: list
    W: np.ndarray
    null_k: float = 5.0
    null_d: float = 2.0

    @classmethod
    def at_rest(cls, system: CooperativeSystem, arms, impedance: ImpedanceParams, **kw) -> ComplianceHold:
        """Desired poses = the EE poses at ``system.q0`` (zero spring preload, as in 3.4)."""
        q0 = system.q0
        return cls(list(arms), impedance, [a.ee_pose(q) for a, q in zip(arms, q0)], [q.copy() for q in q0],
                   weight_share(system, q0), **kw)

    def spring_wrench(self, i: int, q, v) -> np.ndarray:
        """``F_i`` (6,), world axes at the EE origin."""
        arm, imp = self.arms[i], self.impedance
        wMee, twist = arm.ee_pose(q), arm.jacobian(q) @ v
        dp = wMee.translation - self.wMee_des[i].translation
        dth = pin.log3(wMee.rotation @ self.wMee_des[i].rotation.T)
        return np.concatenate([-imp.k * dp - imp.d * twist[:3], -imp.kappa * dth - imp.delta * twist[3:]])

    def __call__(self, t, q, v):
        taus = []
        for i, (arm, qi, vi) in enumerate(zip(self.arms, q, v)):
            tau_null = -self.null_k * (qi - self.q_rest[i]) - self.null_d * vi
            taus.append(arm.nonlinear_effects(qi, vi) + arm.jacobian(qi).T @ (self.W[i] + self.spring_wrench(i, qi, vi))
                        + arm.nullspace_projector(qi).T @ tau_null)
        return taus


def static_disturbance(true_arms, estimated_arms, q) -> np.ndarray:
    """``h_tilde_i = J_bar_i^T (Gamma_hat_i - Gamma_i)`` at rest (v = 0), shape (N, 6), (3.81)."""
    out = []
    for true, est, qi in zip(true_arms, estimated_arms, q):
        dGamma = est.nonlinear_effects(qi, np.zeros(true.nv)) - true.nonlinear_effects(qi, np.zeros(true.nv))
        out.append(true.dynamically_consistent_inverse(qi).T @ dGamma)
    return np.array(out)


def hold_linearization(system: CooperativeSystem, impedance: ImpedanceParams) -> ApparentDynamics:
    """(3.83) at ``system.q0`` with the arms' task inertias ``M^Lambda_i`` as EE inertias."""
    q0, wMo = system.q0, system.object_pose0
    J_o = wMo.rotation @ system.object.inertia @ wMo.rotation.T
    return hold_dynamics(system.grasp_vectors(wMo), system.object.mass, J_o,
                         [a.task_inertia(q) for a, q in zip(system.arms, q0)], impedance)


def static_pose_error(lin: ApparentDynamics, r, h_tilde) -> np.ndarray:
    """``dx = K^-1 G h_tilde`` (6,), the equilibrium of (3.83) under a constant disturbance."""
    return np.linalg.solve(lin.K, grasp_matrix(r) @ np.asarray(h_tilde).reshape(-1))


def disturbance_bounds(true_arm, q, phi: float) -> tuple[float, float]:
    """``||f_tilde|| <= ||J_bar^T_f|| phi`` and ``||t_tilde|| <= ||J_bar^T_t|| phi`` at ``q`` for a
    torque error ``||Gamma_hat - Gamma|| <= phi`` (N m), (3.81); returns (N, N m)."""
    JbarT = true_arm.dynamically_consistent_inverse(q).T
    return float(np.linalg.norm(JbarT[:3], 2) * phi), float(np.linalg.norm(JbarT[3:], 2) * phi)
