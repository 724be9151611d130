"""The compliance hold with a per-arm robust term inside the closed chain, and Theorem 7's bound.

:class:`~coop_pin.experiments.theorem7_hold.ComplianceHold` has no joint reference. Here each
arm's reference is its rest configuration ``q_ref,i = q0_i`` (the configuration the hold's
desired poses come from, so the references of all arms agree with the closure), ``v_ref = 0``,

    e_i = (q0_i - q_i, -v_i),   z_i = D^T Q e_i  (3.73),   tau_i = hold_i(q_i, v_i) + tau_r,i,

with ``tau_r,i = Lambda_hat_i(q_i) w_i`` and ``w_i`` the robust term of
:func:`coop_pin.robust.controllers.sliding_term` ("torque": ``tau_r = rho' z / ||z||``, "weighted":
``rho_W z / ||z||_(Lambda_hat^-1)``; inside the boundary layer ``z / epsilon``). Each arm's term
sees only its own ``q_i, v_i`` and model.

For the object the robust torque is one more joint-torque error: mapped by (3.81), the per-arm
disturbance of the hold becomes

    h_tilde_i = J_bar_i^T (Gamma_hat_i - Gamma_i + N_hat_i^T tau_null,i + tau_r,i),

the first two terms being the hold's own (:mod:`.theorem7_hold`). Theorem 7 bounds the object
pose error through ``||h_tilde_i||`` only, so a priori its bound grows with the gain
(``||tau_r,i|| <= rho'_i``) although the term opposes the sag; :func:`measured_disturbance`
gives the ``h_tilde_i`` that actually acted along a run (true models), for the a-posteriori
bound. The Lyapunov proof of the torque-level design (docs/lemma3.md section 2) does not carry
over: it assumes the inner loop ``Lambda_hat v0 + Gamma_hat``, and here the hold's torques and the
constraint wrench ``J_i^T h_i`` enter its ``d``.

Theorem 7 with the term credited (docs/lemma3.md section 7): inside its layer the term is the
joint PD ``tau_r,i = gamma_i (Q_21 (q0_i - q_i) - Q_22 v_i)``, ``gamma_i = rho_i / epsilon_i``,
which (3.81) maps at the rest pose to the EE stiffness and damping
``K_x,i = gamma_i J_bar_i^T Q_21 J_bar_i``, ``D_x,i = gamma_i J_bar_i^T Q_22 J_bar_i``
(:func:`credited_terms`). Adding ``sum G_i (K_x,i G_i^T e + D_x,i G_i^T e_dot)`` to both sides of
(3.83) gives the same linearization with ``K + sum G_i K_x,i G_i^T``, ``D + sum G_i D_x,i G_i^T``
(:func:`credited_linearization`) and the disturbance ``h_tilde'_i = h_tilde_i + K_x,i G_i^T e +
D_x,i G_i^T e_dot`` (:func:`credited_disturbance`), in which the in-layer term cancels to first order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from coop_pin.analysis import ApparentDynamics, net_disturbance_bound
from coop_pin.control.task_run import object_pose_errors
from coop_pin.experiments.theorem7_bound import PeakGains
from coop_pin.experiments.theorem7_hold import ComplianceHold
from coop_pin.model.errors import InputError
from coop_pin.model.grasp import grasp_blocks, grasp_congruence
from coop_pin.robust.controllers import RobustTracker
from coop_pin.sim.simulator import simulate


@dataclass
class RobustHold:
    """``tau_i = hold_i + Lambda_hat_i w_i`` (module docstring), callable as ``tau_fn(t, q, v)``.

    Parameters
    ----------
    hold : ComplianceHold
        The force-sensorless hold on the estimated models.
    trackers : list of RobustTracker
        One per arm: its estimate, ``K_P, K_D, P`` (hence Q), gain, layer width and design; only
        :meth:`RobustTracker.robust_term` is used (the hold replaces the tracker's inner loop).
    q_ref : list of ndarray, shape (nv_i,)
        Joint references, rad (``hold.q_rest`` for the rest configuration).
    """

    hold: ComplianceHold
    trackers: list[RobustTracker]
    q_ref: list

    def __post_init__(self):
        if not (len(self.trackers) == len(self.q_ref) == len(self.hold.arms)):
            raise InputError("trackers", len(self.trackers), f"one tracker and reference per arm "
                             f"({len(self.hold.arms)}), got {len(self.q_ref)} references")

    @classmethod
    def at_rest(cls, hold: ComplianceHold, trackers) -> RobustHold:
        """References = the hold's rest configuration."""
        return cls(hold, list(trackers), [q.copy() for q in hold.q_rest])

    def error(self, i: int, q, v) -> np.ndarray:
        """``e_i = (q_ref,i - q, -v)``, shape (2 nv_i,), rad and rad/s."""
        return np.concatenate([self.q_ref[i] - q, -np.asarray(v, dtype=float)])

    def robust_torque(self, i: int, q, v) -> np.ndarray:
        """``tau_r,i = Lambda_hat_i(q) w_i`` (nv_i,), N m."""
        trk = self.trackers[i]
        return trk.estimate.inertia(np.asarray(q, dtype=float)[None])[0] @ trk.robust_term(self.error(i, q, v), q)

    def in_layer(self, i: int, q, v) -> bool:
        """Whether arm i's ``z_i`` is inside its boundary layer."""
        return self.trackers[i].in_layer(q, self.error(i, q, v))

    def __call__(self, t, q, v):
        return [tau + self.robust_torque(i, qi, vi) for i, (tau, qi, vi) in enumerate(zip(self.hold(t, q, v), q, v))]


@dataclass
class HoldRun:
    """A simulated hold; T samples, N arms.

    Attributes
    ----------
    t : (T,) s
    dp, dtheta : (T,) object position error (m) and rotation error ``||log3(R R_0^T)||`` (rad)
    tau, tau_r : (T, N, n) commanded and robust joint torques, N m (held over each step)
    in_layer : (T, N) bool, z_i inside arm i's boundary layer (all True without a robust term)
    h_force, h_torque : (T, N) ``||f_tilde_i||`` N and ``||t_tilde_i||`` N m of the measured
        ``h_tilde_i`` (:func:`measured_disturbance`)
    h : (T, N, 6) the measured ``h_tilde_i`` themselves, world axes at the EE origin
    e, e_dot : (T, 6) object pose error ``[p - p_0; log3(R R_0^T)]`` (m, rad) and twist at the COM
        (m/s, rad/s), world axes: the state of (3.83)
    """

    t: np.ndarray
    dp: np.ndarray
    dtheta: np.ndarray
    tau: np.ndarray
    tau_r: np.ndarray
    in_layer: np.ndarray
    h_force: np.ndarray
    h_torque: np.ndarray
    h: np.ndarray
    e: np.ndarray
    e_dot: np.ndarray

    def chattering(self) -> float:
        """Mean over steps of ``||tau_k+1 - tau_k||`` (all arms stacked), N m."""
        d = np.diff(self.tau.reshape(len(self.t), -1), axis=0)
        return float(np.linalg.norm(d, axis=1).mean())

    def peak_over_limit(self, limits) -> float:
        """``max |tau_ij| / limit_ij`` over time, arms and joints; ``limits`` (N, n) N m."""
        return float(np.max(np.abs(self.tau) / np.asarray(limits)[None]))


def measured_disturbance(true_arm, est_arm, hold: ComplianceHold, i: int, q, v, tau_r) -> np.ndarray:
    """``h_tilde_i = J_bar_i^T (Gamma_hat_i - Gamma_i + N_hat_i^T tau_null,i + tau_r,i)`` (6,), (3.81).

    ``J_bar_i`` of the true arm at ``q`` (rad), ``v`` rad/s, ``tau_r`` N m; world axes at the EE
    origin, ``[f; t]`` in N and N m: the wrench by which the torque errors move the EE's
    task-space dynamics away from the spring-damper of the hold.
    """
    tau_null = -hold.null_k * (q - hold.q_rest[i]) - hold.null_d * v
    err = (est_arm.nonlinear_effects(q, v) - true_arm.nonlinear_effects(q, v)
           + est_arm.nullspace_projector(q).T @ tau_null + tau_r)
    return true_arm.dynamically_consistent_inverse(q).T @ err


def run_hold(true_system, controller, duration: float, dt: float, est_arms=None) -> HoldRun:
    """Simulate ``true_system`` (the plant, true arms) from rest at its ``q0`` under ``controller``.

    ``controller`` is a :class:`ComplianceHold` or a :class:`RobustHold`; ``est_arms`` (the
    controller's models) defaults to the hold's. ``duration``, ``dt`` in s (RK4, torques held
    over each step, :func:`coop_pin.sim.simulator.simulate`).
    """
    robust = controller if isinstance(controller, RobustHold) else None
    hold = robust.hold if robust else controller
    est_arms = hold.arms if est_arms is None else est_arms
    traj = simulate(true_system, true_system.q0, [np.zeros(a.nv) for a in true_system.arms], controller,
                    duration=duration, dt=dt)
    dp, dth = object_pose_errors(traj.object_pose, pin.SE3ToXYZQUAT(true_system.object_pose0))
    rows = [_sample(true_system.arms, est_arms, hold, robust, traj, k) for k in range(len(traj.t))]
    tau, tau_r, layer, h = (np.array([row[j] for row in rows]) for j in range(4))
    wMo0 = true_system.object_pose0
    e = np.array([np.concatenate([p[:3] - wMo0.translation,
                                  pin.log3(pin.Quaternion(p[3:]).toRotationMatrix() @ wMo0.rotation.T)])
                  for p in traj.object_pose])
    return HoldRun(traj.t, dp, dth, tau, tau_r, layer, np.linalg.norm(h[:, :, :3], axis=2),
                   np.linalg.norm(h[:, :, 3:], axis=2), h, e, np.array(traj.object_twist))


def _sample(true_arms, est_arms, hold, robust, traj, k):
    """Torques, robust torques, layer flags and measured h_tilde (N, 6) at recorded sample k."""
    n = len(true_arms)
    q = [traj.q[k, i, :a.nv] for i, a in enumerate(true_arms)]
    v = [traj.v[k, i, :a.nv] for i, a in enumerate(true_arms)]
    tau_r = [robust.robust_torque(i, q[i], v[i]) if robust else np.zeros(a.nv) for i, a in enumerate(true_arms)]
    tau = [th + tr for th, tr in zip(hold(traj.t[k], q, v), tau_r)]
    layer = [robust.in_layer(i, q[i], v[i]) if robust else True for i in range(n)]
    h = [measured_disturbance(true_arms[i], est_arms[i], hold, i, q[i], v[i], tau_r[i]) for i in range(n)]
    return tau, tau_r, layer, h


def theorem7_pose_bound(gains: PeakGains, r, force_bounds, torque_bounds) -> tuple[float, float]:
    """Theorem 7's (position m, rotation rad) bound for per-arm ``||f_tilde_i|| <= F_i`` (N),
    ``||t_tilde_i|| <= T_i`` (N m) at the grasps ``r`` (N, 3), m, through ``gains`` of (3.83)."""
    F, T = net_disturbance_bound(r, force_bounds, torque_bounds)
    return gains.bound(F, T)


def credited_terms(true_system, robust: RobustHold) -> tuple[np.ndarray, np.ndarray]:
    """The in-layer robust term as EE stiffness and damping at the rest pose, (N, 6, 6) each.

    ``K_x,i = gamma_i J_bar_i^T Q_21 J_bar_i``, ``D_x,i = gamma_i J_bar_i^T Q_22 J_bar_i`` with
    ``gamma_i = rho_i / epsilon_i`` (N m per unit of u), ``Q_21``, ``Q_22`` the lower blocks of the
    tracker's Q and ``J_bar_i`` the true arm's dynamically consistent inverse at ``q0_i``
    (3.81); N/m, N/rad mixed as the 6 x 6 blocks of (3.83)'s K and D.
    """
    K, D = [], []
    for trk, arm, q in zip(robust.trackers, true_system.arms, true_system.q0):
        n = arm.nv
        gamma = trk.gain(np.zeros(2 * n)) / trk.epsilon
        Jb = arm.dynamically_consistent_inverse(q)                                      # (n, 6)
        K.append(gamma * Jb.T @ trk.Q[n:, :n] @ Jb)
        D.append(gamma * Jb.T @ trk.Q[n:, n:] @ Jb)
    return np.array(K), np.array(D)


def credited_linearization(lin: ApparentDynamics, r, K_x, D_x) -> ApparentDynamics:
    """(3.83) with the credited stiffness and damping: ``K + sum G_i K_x,i G_i^T``,
    ``D + sum G_i D_x,i G_i^T`` at the grasps ``r`` (N, 3), m; M unchanged."""
    Gb = grasp_blocks(np.asarray(r, dtype=float))
    return ApparentDynamics(lin.M, lin.D + grasp_congruence(Gb, D_x), lin.K + grasp_congruence(Gb, K_x))


def split_corners(dt: float) -> np.ndarray:
    """Corners (rad/s) of the low passes for the split bound of :func:`coop_pin.analysis.split_bound`
    on a hold sampled every ``dt`` s: from half the period's Nyquist frequency ``pi / dt``, where a
    sliding term chatters, down by half octaves to a 32nd of it, (9,). The bound holds for every
    corner; the set only decides how tight it is (docs/lemma3.md section 7)."""
    return np.pi / dt * 2.0 ** -np.arange(1.0, 5.5, 0.5)


def rotation_floor(dyn: ApparentDynamics, r, force_bounds) -> float:
    """The least value (rad) of any bound on ``||dtheta||`` of (3.83) from rest that knows the per-arm
    disturbance only through ``||f_i|| <= F_i`` (``force_bounds`` (N,), N; grasps ``r`` (N, 3), m).

    One arm's constant force ``f_i = F_i u`` (u the top right singular vector of the force-to-rotation
    block ``C_i`` of ``K^-1 G_i``), the other arms' zero, satisfies every such bound; the exponentially
    stable linearization settles at ``K^-1 G_i [f_i; 0]``, so the bound is at least
    ``max_i F_i sigma_max(C_i)`` (docs/lemma3.md section 7, a priori).
    """
    Kinv_G = np.linalg.solve(dyn.K, grasp_blocks(np.asarray(r, dtype=float)))       # K^-1 G_i, (N, 6, 6)
    return float(max(F * np.linalg.norm(C[3:, :3], 2) for F, C in zip(force_bounds, Kinv_G)))


def credited_disturbance(run: HoldRun, r, K_x, D_x) -> np.ndarray:
    """``h_tilde'_i = h_tilde_i + K_x,i G_i^T e + D_x,i G_i^T e_dot`` along ``run``, (T, N, 6)."""
    GT = grasp_blocks(np.asarray(r, dtype=float)).transpose(0, 2, 1)                     # G_i^T, (N, 6, 6)
    dx, dxd = np.einsum("nij,tj->tni", GT, run.e), np.einsum("nij,tj->tni", GT, run.e_dot)   # EE errors, (T, N, 6)
    return run.h + np.einsum("nij,tnj->tni", K_x, dx) + np.einsum("nij,tnj->tni", D_x, dxd)
