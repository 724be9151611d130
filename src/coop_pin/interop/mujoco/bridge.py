"""coop_pin state in, coop_pin wrenches out: MuJoCo at a closed-chain state, its weld wrenches, its rigid limit.

Conventions are coop_pin's (docs/conventions.md): ``h_i`` is the wrench acting on end effector i,
``[f; t]`` at the EE origin in world axes, N and N m.

- :func:`set_state` writes ``(q, v)`` and the object's pose and twist implied by the closure
  (arm 1 and its grasp, (2.29)-(2.31)) into ``MjData``.
- :func:`weld_wrenches` reads each weld's wrench on its EE from MuJoCo's generalized constraint
  force: only weld i acts on arm i's dofs, so ``qfrc_constraint[arm i] = J_i^T h_i`` with J_i the
  EE site's Jacobian (``mj_jacSite``, world axes at the site = EE origin), solved by least
  squares. This needs neither MuJoCo's ``efc_force`` row scaling nor its quaternion sign.
- :func:`rigid_limit` solves the closed chain with zero regularization from MuJoCo's own
  matrices: its ``M`` (``mj_fullM``), ``qfrc_bias``, applied forces and, per weld, the relative
  Jacobian of the two sites ``J_c = J_ee - J_grasp`` with ``Jdot_c v`` from ``mj_jacDot``;
  the KKT system ``M a = tau - c + J_c^T f``, ``J_c a = -Jdot_c v`` is the joint-space DAE
  (2.58) written for MuJoCo's coordinates, and ``f_i = h_i``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from coop_pin.interop.mujoco.export import MujocoExport
from coop_pin.model.spatial import quat_wxyz


def set_state(system, export: MujocoExport, data: mujoco.MjData, q, v, tau=None) -> None:
    """Put MuJoCo at coop_pin's state and run ``mj_forward``.

    Parameters
    ----------
    system : CooperativeSystem
    export : MujocoExport
    data : mujoco.MjData
    q, v : list of ndarray, shape (nv_i,)
        Joint positions (rad) and velocities (rad/s), on the closed chain.
    tau : list of ndarray, shape (nv_i,), optional
        Joint torques (N m) into ``qfrc_applied``; zero if None.

    The object gets ``wMo = wMee_1 oMee_1^-1`` and the twist of (2.31) from arm 1; MuJoCo's
    free joint takes the COM velocity in world axes and the angular velocity in object axes.
    """
    wMo = system.object_pose(q)
    twist = system.object_twist(q, v)
    for qi, vi, sq, sv in zip(q, v, export.qpos_arms, export.dof_arms):
        data.qpos[sq], data.qvel[sv] = qi, vi
    data.qpos[export.qpos_object] = np.r_[wMo.translation, quat_wxyz(wMo.rotation)]
    data.qvel[export.dof_object] = np.r_[twist[:3], wMo.rotation.T @ twist[3:]]
    apply_torques(export, data, tau)
    mujoco.mj_forward(export.model, data)


def apply_torques(export: MujocoExport, data: mujoco.MjData, tau) -> None:
    """Joint torques ``tau`` (list of (nv_i,), N m, or None for zero) into ``qfrc_applied``."""
    data.qfrc_applied[:] = 0.0
    if tau is not None:
        for ti, sv in zip(tau, export.dof_arms):
            data.qfrc_applied[sv] = ti


def arm_state(export: MujocoExport, data: mujoco.MjData) -> tuple[list, list]:
    """MuJoCo's arm joints as coop_pin's ``(q, v)`` lists (copies)."""
    return ([data.qpos[s].copy() for s in export.qpos_arms], [data.qvel[s].copy() for s in export.dof_arms])


def site_jacobian(export: MujocoExport, data: mujoco.MjData, site: int) -> np.ndarray:
    """``[J_p; J_r]`` of a site, shape (6, nv): world axes at the site origin (MuJoCo's ``mj_jacSite``)."""
    J = np.zeros((6, export.model.nv))
    mujoco.mj_jacSite(export.model, data, J[:3], J[3:], site)
    return J


def weld_wrenches(export: MujocoExport, data: mujoco.MjData) -> np.ndarray:
    """Wrench of each weld on its EE, shape (N, 6), ``[f; t]`` world axes at the EE origin, N and N m.

    From ``qfrc_constraint`` after ``mj_forward`` / ``mj_step`` (module docstring).
    """
    out = []
    for site, dofs in zip(export.ee_sites, export.dof_arms):
        J = site_jacobian(export, data, site)[:, dofs]
        out.append(np.linalg.lstsq(J.T, data.qfrc_constraint[dofs], rcond=None)[0])
    return np.array(out)


@dataclass(frozen=True)
class RigidLimit:
    """MuJoCo's closed chain with rigid welds, from its own matrices.

    Attributes
    ----------
    qacc : ndarray, shape (nv,)         MuJoCo's generalized accelerations (arms, then object)
    wrenches : ndarray, shape (N, 6)    ``h_i``, world axes at the EE origin, N and N m
    """

    qacc: np.ndarray
    wrenches: np.ndarray


def rigid_limit(export: MujocoExport, data: mujoco.MjData) -> RigidLimit:
    """Solve ``M a = qfrc_applied - qfrc_bias + J_c^T f``, ``J_c a = -Jdot_c v`` (2.58) at ``data``'s
    state (``mj_forward`` already run), with every weld rigid (module docstring)."""
    model = export.model
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    Jc, rhs = [], []
    for ee, grasp in zip(export.ee_sites, export.grasp_sites):
        Jc.append(site_jacobian(export, data, ee) - site_jacobian(export, data, grasp))
        rhs.append(-(_site_jacobian_dot(export, data, ee) - _site_jacobian_dot(export, data, grasp)) @ data.qvel)
    Jc = np.vstack(Jc)
    K = np.block([[M, -Jc.T], [Jc, np.zeros((len(Jc), len(Jc)))]])
    x = np.linalg.solve(K, np.concatenate([data.qfrc_applied - data.qfrc_bias, *rhs]))
    return RigidLimit(x[:model.nv], x[model.nv:].reshape(-1, 6))


def _site_jacobian_dot(export: MujocoExport, data: mujoco.MjData, site: int) -> np.ndarray:
    """Time derivative of :func:`site_jacobian` (``mj_jacDot``), shape (6, nv)."""
    Jd = np.zeros((6, export.model.nv))
    mujoco.mj_jacDot(export.model, data, Jd[:3], Jd[3:], data.site_xpos[site], export.model.site_bodyid[site])
    return Jd


def weld_drift(export: MujocoExport, data: mujoco.MjData) -> np.ndarray:
    """Per weld, how far the EE site has left its grasp site: ``||p_ee - p_grasp||`` (m) and the
    angle of ``R_grasp^T R_ee`` (rad); shape (N, 2)."""
    out = []
    for ee, grasp in zip(export.ee_sites, export.grasp_sites):
        R = data.site_xmat[grasp].reshape(3, 3).T @ data.site_xmat[ee].reshape(3, 3)
        out.append([np.linalg.norm(data.site_xpos[ee] - data.site_xpos[grasp]), np.linalg.norm(pin.log3(R))])
    return np.array(out)
