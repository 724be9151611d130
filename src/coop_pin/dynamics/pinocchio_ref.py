"""Reference closed-chain dynamics from Pinocchio's own constraint solver.

One combined ``pin.Model``: every arm appended at its base placement with its joint and
frame names prefixed ``arm{i}/`` (:func:`~coop_pin.dynamics.stack.append_arms`), plus the
object as a free-flyer body carrying its spatial inertia, last in q and v. Each grasp is a 6D
``RigidConstraintModel(CONTACT_6D, model, ee_parent_joint, jMee, object_joint, oMee_i,
LOCAL)`` solved by ``constraintDynamics`` (exact: proximal mu = 0, one iteration).

Conversions (docs/pinocchio.md; the sign is fixed by the static-load test): ``data.lambda_c`` stacks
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

import threading
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from coop_pin.dynamics.records import ConstrainedDynamics
from coop_pin.dynamics.stack import SystemCache, append_arms

_CACHE = SystemCache()
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
LOCAL = pin.ReferenceFrame.LOCAL


@dataclass
class PinocchioChain:
    """Combined model of a :class:`~coop_pin.model.system.CooperativeSystem` for ``constraintDynamics``.

    Attributes
    ----------
    model, data : pinocchio.Model, pinocchio.Data
    cmodels, cdatas : one 6D constraint model/data per grasp
    n : int                      arm joints (the object's q block starts at n, its v block too)
    ee_frames : list of int      EE frame ids
    settings : pinocchio.ProximalSettings
    object_joint : int           the object's free-flyer joint id
    grasp0, grasp0_inv : pinocchio.SE3   oMee_1 and its inverse (the object pose and twist follow
        from EE 1 through them)
    slices : list of slice       each arm's block of the combined q (= v) vector
    q, v, tau : ndarray          work buffers of the combined model (nq,), (nv,), (nv,), reused
        by every :func:`pinocchio_dynamics` call of one thread (like ``data``, see
        :func:`chain_for`), so a call allocates no inputs
    """

    model: pin.Model
    data: pin.Data
    cmodels: object
    cdatas: object
    n: int
    ee_frames: list
    settings: object
    object_joint: int
    grasp0: pin.SE3
    grasp0_inv: pin.SE3
    slices: list
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray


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
    offsets = np.cumsum([0] + [arm.nv for arm in system.arms])
    slices = [slice(int(a), int(b)) for a, b in zip(offsets[:-1], offsets[1:])]
    return PinocchioChain(model, data, cmodels, cdatas, n, ee_frames, pin.ProximalSettings(1e-14, 0.0, 1), jo,
                          pin.SE3(system.grasps[0]), system.grasps[0].inverse(), slices, np.zeros(model.nq),
                          np.zeros(model.nv),
                          np.zeros(model.nv))


def chain_for(system, baumgarte=None) -> PinocchioChain:
    """The combined model of ``system``, built once per (system, baumgarte, thread) and cached;
    rebuilt when :func:`~coop_pin.dynamics.stack.signature` of the system changes.

    Every :func:`pinocchio_dynamics` call writes the chain's ``data``, ``cdatas`` and work
    buffers, so each thread gets a chain of its own and no thread sees another's scratch.
    """
    local = _CACHE.get(system, lambda _: threading.local())
    chains = getattr(local, "chains", None)
    if chains is None:
        chains = local.chains = {}
    key = None if baumgarte is None else tuple(map(float, baumgarte))
    if key not in chains:
        chains[key] = build_chain(system, key)
    return chains[key]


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
    model, data, n, f1 = ch.model, ch.data, ch.n, ch.ee_frames[0]
    qc, vc, tc = ch.q, ch.v, ch.tau
    qc[:n], vc[:n], tc[:n] = Q, V, T
    pin.forwardKinematics(model, data, qc, vc)                # arms' part: EE 1 pose and twist
    wMo = pin.updateFramePlacement(model, data, f1) * ch.grasp0_inv
    R = wMo.rotation
    qc[n:] = pin.SE3ToXYZQUAT(wMo)
    vc[n:] = ch.grasp0.act(pin.getFrameVelocity(model, data, f1, LOCAL)).vector  # [v_b; w_b]
    if object_wrench is None:
        tc[n:] = 0.0
    else:
        tc[n:] = (object_wrench.reshape(2, 3) @ R).ravel()                  # [R^T f; R^T t]: fext, LOCAL
    a = pin.constraintDynamics(model, data, qc, vc, tc, ch.cmodels, ch.cdatas, ch.settings)
    lam = np.asarray(data.lambda_c).reshape(system.N, 2, 3)
    pin.forwardKinematics(model, data, qc, vc, a)              # constraintDynamics leaves data.a unset
    h, ee_acc = np.empty((system.N, 6)), np.empty((system.N, 6))
    for i, f in enumerate(ch.ee_frames):
        np.matmul(lam[i], pin.updateFramePlacement(model, data, f).rotation.T, out=h[i].reshape(2, 3))  # EE -> world
        ee_acc[i] = pin.getFrameClassicalAcceleration(model, data, f, LWA).vector
    a_o = pin.getClassicalAcceleration(model, data, ch.object_joint, LWA).vector.copy()   # [p_dd; w_dot], COM
    h_o = _object_wrench(system, R, vc[n + 3:], a[n + 3:], a_o, object_wrench)
    return ConstrainedDynamics([a[s] for s in ch.slices], a_o, h, h_o, ee_acc, "pinocchio")


def _object_wrench(system, R, w_b, alpha_b, a_o, object_wrench) -> np.ndarray:
    """``h_o = M_o x_dd_o - h_o^Sigma - h_tilde_o`` (2.26)-(2.28), world axes at the COM:
    ``[m (p_dd - g); R (I alpha_b + w_b x (I w_b))] - h_tilde_o`` with the body (object-axes)
    angular velocity ``w_b`` and acceleration ``alpha_b``, ``wRo = R`` and ``a_o = x_dd_o``."""
    obj = system.object
    h_o = np.empty(6)
    h_o[:3] = obj.mass * (a_o[:3] - system.gravity)
    h_o[3:] = R @ (obj.inertia @ alpha_b + pin.skew(w_b) @ (obj.inertia @ w_b))     # skew(w) x = w x x
    if object_wrench is not None:
        h_o -= object_wrench
    return h_o
