"""The thesis' own task-space model of Theorem 5: a rigid object plus N impedance-controlled
end effectors (2.11) rigidly attached at the grasp points, with the gravity of the object
compensated by the load distribution (h_o^d = h_g), so that (3.35) holds exactly:

    M(R) xdd_o + C(R, w) xd_o + D(R) xd_o + h_o^K(x_o) = h_tilde_o.

It is independent of the real-arm simulator (ideal feedback linearization, Assumption 1) and is
integrated here with :func:`coop_pin.sim.integrators.rk4_step` on SE(3) x R^6 as a
Runge-Kutta-Munthe-Kaas step (order 4 in the orientation too; rotation re-orthonormalized every
step). World axes; the object twist is ``[v; w]`` of the COM; poses are
``pin.SE3`` placements ``wMo``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pinocchio as pin

from coop_pin.analysis.apparent import ApparentDynamics, apparent_dynamics
from coop_pin.model import checks as check
from coop_pin.model.errors import InputError
from coop_pin.model.grasp import grasp_blocks, grasp_congruence
from coop_pin.model.impedance_params import ImpedanceParams, per_ee_arrays
from coop_pin.model.spatial import dexp3_inverse, skew
from coop_pin.sim.integrators import rk4_step, time_grid


@dataclass(frozen=True)
class TaskSpaceModel:
    """Object + N impedance end effectors (Theorem 5) about the equilibrium ``wMo_eq``.

    Attributes
    ----------
    o_r : ndarray, shape (N, 3)
        Grasp vectors in object axes, m.
    params : tuple of ImpedanceParams, length N
        Impedance parameters (2.13)-(2.15) of each EE (a list is converted).
    m_o : float
        Object mass, kg.
    o_J_o : ndarray, shape (3, 3)
        Object inertia about the COM in object axes, kg m^2.
    wMo_eq : pinocchio.SE3
        Equilibrium pose: every spring is at rest there (3.45).
    m, d, k, delta, kappa : ndarray, shape (N,)
        The parameters stacked per EE (:func:`~coop_pin.model.impedance_params.per_ee_arrays`, not
        constructor arguments): kg, N s/m, N/m, N m s/rad, N m/rad.
    J : ndarray, shape (N, 3, 3)
        The rotational virtual inertias stacked per EE, world axes, kg m^2.
    """

    o_r: np.ndarray
    params: tuple
    m_o: float
    o_J_o: np.ndarray
    wMo_eq: pin.SE3 = field(default_factory=pin.SE3.Identity)
    m: np.ndarray = field(init=False, repr=False)
    J: np.ndarray = field(init=False, repr=False)
    d: np.ndarray = field(init=False, repr=False)
    delta: np.ndarray = field(init=False, repr=False)
    k: np.ndarray = field(init=False, repr=False)
    kappa: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        params = tuple(self.params)
        if len(params) != len(self.o_r) or not all(isinstance(p, ImpedanceParams) for p in params):
            raise InputError("params", self.params, f"{len(self.o_r)} ImpedanceParams, one per grasp vector o_r")
        object.__setattr__(self, "params", params)
        for name, value in per_ee_arrays(params).items():
            object.__setattr__(self, name, value)
        apparent_dynamics(self.o_r, self.m, self.J, self.d, self.delta, self.k, self.kappa,
                          self.m_o, self.o_J_o)  # validates the shapes and signs of o_r, m_o, o_J_o once
        for name in ("o_r", "o_J_o"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float))
        object.__setattr__(self, "m_o", float(self.m_o))

    def linearization(self) -> ApparentDynamics:
        """M, D, K of (3.83) at the equilibrium (3.36), (3.37), (3.39)."""
        return self.dynamics(self.wMo_eq)

    def dynamics(self, wMo: pin.SE3) -> ApparentDynamics:
        """M(R), D(R) and K with the grasp vectors turned to the orientation R of wMo.

        K (3.39) is the tangent stiffness only where the springs are unloaded (at wMo_eq).
        """
        R = wMo.rotation
        return apparent_dynamics(self.o_r @ R.T, self.m, self.J, self.d, self.delta, self.k,
                                 self.kappa, self.m_o, R @ self.o_J_o @ R.T)

    @cached_property
    def ee_inertias(self) -> np.ndarray:
        """Virtual EE inertias ``diag(m_i I_3, J_i)``, shape (N, 6, 6) (the J_i are isotropic)."""
        X = np.zeros((len(self.m), 6, 6))
        X[:, :3, :3] = self.m[:, None, None] * np.eye(3)
        X[:, 3:, 3:] = self.J
        return X

    def acceleration(self, wMo: pin.SE3, xd: np.ndarray, h_tilde: np.ndarray) -> np.ndarray:
        """Object acceleration ``[p_dd; w_dot]`` (world axes) from (3.35), shape (6,).

        Evaluates ``M^-1 (h_tilde - C xd - D xd - h_o^K)``: M by
        :func:`~coop_pin.model.grasp.grasp_congruence`, the forces term by term per end effector
        (the same sums as :func:`apparent_dynamics`, :func:`coriolis_matrix` and
        :func:`stiffness_wrench`, without their input checks; the tests compare them).
        """
        R, v, w = wMo.rotation, xd[:3], xd[3:]
        r = self.o_r @ R.T
        S, Sw = skew(r), skew(w)
        J_o = R @ self.o_J_o @ R.T
        M = grasp_congruence(grasp_blocks(r, checked=False), self.ee_inertias)   # sum G_i diag(m_i I, J_i) G_i^T
        M[:3, :3] += self.m_o * np.eye(3)
        M[3:, 3:] += J_o
        v_i = v + r @ Sw.T                                   # EE velocities (2.31)
        a_c = r @ (Sw @ Sw).T                                # centripetal w x (w x r_i)
        dq = pin.Quaternion(R @ self.wMo_eq.rotation.T)
        f_i = self.d[:, None] * v_i + self.m[:, None] * a_c + self.k[:, None] * (
            wMo.translation - self.wMo_eq.translation + (r - self.o_r @ self.wMo_eq.rotation.T))
        torque = np.einsum("iab,ib->a", S, f_i) + Sw @ J_o @ w + self.delta.sum() * w \
            + 2.0 * self.kappa.sum() * dq.w * np.array([dq.x, dq.y, dq.z])  # (2.16), sign-free
        return np.linalg.solve(M, h_tilde - np.concatenate([f_i.sum(0), torque]))

    def power(self, xd: np.ndarray, wMo: pin.SE3, h_tilde: np.ndarray) -> np.ndarray:
        """Supplied ``xd . h_tilde`` and dissipated ``xd^T D xd = sum d_i |v_i|^2 + delta_i |w|^2``
        power (3.68), W, shape (2,)."""
        v_i = xd[:3] + np.cross(xd[3:], self.o_r @ wMo.rotation.T)
        return np.array([xd @ h_tilde, self.d @ np.sum(v_i**2, axis=1) + self.delta.sum() * xd[3:] @ xd[3:]])

    def storage(self, wMo: pin.SE3, xd: np.ndarray) -> float:
        """Storage function V of (3.64), J: ``T_o + sum_i (T_i + U_i)`` with (3.41), (3.62), (3.63).

        The EE twists are ``G_i^T xd`` (2.31), (2.35). The object's gravity potential U_o is
        cancelled by the potential of the constant gravity-compensating wrench h_o^d = h_g,
        so it does not appear (docs/errata.md).
        """
        R, v, w = wMo.rotation, xd[:3], xd[3:]
        r = self.o_r @ R.T
        v_i = v + np.cross(w, r)
        T = 0.5 * (self.m_o * v @ v + w @ R @ self.o_J_o @ R.T @ w
                   + self.m @ np.sum(v_i**2, axis=1) + np.einsum("a,iab,b->", w, self.J, w))
        dp = wMo.translation - self.wMo_eq.translation + r - self.o_r @ self.wMo_eq.rotation.T
        dq = pin.Quaternion(R @ self.wMo_eq.rotation.T)
        eps2 = dq.x**2 + dq.y**2 + dq.z**2
        return float(T + 0.5 * self.k @ np.sum(dp**2, axis=1) + 2.0 * self.kappa.sum() * eps2)

    def pose_error(self, wMo: pin.SE3) -> np.ndarray:
        """``[p - p_eq; log3(R R_eq^T)]``, world axes, m and rad, shape (6,)."""
        return np.concatenate([wMo.translation - self.wMo_eq.translation,
                               pin.log3(wMo.rotation @ self.wMo_eq.rotation.T)])


@dataclass
class TaskSpaceTrajectory:
    """Samples of a task-space simulation, T = number of samples.

    Attributes
    ----------
    t : ndarray, shape (T,)
    pose : list of pinocchio.SE3, length T
    twist : ndarray, shape (T, 6)
        Object twist ``[v; w]``, world axes.
    wrench : ndarray, shape (T, 6)
        The disturbance ``h_tilde_o`` held over [t_k, t_k+1) (the last row repeats).
    error : ndarray, shape (T, 6)
        :meth:`TaskSpaceModel.pose_error`.
    storage : ndarray, shape (T,)
        :meth:`TaskSpaceModel.storage`, J.
    supplied, dissipated : ndarray, shape (T,)
        ``int_0^t xd . h_tilde`` and ``int_0^t xd^T D xd``, J, integrated with the RK4 stages.
    """

    t: np.ndarray
    pose: list
    twist: np.ndarray
    wrench: np.ndarray
    error: np.ndarray
    storage: np.ndarray
    supplied: np.ndarray
    dissipated: np.ndarray


def _retract(x: tuple, dx: np.ndarray) -> tuple:
    """``(pose, xd, energy)`` moved by ``dx = [dp; dtheta; dxd; denergy]`` (14,): the pose by the
    world-axes exponential ``R <- exp(S(dtheta)) R``, ``p <- p + dp``; the rest additively."""
    pose, xd, energy = x
    return (pin.SE3(pin.exp3(dx[3:6]) @ pose.rotation, pose.translation + dx[:3]), xd + dx[6:12],
            energy + dx[12:])


def _dexpinv(dx: np.ndarray, k: np.ndarray) -> np.ndarray:
    """The stage rate ``k = [v; w; a; power]`` (14,) as the rate of the increment ``dx`` of
    :func:`_retract`: ``w`` through ``dexp^-1`` at ``dx[3:6]``; the additive parts as they are."""
    out = k.copy()
    out[3:6] = dexp3_inverse(dx[3:6], k[3:6])
    return out


def task_space_step(model: TaskSpaceModel, pose: pin.SE3, xd: np.ndarray, h: np.ndarray, dt: float):
    """One RK4 step of (3.35) with the disturbance h held constant, on SE(3) x R^6.

    The stages and the update move the pose from its start by the world-axes exponential, and
    each stage's angular velocity is mapped to the rate of those exponential coordinates by
    ``dexp^-1`` (:func:`~coop_pin.model.spatial.dexp3_inverse`): the Runge-Kutta-Munthe-Kaas
    method, order 4 in the orientation also when the rotation axis turns. The supplied and
    dissipated energies of the step are integrated with the same stages.

    Returns
    -------
    (pinocchio.SE3, ndarray (6,), ndarray (2,))
        Pose, twist and ``[supplied, dissipated]`` energy over the step, J.
    """
    def f(_t, x):
        p, v, _energy = x
        return np.concatenate([v, model.acceleration(p, v, h), model.power(v, p, h)])

    return rk4_step(f, 0.0, (pose, xd, np.zeros(2)), dt, retract=_retract, dexpinv=_dexpinv)


def simulate_task_space(model: TaskSpaceModel, wMo0: pin.SE3, xd0, wrench, dt: float,
                        duration: float) -> TaskSpaceTrajectory:
    """Integrate (3.35) with RK4 from ``(wMo0, xd0)`` under a sampled disturbance.

    Parameters
    ----------
    model : TaskSpaceModel
    wMo0 : pinocchio.SE3
    xd0 : ndarray, shape (6,)
    wrench : callable ``t -> (6,)`` or None
        Disturbance ``h_tilde_o`` about the COM (world axes), sampled at t_k and held.
    dt, duration : float
        Step and length, s.
    """
    t = time_grid(duration, dt)
    n = len(t)
    W = np.zeros((n, 6)) if wrench is None else np.array([wrench(tk) for tk in t], dtype=float)
    check.array("wrench samples", W, (n, 6))
    pose, xd = wMo0, check.array("xd0", xd0, (6,)).copy()
    poses, twists, energy = [pose], [xd], np.zeros((n, 2))
    for k in range(n - 1):
        pose, xd, e = task_space_step(model, pose, xd, W[k], dt)
        pose = pin.SE3(pin.Quaternion(pose.rotation).normalized().toRotationMatrix(), pose.translation)
        poses.append(pose)
        twists.append(xd)
        energy[k + 1] = energy[k] + e
    return TaskSpaceTrajectory(t, poses, np.array(twists), W, np.array([model.pose_error(p) for p in poses]),
                               np.array([model.storage(p, v) for p, v in zip(poses, twists)]),
                               energy[:, 0], energy[:, 1])


def experiment_3_4_1() -> TaskSpaceModel:
    """The setup of Section 3.4.1: two EEs at ``^o r = (0, -+0.40, 0)`` m on a 1.75 kg beam,
    with the experiment's impedance parameters (the defaults of
    :class:`~coop_pin.model.impedance_params.ImpedanceParams`), at rest in the world origin.

    The object inertia is diag(0.055, 0, 0.055) kg m^2: the thesis quotes J_o,x = 0.055 and
    (3.57)/(3.59) imply the same about z and 0 about the beam axis (a uniform 1 m, 1.75 kg
    beam would have m L^2 / 12 = 0.146 kg m^2).
    """
    return TaskSpaceModel(o_r=np.array([[0.0, -0.40, 0.0], [0.0, 0.40, 0.0]]), params=(ImpedanceParams(),) * 2,
                          m_o=1.75, o_J_o=np.diag([0.055, 0.0, 0.055]))
