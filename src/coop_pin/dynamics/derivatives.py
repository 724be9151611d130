"""Exact partial derivatives of the Gauss closed-chain dynamics (2.46)-(2.47): the Python reference.

The function differentiated is the one ``constrained_dynamics(..., method="gauss")`` evaluates,
in its coordinates: the stacked joint positions, velocities and torques ``x = (Q, V, T)`` of the
arms. Its value ``y = (ddq, h, x_dd_o)`` is the unique root of the residuals

    R1_i = rnea_i(q_i, v_i, ddq_i) - tau_i - J_i^T h_i                    (2.4)
    R2_i = J_i ddq_i + Jdot_i v_i - G_i^T x_dd_o - b_i                     (2.39)-(2.41)
    R3   = M_o x_dd_o - h_o^Sigma + sum_i G_i h_i                          (2.26)-(2.28), (2.42)

where the object pose and twist follow from arm 1 and its grasp, ``r_i = wRo ^o r_i`` are the
grasp-implied vectors (2.30), ``b_i = [S(w) S(w) r_i; 0] - alpha e_dot_i - beta e_i`` with the
closure errors of :func:`~coop_pin.dynamics.closed_chain_terms.closure_errors` for arms 2..N (arm 1's are zero by
construction), and ``h_o^Sigma`` includes ``h_tilde_o``. Off the closure manifold this is still a
smooth function of ``x``: every end effector is made to accelerate as the point ``r_i`` of the
object carried by arm 1 does, corrected by the Baumgarte terms (docs/derivatives.md).

By the implicit-function theorem ``dy/dx = -(dR/dy)^-1 dR/dx``. ``dR/dy`` is the KKT matrix of the
same solve, so every column is one more Gauss solve with the factors of the value (M_i, K):
:func:`solve_linearized`. ``dR/dx`` comes from Pinocchio's derivative algorithms
(``computeRNEADerivatives``, ``computeForwardKinematicsDerivatives`` with the LOCAL frame
velocity and acceleration derivatives, rotated here to world axes) and the closed forms of the
object terms below.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import pinocchio as pin

from coop_pin import kernels
from coop_pin.dynamics import compiled
from coop_pin.dynamics.batched_gauss import batch_inputs
from coop_pin.dynamics.gauss import gauss_dynamics
from coop_pin.dynamics.records import DynamicsDerivatives
from coop_pin.dynamics.solve import check_baumgarte, check_object_wrench, stacked_inputs
from coop_pin.dynamics.stack import stack_for
from coop_pin.model.errors import InputError
from coop_pin.model.grasp import grasp_blocks
from coop_pin.model.spatial import skew

LOCAL = pin.ReferenceFrame.LOCAL


@dataclass
class FrameTerms:
    """One frame's velocity and classical acceleration, world axes at its origin, and their partials.

    Attributes
    ----------
    vel, acc : ndarray, shape (6,)                 twist ``[v; w]``, classical acceleration
    dvel_dq, dvel_dv : ndarray, shape (6, nv)
    dacc_dq, dacc_dv : ndarray, shape (6, nv)      at fixed ddq
    J : ndarray, shape (6, nv)                     frame Jacobian, world axes (= dvel_dv)
    placement : pinocchio.SE3                      ``wMf``
    """

    vel: np.ndarray
    acc: np.ndarray
    dvel_dq: np.ndarray
    dvel_dv: np.ndarray
    dacc_dq: np.ndarray
    dacc_dv: np.ndarray
    J: np.ndarray
    placement: pin.SE3


def frame_terms(model, data, frame: int) -> FrameTerms:
    """:class:`FrameTerms` of ``frame`` after ``computeForwardKinematicsDerivatives``.

    Pinocchio's LOCAL derivatives are rotated here: for ``x_w = blockdiag(R, R) x_l``,
    ``dx_w/dq = blockdiag(R, R) dx_l/dq - [S(x_w,lin); S(x_w,ang)] J_theta`` with the angular
    Jacobian ``J_theta`` in world axes. (Pinocchio's LOCAL_WORLD_ALIGNED partials w.r.t. q are
    not the derivative of the LOCAL_WORLD_ALIGNED twist: they leave out the rotation of the axes.)
    The classical acceleration in LOCAL axes is ``a_lin + w x v``.
    """
    vq, vv = pin.getFrameVelocityDerivatives(model, data, frame, LOCAL)
    _, aq, av, _ = pin.getFrameAccelerationDerivatives(model, data, frame, LOCAL)
    v_l = pin.getFrameVelocity(model, data, frame, LOCAL).vector
    a_l = pin.getFrameAcceleration(model, data, frame, LOCAL).vector
    Sv, Sw = skew(v_l[:3]), skew(v_l[3:])
    c_l = np.concatenate([a_l[:3] + Sw @ v_l[:3], a_l[3:]])             # classical, LOCAL axes
    cq = np.vstack([aq[:3] + Sw @ vq[:3] - Sv @ vq[3:], aq[3:]])
    cv = np.vstack([av[:3] + Sw @ vv[:3] - Sv @ vv[3:], av[3:]])
    oMf = data.oMf[frame]
    R = oMf.rotation
    J_theta = R @ vv[3:]

    def world(x, dx):
        x_w = np.concatenate([R @ x[:3], R @ x[3:]])
        dx_w = np.vstack([R @ dx[:3], R @ dx[3:]])
        return x_w, dx_w

    vel, dvel_dq = world(v_l, vq)
    acc, dacc_dq = world(c_l, cq)
    dvel_dq -= np.vstack([skew(vel[:3]), skew(vel[3:])]) @ J_theta
    dacc_dq -= np.vstack([skew(acc[:3]), skew(acc[3:])]) @ J_theta
    J = world(v_l, vv)[1]
    return FrameTerms(vel, acc, dvel_dq, J, dacc_dq, world(c_l, cv)[1], J, pin.SE3(oMf))


def _columns(dq, dv=None) -> np.ndarray:
    """``[d/dq | d/dv | d/dtau]`` of a term that does not depend on tau (and on v if ``dv`` is None)."""
    zero = np.zeros_like(dq)
    return np.hstack([dq, zero if dv is None else dv, zero])


def jacobian_transpose_derivative(model, data, frame: int, h: np.ndarray, s: slice) -> np.ndarray:
    """``d(J^T h)/dq`` at fixed ``h`` (world axes at the frame origin), shape (nv_s, nv_s) on arm slice ``s``.

    With the world (spatial) Jacobian of the frame's joint, columns ``S_k``, and the wrench at the
    world origin ``f_w = [f; t + p x f]``: ``J^T h = J_w^T f_w``, ``dS_k/dq_j = S_j x S_k`` for
    ``j`` supporting ``k`` and ``df_w = [0; dp x f]``, so
    ``d(J^T h)/dq = [(S_j x S_k) . f_w]_{kj} - J_theta^T S(f) J_p``. Needs the joint Jacobians
    and frame placements of ``data`` (``computeForwardKinematicsDerivatives`` fills them).
    """
    joint = model.frames[frame].parentJoint
    Jw = pin.getJointJacobian(model, data, joint, pin.ReferenceFrame.WORLD)[:, s]
    p = data.oMf[frame].translation
    f_w = np.concatenate([h[:3], h[3:] + np.cross(p, h[:3])])
    V, W = Jw[:3].T, Jw[3:].T                                           # (n, 3): v_k, w_k
    lin = np.cross(W[:, None], V[None]) + np.cross(V[:, None], W[None])  # [j, k]: lin part of S_j x S_k
    bracket = (lin @ f_w[:3] + np.cross(W[:, None], W[None]) @ f_w[3:]) * _supports(model, s)
    Jl = pin.getFrameJacobian(model, data, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:, s]
    return bracket.T - Jl[3:].T @ skew(h[:3]) @ Jl[:3]


def _supports(model, s: slice) -> np.ndarray:
    """``A[j, k] = 1`` where velocity index j's joint strictly supports k's (arm slice ``s``)."""
    joint_of = [j for j in range(1, model.njoints) for _ in range(model.joints[j].nv)][s]
    return np.array([[float(a != b and a in model.supports[b]) for b in joint_of] for a in joint_of])


def dynamics_derivatives(system, q, v, tau, baumgarte=None, object_wrench=None) -> DynamicsDerivatives:
    """Values of the Gauss dynamics (2.47) and their partials w.r.t. the stacked ``(Q, V, T)``.

    Parameters
    ----------
    system : CooperativeSystem
    q, v, tau : list of ndarray, shape (nv_i,)
        As for :func:`~coop_pin.dynamics.constrained_dynamics` (the state may be off the closure).
    baumgarte : (alpha, beta) or None
        Stabilization of arms 2..N's closure error, 1/s and 1/s^2; differentiated too.
    object_wrench : array_like, shape (6,), optional
        ``h_tilde_o``, ``[f; t]`` at the object COM, world axes (a constant: no partials).

    Returns
    -------
    DynamicsDerivatives
        The values of ``constrained_dynamics(..., method="gauss")`` and the nine partials: by the
        compiled kernel where ``coop_pin.kernels.compiled("derivatives")`` (the reference below
        for a state it flags), else by this module.

    Raises
    ------
    InputError, SingularPoseError
        As :func:`~coop_pin.dynamics.constrained_dynamics`.
    """
    stack = stack_for(system)
    baumgarte, object_wrench = check_baumgarte(baumgarte), check_object_wrench(object_wrench)
    if kernels.compiled("derivatives"):
        out = compiled.compiled_derivatives(system, stack, q, v, tau, baumgarte, object_wrench)
        if out is None:              # not N finite float64 (nv_i,) arrays as they are: checked and stacked first
            out = compiled.compiled_derivatives(system, stack, *stacked_inputs(system, q, v, tau, stack.nv),
                                                baumgarte, object_wrench, stacked=True)
        if not out.status:           # else a flagged arm or a failed solve: the reference, which raises its errors
            return compiled.derivatives_record(out)
    Q, V, T = stacked_inputs(system, q, v, tau, stack.nv)
    dyn = gauss_dynamics(system, Q, V, T, baumgarte, True, object_wrench, stack)
    ddq = np.concatenate(dyn.ddq)
    J, Linv, _, _ = stack.task_space(Q, V, T)
    Gb, r1, r2, r3 = residual_partials(system, stack, Q, V, ddq, dyn, baumgarte)
    d_ddq, d_h, d_ao = solve_linearized(stack, J, Linv, dyn.object_matrix, Gb, r1, r2, r3)
    parts = [np.split(x, 3, axis=1) for x in (d_ddq, d_h, d_ao)]
    return DynamicsDerivatives(ddq, dyn.object_acceleration, dyn.wrenches, *parts[0], *parts[1], *parts[2])


def dynamics_derivatives_batch(system, Q, V, T, baumgarte=None, object_wrench=None,
                               threads: int = 1) -> DynamicsDerivatives:
    """:func:`dynamics_derivatives` at the rows of ``Q, V, T``, shape (B, sum nv) each (arms stacked).

    Parameters
    ----------
    object_wrench : array_like, shape (B, 6) or (6,), optional   per row, or one for all rows
    threads : int   worker threads of the compiled kernel, each with its own scratch

    Returns
    -------
    DynamicsDerivatives
        Every field with a leading axis B: ``ddq`` (B, nv), ``wrenches`` (B, N, 6), ``ddq_dq``
        (B, nv, nv), ``dh_dq`` (B, 6N, nv), ...: by the compiled kernel where
        ``coop_pin.kernels.compiled("derivatives_batch")`` (a row it flags by the single call, which
        raises its errors), else :func:`dynamics_derivatives` row by row.
    """
    Q, V, T, W = batch_inputs(system, Q, V, T, object_wrench)
    baumgarte = check_baumgarte(baumgarte)
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise InputError("threads", threads, "an integer >= 1")
    stack = stack_for(system)
    split = np.cumsum(stack.nv)[:-1]

    def single(k) -> DynamicsDerivatives:
        return dynamics_derivatives(system, np.split(Q[k], split), np.split(V[k], split), np.split(T[k], split),
                                    baumgarte, None if W is None else W[k])

    if not kernels.compiled("derivatives_batch"):
        rows = [single(k) for k in range(len(Q))]
        return DynamicsDerivatives(*(np.array([getattr(r, f.name) for r in rows]).reshape(
            (len(Q),) + np.shape(getattr(rows[0], f.name)) if rows else (0,)) for f in fields(DynamicsDerivatives)))
    alpha, beta = (0.0, 0.0) if baumgarte is None else baumgarte
    out = compiled.kernel_for(system, stack).derivatives_batch(
        Q, V, T, alpha, beta, baumgarte is not None, np.empty((0, 6)) if W is None else W, int(threads))
    B, nv = Q.shape
    parts = [np.split(x.reshape(B, -1, 3 * nv), 3, axis=2) for x in (out.ddq_dx, out.h_dx, out.a_o_dx)]
    batch = DynamicsDerivatives(out.ddq, out.a_o, out.h.reshape(B, stack.N, 6), *parts[0], *parts[1], *parts[2])
    for k in np.flatnonzero(out.status):
        row = single(k)
        for f in fields(DynamicsDerivatives):
            getattr(batch, f.name)[k] = getattr(row, f.name)
    return batch


def residual_partials(system, stack, Q, V, ddq, dyn, baumgarte):
    """``dR/dx`` at the solution ``dyn`` (``ddq`` stacked), columns ``(dq | dv | dtau)``, 3 nv of them.

    Returns
    -------
    Gb : ndarray, shape (N, 6, 6)       grasp blocks G_i (2.45) at this state
    r1 : ndarray, shape (nv, 3 nv)      of the joint-space rows R1
    r2 : ndarray, shape (N, 6, 3 nv)    of the EE acceleration rows R2
    r3 : ndarray, shape (6, 3 nv)       of the object rows R3
    """
    model, data = stack.model, stack.data
    nv = len(Q)
    pin.computeRNEADerivatives(model, data, Q, V, ddq)
    r1 = np.hstack([data.dtau_dq, data.dtau_dv, -np.eye(nv)])
    pin.computeForwardKinematicsDerivatives(model, data, Q, V, ddq)
    pin.updateFramePlacements(model, data)
    for f, s, h in zip(stack.ee_frames, stack.slices, dyn.wrenches):
        r1[s, s] -= jacobian_transpose_derivative(model, data, f, h, s)
    ees = [frame_terms(model, data, f) for f in stack.ee_frames]
    obj = frame_terms(model, data, stack.object_frame)
    R = obj.placement.rotation
    r = stack.grasp_points @ R.T                                       # r_i = wRo ^o r_i (2.30)
    Gb = grasp_blocks(r, checked=False)
    w, alpha = obj.vel[3:], dyn.object_acceleration[3:]
    dth = _columns(obj.J[3:])                                          # object rotation, world axes
    dw = _columns(obj.dvel_dq[3:], obj.dvel_dv[3:])
    dr = -skew(r) @ dth                                                # (N, 3, 3 nv)
    Sw = skew(w)
    r2 = np.array([_columns(e.dacc_dq, e.dacc_dv) for e in ees])
    r2[:, :3] -= skew(alpha) @ dr + Sw @ Sw @ dr - (skew(r @ Sw.T) + Sw @ skew(r)) @ dw   # G_i^T x_dd_o + b_i
    if baumgarte is not None:
        for i in range(1, system.N):                                   # arm 1's errors vanish identically
            e_rate, e = closure_partials(system, stack, ees[i], obj, i, r[i], dr[i], dw, dth)
            r2[i] += baumgarte[0] * e_rate + baumgarte[1] * e
    I_w = R @ system.object.inertia @ R.T
    Iw_w, Iw_a = I_w @ w, I_w @ alpha
    r3 = np.zeros((6, 3 * nv))
    r3[3:] = (I_w @ skew(alpha) - skew(Iw_a)) @ dth                    # d(I_w w_dot)
    r3[3:] -= (skew(Iw_w) - Sw @ I_w) @ dw - Sw @ (I_w @ Sw - skew(Iw_w)) @ dth   # d(-w x I_w w)
    r3[3:] -= np.einsum("nij,njk->ik", skew(dyn.wrenches[:, :3]), dr)  # d(sum S(r_i) f_i)
    return Gb, r1, r2, r3


def closure_partials(system, stack, ee: FrameTerms, obj: FrameTerms, i: int, r_i, dr_i, dw, dth):
    """Partials ``(de_dot_i, de_i)``, shape (6, 3 nv) each, of the closure error of EE i (i >= 1).

    ``e_i = blockdiag(R_d, R_d) log6(X)`` with ``X = wMd^-1 wMee_i`` and ``wMd = wMo oMee_i``
    (:func:`coop_pin.model.ik.closure_error`): ``d log6(X) = Jlog6(X) (J_ee - Ad(X^-1) J_d) dq`` with
    LOCAL Jacobians, ``J_d = Ad(oMee_i^-1) J_o``; ``dR_d = S(dtheta) R_d``. ``e_dot_i = J_i v_i -
    G_i^T xdot_o`` (:func:`~coop_pin.dynamics.closed_chain_terms.closure_errors`).
    """
    model, data = stack.model, stack.data
    g = system.grasps[i]
    wMd = obj.placement * g
    X = wMd.actInv(ee.placement)
    J_ee = pin.getFrameJacobian(model, data, stack.ee_frames[i], LOCAL)
    J_d = g.inverse().toActionMatrix() @ pin.getFrameJacobian(model, data, stack.object_frame, LOCAL)
    xi = pin.log6(X).vector
    Rd = wMd.rotation
    e = np.concatenate([Rd @ xi[:3], Rd @ xi[3:]])
    dxi = pin.Jlog6(X) @ (J_ee - X.inverse().toActionMatrix() @ J_d)
    de = _columns(np.vstack([Rd @ dxi[:3], Rd @ dxi[3:]]))
    de -= np.vstack([skew(e[:3]), skew(e[3:])]) @ dth
    de_rate = _columns(ee.dvel_dq, ee.dvel_dv)
    dv_o = _columns(obj.dvel_dq[:3], obj.dvel_dv[:3])
    de_rate[:3] -= dv_o - skew(r_i) @ dw + skew(obj.vel[3:]) @ dr_i
    de_rate[3:] -= dw
    return de_rate, de


def solve_linearized(stack, J, Linv, K, Gb, r1, r2, r3):
    """``dy = -(dR/dy)^-1 dR/dx``: the Gauss solve (2.47) of the value, applied to 3 nv right sides.

    ``M dddq - J^T dh = -r1``, ``J dddq - G^T dx_dd_o = -r2``, ``M_o dx_dd_o + sum G dh = -r3`` give
    ``u_i = J_i Lambda_i^-1 r1_i - r2_i``, ``K dx_dd_o = -r3 - sum G_i M_i u_i``,
    ``dh_i = M_i (G_i^T dx_dd_o + u_i)``, ``dddq_i = Lambda_i^-1 (J_i^T dh_i - r1_i)``.

    Parameters
    ----------
    J, Linv : ndarray, shape (N, 6, n), (N, n, n)   of :meth:`ArmStack.task_space` (padded)
    K : ndarray, shape (6, 6)                        ``M_o + sum G_i M_i G_i^T`` of the value

    Returns
    -------
    d_ddq (nv, 3 nv), d_h (6N, 3 nv), d_ao (6, 3 nv)
    """
    terms = []
    rhs = -r3
    for i, s in enumerate(stack.slices):
        k = s.stop - s.start
        Ji, Li = J[i, :, :k], Linv[i, :k, :k]
        Mi = np.linalg.inv(Ji @ Li @ Ji.T)                              # M^Lambda_i (2.10)
        ui = Ji @ (Li @ r1[s]) - r2[i]
        rhs = rhs - Gb[i] @ (Mi @ ui)
        terms.append((Ji, Li, Mi, ui))
    d_ao = np.linalg.solve(K, rhs)
    d_ddq, d_h = np.empty_like(r1), np.empty((6 * len(terms), r1.shape[1]))
    for i, (s, (Ji, Li, Mi, ui)) in enumerate(zip(stack.slices, terms)):
        d_h[6 * i:6 * i + 6] = Mi @ (Gb[i].T @ d_ao + ui)
        d_ddq[s] = Li @ (Ji.T @ d_h[6 * i:6 * i + 6] - r1[s])
    return d_ddq, d_h, d_ao
