"""Reference closed-chain dynamics from Pinocchio's own constraint solver.

One combined ``pin.Model``: every arm appended at its base placement with its joint and
frame names prefixed ``arm{i}/`` (``appendModel`` refuses duplicates), plus the object as a
free-flyer body carrying its spatial inertia. Each grasp is a 6D
``RigidConstraintModel(CONTACT_6D, model, ee_parent_joint, jMee, object_joint, oMee_i,
LOCAL)`` solved by ``constraintDynamics``.

Conversions (measured, DESIGN.md and tests): ``data.lambda_c`` stacks per constraint the
wrench on joint1's body (the end effector) at P1 in P1's axes, i.e. ``h_i`` in EE axes;
the free-flyer velocity and acceleration are body-frame (LOCAL) and spatial, so
``p_dot = R v_lin``, ``w = R w_lin``, ``p_dd = R (a_lin + w_b x v_b)``, ``w_dot = R a_ang``.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .records import ConstrainedDynamics
from .terms import object_bias_wrench

_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


@dataclass
class PinocchioChain:
    """Combined model of a :class:`~coop_pin.system.CooperativeSystem` for ``constraintDynamics``.

    Attributes
    ----------
    model, data : pinocchio.Model, pinocchio.Data
    cmodels, cdatas : constraint models/datas, one 6D constraint per grasp
    q_slices : list of slice     each arm's block of the combined q (= v, revolute arms)
    object_iq, object_iv : int   start of the free-flyer block in q and v
    ee_frames : list of int      EE frame ids in the combined model
    ee_joints : list of int      parent joint of each EE frame in the combined model
    ee_placements : list of pinocchio.SE3   EE frame in its parent joint
    """

    model: pin.Model
    data: pin.Data
    cmodels: object
    cdatas: object
    q_slices: list
    object_iq: int
    object_iv: int
    ee_frames: list
    ee_joints: list
    ee_placements: list
    settings: object


def _prefixed(model: pin.Model, prefix: str) -> pin.Model:
    """Copy of ``model`` with every joint and frame name (but the universe) prefixed."""
    m = pin.Model(model)
    for j in range(1, m.njoints):
        m.names[j] = prefix + m.names[j]
    for f in range(len(m.frames)):
        if m.frames[f].name != "universe":
            m.frames[f].name = prefix + m.frames[f].name
    return m


def build_chain(system, baumgarte=None) -> PinocchioChain:
    """Build the combined model and constraints of ``system`` (see module docstring).

    Parameters
    ----------
    baumgarte : (alpha, beta) or None
        Set as Pinocchio's corrector gains ``Kd = alpha``, ``Kp = beta``.
    """
    model = pin.Model()
    for i, arm in enumerate(system.arms):
        model = pin.appendModel(model, _prefixed(arm.model, f"arm{i}/"), 0, arm.base)
    obj = system.object
    jo = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "object")
    model.appendBodyToJoint(jo, pin.Inertia(obj.mass, np.zeros(3), np.asarray(obj.inertia, float)), pin.SE3.Identity())
    model.gravity = pin.Motion(np.asarray(system.gravity, float), np.zeros(3))
    q_slices, ee_frames, ee_joints, ee_placements = [], [], [], []
    cmodels = pin.StdVec_RigidConstraintModel()
    for i, (arm, g) in enumerate(zip(system.arms, system.grasps)):
        first = model.joints[model.getJointId(f"arm{i}/" + arm.model.names[1])]
        q_slices.append(slice(first.idx_q, first.idx_q + arm.nq))
        ee_frames.append(model.getFrameId(f"arm{i}/" + arm.ee_frame))
        frame = model.frames[ee_frames[-1]]
        ee_joints.append(frame.parentJoint)
        ee_placements.append(frame.placement)
        cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_6D, model, frame.parentJoint, frame.placement,
                                      jo, g, pin.ReferenceFrame.LOCAL)
        if baumgarte is not None:
            cm.setBaumgarteCorrectorParameters(pin.BaumgarteCorrectorParameters(baumgarte[1], baumgarte[0]))
        cmodels.append(cm)
    data = model.createData()
    cdatas = pin.StdVec_RigidConstraintData()
    for cm in cmodels:
        cdatas.append(cm.createData())
    pin.initConstraintDynamics(model, data, cmodels, cdatas)
    settings = pin.ProximalSettings(1e-14, 0.0, 1)
    return PinocchioChain(model, data, cmodels, cdatas, q_slices, model.joints[jo].idx_q, model.joints[jo].idx_v,
                          ee_frames, ee_joints, ee_placements, settings)


def chain_for(system, baumgarte=None) -> PinocchioChain:
    """The combined model of ``system``, built once per (system, baumgarte) and cached."""
    per_system = _CACHE.setdefault(system, {})
    key = None if baumgarte is None else tuple(float(x) for x in baumgarte)
    if key not in per_system:
        per_system[key] = build_chain(system, key)
    return per_system[key]


def pinocchio_dynamics(system, q, v, tau, baumgarte=None) -> ConstrainedDynamics:
    """Closed-chain dynamics by ``pin.constraintDynamics`` on the combined model.

    Parameters
    ----------
    system : CooperativeSystem
    q, v, tau : list of ndarray, shape (nv_i,)
        The object pose and twist are set from arm 1 (:meth:`CooperativeSystem.object_pose`).
    """
    ch = chain_for(system, baumgarte)
    model, data = ch.model, ch.data
    wMo = system.object_pose(q)
    twist_o = system.object_twist(q, v)
    R = wMo.rotation
    qc, vc, tc = np.zeros(model.nq), np.zeros(model.nv), np.zeros(model.nv)
    for s, qi, vi, ti in zip(ch.q_slices, q, v, tau):
        qc[s], vc[s], tc[s] = qi, vi, ti
    qc[ch.object_iq:ch.object_iq + 7] = pin.SE3ToXYZQUAT(wMo)
    v_b = R.T @ twist_o[:3], R.T @ twist_o[3:]
    vc[ch.object_iv:ch.object_iv + 3], vc[ch.object_iv + 3:ch.object_iv + 6] = v_b
    a = pin.constraintDynamics(model, data, qc, vc, tc, ch.cmodels, ch.cdatas, ch.settings)
    a_b = a[ch.object_iv:ch.object_iv + 6]
    a_o = np.concatenate([R @ (a_b[:3] + np.cross(v_b[1], v_b[0])), R @ a_b[3:]])
    lam = np.asarray(data.lambda_c).reshape(system.N, 6)
    pin.forwardKinematics(model, data, qc, vc, a)          # constraintDynamics leaves data.a unset
    h, ee_acc = np.empty_like(lam), np.empty_like(lam)
    for i, (fid, j, jMee) in enumerate(zip(ch.ee_frames, ch.ee_joints, ch.ee_placements)):
        wRee = data.oMi[j].rotation @ jMee.rotation
        h[i, :3], h[i, 3:] = wRee @ lam[i, :3], wRee @ lam[i, 3:]
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.ReferenceFrame.LOCAL)
        ee_acc[i, :3], ee_acc[i, 3:] = wRee @ acc.linear, wRee @ acc.angular
    ddq = [a[s].copy() for s in ch.q_slices]
    M_o = system.object.spatial_inertia(R)
    h_o_sigma = object_bias_wrench(system.object.mass, M_o[3:, 3:], twist_o[3:], system.gravity)
    return ConstrainedDynamics(ddq, a_o, h, M_o @ a_o - h_o_sigma, ee_acc, "pinocchio")
