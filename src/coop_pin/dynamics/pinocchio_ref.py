"""Reference closed-chain dynamics from Pinocchio's own constraint solver.

One combined ``pin.Model``: every arm appended at its base placement with its joint and
frame names prefixed ``arm{i}/`` (:func:`~coop_pin.dynamics.stack.append_arms`), plus the
object as a free-flyer body carrying its spatial inertia, last in q and v. Each grasp is a 6D
``RigidConstraintModel(CONTACT_6D, model, ee_parent_joint, jMee, object_joint, oMee_i,
LOCAL)`` solved by ``constraintDynamics`` (exact: proximal mu = 0, one iteration).

Conversions (DESIGN.md; the sign is fixed by the static-load test): ``data.lambda_c`` stacks
per constraint the wrench on joint1's body (the end effector) at P1 in P1's axes, i.e.
``h_i`` in EE axes. The free-flyer velocity and acceleration are body-frame (LOCAL) and
spatial, so ``p_dot = R v_b``, ``w = R w_b``, ``p_dd = R (a_b + w_b x v_b)``, ``w_dot = R alpha_b``.

An external object wrench ``h_tilde_o`` (world axes at the COM) is an external force on the
free-flyer joint in its LOCAL frame, ``[R^T f; R^T t]`` (the joint frame is the COM frame).
``constraintDynamics`` has no ``fext`` argument in Pinocchio 4.1's Python bindings; the
free-flyer's motion subspace is the identity (LOCAL), so that force is exactly the joint's
generalized force and enters through ``tau`` (``tests/test_dynamics.py`` checks this against
``aba`` with ``fext``).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .records import ConstrainedDynamics
from .stack import append_arms, signature
from ..spatial import cross
from .terms import object_bias_wrench

_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass
class PinocchioChain:
    """Combined model of a :class:`~coop_pin.system.CooperativeSystem` for ``constraintDynamics``.

    Attributes
    ----------
    model, data : pinocchio.Model, pinocchio.Data
    cmodels, cdatas : one 6D constraint model/data per grasp
    n : int                      arm joints (the object's q block starts at n, its v block too)
    ee_frames : list of int      EE frame ids
    settings : pinocchio.ProximalSettings
    """

    model: pin.Model
    data: pin.Data
    cmodels: object
    cdatas: object
    n: int
    ee_frames: list
    settings: object


def build_chain(system, baumgarte=None) -> PinocchioChain:
    """Build the combined model and constraints of ``system`` (see module docstring).

    Parameters
    ----------
    baumgarte : (alpha, beta) or None
        Set as Pinocchio's corrector gains ``Kd = alpha``, ``Kp = beta``.
    """
    model = append_arms(system)
    n = model.nv
    obj = system.object
    jo = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "object")
    model.appendBodyToJoint(jo, pin.Inertia(obj.mass, np.zeros(3), np.asarray(obj.inertia, float)), pin.SE3.Identity())
    assert model.joints[jo].idx_q == n and model.joints[jo].idx_v == n, "object block must follow the arms"
    ee_frames = [model.getFrameId(f"arm{i}/{arm.ee_frame}") for i, arm in enumerate(system.arms)]
    cmodels = pin.StdVec_RigidConstraintModel()
    for f, g in zip(ee_frames, system.grasps):
        frame = model.frames[f]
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
    return PinocchioChain(model, data, cmodels, cdatas, n, ee_frames, pin.ProximalSettings(1e-14, 0.0, 1))


def chain_for(system, baumgarte=None) -> PinocchioChain:
    """The combined model of ``system``, built once per (system, baumgarte) and cached; rebuilt
    when :func:`~coop_pin.dynamics.stack.signature` of the system changes."""
    sig = signature(system)
    entry = _CACHE.get(system)
    if entry is None or entry[0] != sig:
        entry = _CACHE[system] = (sig, {})
    key = None if baumgarte is None else tuple(float(x) for x in baumgarte)
    if key not in entry[1]:
        entry[1][key] = build_chain(system, key)
    return entry[1][key]


def pinocchio_dynamics(system, Q, V, T, baumgarte=None, object_wrench=None) -> ConstrainedDynamics:
    """Closed-chain dynamics by ``pin.constraintDynamics`` on the combined model.

    Parameters
    ----------
    system : CooperativeSystem
    Q, V, T : ndarray, shape (sum nv,)
        Stacked joint positions, velocities, torques. The object pose and twist are set
        from arm 1 and its grasp.
    object_wrench : ndarray, shape (6,) or None
        ``h_tilde_o``, ``[f; t]`` at the object COM, world axes (see module docstring).
    """
    ch = chain_for(system, baumgarte)
    model, data, n = ch.model, ch.data, ch.n
    qc, vc, tc = np.zeros(model.nq), np.zeros(model.nv), np.zeros(model.nv)
    qc[:n], vc[:n], tc[:n] = Q, V, T
    pin.forwardKinematics(model, data, qc, vc)                # arms' part: EE 1 pose and twist
    wMee1 = pin.updateFramePlacement(model, data, ch.ee_frames[0])
    tw1 = pin.getFrameVelocity(model, data, ch.ee_frames[0], LWA).vector
    wMo = wMee1 * system.grasps[0].inverse()
    R = wMo.rotation
    w = tw1[3:]
    p_dot = tw1[:3] - cross(w, R @ system.grasps[0].translation)
    qc[n:] = pin.SE3ToXYZQUAT(wMo)
    v_b, w_b = R.T @ p_dot, R.T @ w
    vc[n:n + 3], vc[n + 3:] = v_b, w_b
    if object_wrench is not None:
        tc[n:n + 3], tc[n + 3:] = R.T @ object_wrench[:3], R.T @ object_wrench[3:]   # fext, LOCAL
    a = pin.constraintDynamics(model, data, qc, vc, tc, ch.cmodels, ch.cdatas, ch.settings)
    a_o = np.concatenate([R @ (a[n:n + 3] + cross(w_b, v_b)), R @ a[n + 3:]])
    lam = np.asarray(data.lambda_c).reshape(system.N, 6)
    pin.forwardKinematics(model, data, qc, vc, a)              # constraintDynamics leaves data.a unset
    pin.updateFramePlacements(model, data)
    h, ee_acc = np.empty_like(lam), np.empty_like(lam)
    for i, f in enumerate(ch.ee_frames):
        wRee = data.oMf[f].rotation
        h[i, :3], h[i, 3:] = wRee @ lam[i, :3], wRee @ lam[i, 3:]
        ee_acc[i] = pin.getFrameClassicalAcceleration(model, data, f, LWA).vector
    offsets = np.cumsum([0] + [arm.nv for arm in system.arms])
    ddq = [a[offsets[i]:offsets[i + 1]].copy() for i in range(system.N)]
    I_w = R @ system.object.inertia @ R.T
    h_o_sigma = object_bias_wrench(system.object.mass, I_w, w, system.gravity)
    if object_wrench is not None:
        h_o_sigma += object_wrench
    h_o = np.concatenate([system.object.mass * a_o[:3], I_w @ a_o[3:]]) - h_o_sigma
    return ConstrainedDynamics(ddq, a_o, h, h_o, ee_acc, "pinocchio")
