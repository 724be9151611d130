"""Exact derivatives of the Gauss closed-chain dynamics (coop_pin.dynamics.derivatives).

Two independent oracles: central finite differences of the public ``constrained_dynamics`` (the
function the derivatives are of, compiled where the extension is built) at consistent and
inconsistent states of every shipped scenario, and Pinocchio's
``computeConstraintDynamicsDerivatives`` on the same chain (arms + a free-flyer object, one
CONTACT_6D constraint per grasp, LOCAL) along directions that keep the state consistent, where the
two formulations are the same function (chain rule through the object's state).
"""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin.dynamics import constrained_dynamics, dynamics_derivatives
from coop_pin.dynamics.pinocchio_ref import build_chain
from coop_pin.model.errors import InputError
from coop_pin.model.spatial import skew

TOL_FD = 1e-6          # max |analytic - FD| / max |FD| per block; measured <= 1e-7 (d/dq, d/dv)
TOL_TAU = 1e-9         # d/dtau: the function is affine in tau, so FD is exact to round-off; measured ~1e-11
TOL_PIN = 1e-7         # against Pinocchio along consistent curves (tangents by FD, O(s^2)); measured <= 5e-9
EPS = {"q": 1e-5, "v": 1e-3, "tau": 1.0}   # FD steps: rad, rad/s, N m (the function is quadratic in v, affine in tau)
LOCAL = pin.ReferenceFrame.LOCAL


def consistent_state(system, rng):
    """Object pose within 3 cm / 3 deg of object_pose0, chain closed by IK, velocities projected."""
    wMo = system.object_pose0 * pin.exp6(np.concatenate([rng.uniform(-0.03, 0.03, 3), rng.uniform(-0.05, 0.05, 3)]))
    q = system.close_chain(object_pose=wMo)
    v = system.project_velocity(q, [rng.normal(scale=0.5, size=a.nv) for a in system.arms])
    tau = [rng.uniform(-0.3, 0.3, a.nv) * a.effort_limit for a in system.arms]
    return q, v, tau


def inconsistent_state(system, rng):
    """A consistent state with 1e-2 rad joint noise and unprojected velocities: closure errors of
    about a centimetre that the Baumgarte terms act on."""
    q, v, tau = consistent_state(system, rng)
    return ([qi + rng.normal(scale=1e-2, size=len(qi)) for qi in q],
            [vi + rng.normal(scale=0.2, size=len(vi)) for vi in v], tau)


def stacked_values(system, Q, V, T, **options):
    """``(ddq, h.ravel(), x_dd_o)`` of the public call at stacked inputs, shape (nv + 6N + 6,)."""
    split = np.cumsum([a.nv for a in system.arms])[:-1]
    r = constrained_dynamics(system, np.split(Q, split), np.split(V, split), np.split(T, split), **options)
    return np.concatenate([np.concatenate(r.ddq), r.wrenches.ravel(), r.object_acceleration])


def finite_differences(system, q, v, tau, **options):
    """Central differences of :func:`stacked_values` w.r.t. Q, V and T: {"q": (m, nv), ...}."""
    x = [np.concatenate(a) for a in (q, v, tau)]
    out = {}
    for k, name in enumerate(("q", "v", "tau")):
        cols = []
        for e in np.eye(len(x[0])) * EPS[name]:
            plus, minus = list(x), list(x)
            plus[k], minus[k] = x[k] + e, x[k] - e
            cols.append(stacked_values(system, *plus, **options) - stacked_values(system, *minus, **options))
        out[name] = np.array(cols).T / (2 * EPS[name])
    return out


def blocks(d, name):
    return {"ddq": getattr(d, f"ddq_d{name}"), "h": getattr(d, f"dh_d{name}"), "a_o": getattr(d, f"da_o_d{name}")}


def rel(a, b):
    return np.abs(a - b).max() / max(np.abs(b).max(), 1e-300)


def check_against_fd(label, system, q, v, tau, **options):
    d = dynamics_derivatives(system, q, v, tau, **options)
    nv, N = len(d.ddq), system.N
    rows = {"ddq": slice(0, nv), "h": slice(nv, nv + 6 * N), "a_o": slice(nv + 6 * N, None)}
    fd = finite_differences(system, q, v, tau, **options)
    for name in ("q", "v", "tau"):
        for block, analytic in blocks(d, name).items():
            err = rel(analytic, fd[name][rows[block]])
            assert err <= (TOL_TAU if name == "tau" else TOL_FD), f"{label}: d{block}/d{name} {err:.2e} relative to FD"


def test_values_are_those_of_the_public_call(systems):
    rng = np.random.default_rng(0)
    system = systems["panda_ur5_beam"]
    q, v, tau = inconsistent_state(system, rng)
    options = {"baumgarte": (5.0, 30.0), "object_wrench": rng.normal(size=6)}
    d, r = dynamics_derivatives(system, q, v, tau, **options), constrained_dynamics(system, q, v, tau, **options)
    assert rel(d.ddq, np.concatenate(r.ddq)) < 1e-12
    assert rel(d.wrenches, r.wrenches) < 1e-12 and rel(d.object_acceleration, r.object_acceleration) < 1e-12
    nv = sum(a.nv for a in system.arms)
    assert d.ddq_dq.shape == (nv, nv) and d.dh_dv.shape == (12, nv) and d.da_o_dtau.shape == (6, nv)


@pytest.mark.parametrize("consistent", [True, False], ids=["consistent", "inconsistent"])
def test_derivatives_match_finite_differences_on_every_scenario(systems, consistent):
    """Every shipped scenario (mixed 7/6 joints, three arms), two states each, one of them with a
    Baumgarte stabilization and an object wrench (differentiated off the closure too)."""
    rng = np.random.default_rng(1 if consistent else 2)
    for name, system in sorted(systems.items()):
        for options in ({}, {"baumgarte": tuple(rng.uniform(2.0, 40.0, 2)), "object_wrench": rng.normal(size=6)}):
            state = consistent_state(system, rng) if consistent else inconsistent_state(system, rng)
            check_against_fd(f"{name} {sorted(options)}", system, *state, **options)


def test_bad_input_is_a_typed_error(systems):
    system = systems["dual_panda_beam"]
    q, v, tau = system.q0, [np.zeros(7)] * 2, [np.zeros(7)] * 2
    with pytest.raises(InputError) as err:
        dynamics_derivatives(system, q, v[:1], tau)
    assert err.value.name == "v"
    with pytest.raises(InputError) as err:
        dynamics_derivatives(system, q, v, tau, baumgarte=(-1.0, 2.0))
    assert err.value.name == "baumgarte"


# ---------------------------------------------------------------- against Pinocchio's constraint derivatives

def pinocchio_state(system, chain, Q, V):
    """The combined model's (q, v) for stacked arm state (Q, V): the object from arm 1 and its grasp
    (as :func:`coop_pin.dynamics.pinocchio_ref.pinocchio_dynamics` sets it)."""
    model, data, n = chain.model, chain.data, chain.n
    qc, vc = np.zeros(model.nq), np.zeros(model.nv)
    qc[:n], vc[:n] = Q, V
    pin.forwardKinematics(model, data, qc, vc)
    f1 = chain.ee_frames[0]
    qc[n:] = pin.SE3ToXYZQUAT(pin.updateFramePlacement(model, data, f1) * chain.grasp0_inv)
    vc[n:] = chain.grasp0.act(pin.getFrameVelocity(model, data, f1, LOCAL)).vector
    return qc, vc


def consistent_curve(system, rng, s):
    """Stacked (Q, V) at parameter s of a consistent curve: object pose ``wMo0 exp6(s xi)``, chain
    closed by IK from the same guess, velocities ``project_velocity(q, v0 + s dv)``."""
    xi, v0, dv = rng.normal(size=6), [rng.normal(scale=0.5, size=a.nv) for a in system.arms], \
        [rng.normal(size=a.nv) for a in system.arms]
    q = system.close_chain(q_guess=system.q0, object_pose=system.object_pose0 * pin.exp6(s * xi), tol=1e-12)
    v = system.project_velocity(q, [a + s * b for a, b in zip(v0, dv)])
    return np.concatenate(q), np.concatenate(v)


def pinocchio_derivatives(system, chain, Q, V, T):
    model, data, n = chain.model, chain.data, chain.n
    qc, vc = pinocchio_state(system, chain, Q, V)
    tc = np.zeros(model.nv)
    tc[:n] = T
    pin.constraintDynamics(model, data, qc, vc, tc, chain.cmodels, chain.cdatas, chain.settings)
    return pin.computeConstraintDynamicsDerivatives(model, data, chain.cmodels, chain.cdatas, chain.settings)


def ee_rotations(system, chain, Q):
    """``wRee_i`` (N, 3, 3) and the EE angular Jacobians in world axes (N, 3, n) at arm state Q."""
    model, data = chain.model, chain.data
    qc = pinocchio_state(system, chain, Q, np.zeros(chain.n))[0]
    pin.computeJointJacobians(model, data, qc)
    pin.updateFramePlacements(model, data)
    LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    return (np.array([data.oMf[f].rotation for f in chain.ee_frames]),
            np.array([pin.getFrameJacobian(model, data, f, LWA)[3:, :chain.n] for f in chain.ee_frames]))


def test_derivatives_match_pinocchio_along_consistent_curves(systems):
    """d/ds of (ddq, h) along consistent curves (Q(s), V(s)): coop_pin's partials times the curve's
    tangent against Pinocchio's (LOCAL contact frames) times the tangent of the combined state
    (arms and object, by ``pin.difference``); d/dtau entry by entry. The curve tangents are
    central differences of IK and velocity projection (the dynamics are not differenced).
    ``lambda_c`` is h_i in EE axes: ``dh_i = R_i dlambda_i - [S(f_i); S(t_i)] dtheta_i``."""
    s = 1e-5
    for seed, (name, system) in enumerate(sorted(systems.items())):
        rng = np.random.default_rng(10 + seed)
        chain = build_chain(system)
        T = np.concatenate([rng.uniform(-0.3, 0.3, a.nv) * a.effort_limit for a in system.arms])
        curve = [consistent_curve(system, np.random.default_rng(seed), t) for t in (-s, 0.0, s)]
        Q, V = curve[1]
        split = np.cumsum([a.nv for a in system.arms])[:-1]
        d = dynamics_derivatives(system, np.split(Q, split), np.split(V, split), np.split(T, split))
        ddq_dq, ddq_dv, ddq_dtau, dl_dq, dl_dv, dl_dtau = pinocchio_derivatives(system, chain, Q, V, T)
        (qm, vm), (qp, vp) = (pinocchio_state(system, chain, *curve[k]) for k in (0, 2))
        q_dot, v_dot = pin.difference(chain.model, qm, qp) / (2 * s), (vp - vm) / (2 * s)
        n = chain.n
        ours = d.ddq_dq @ q_dot[:n] + d.ddq_dv @ v_dot[:n]
        theirs = (ddq_dq @ q_dot + ddq_dv @ v_dot)[:n]
        assert rel(ours, theirs) < TOL_PIN, f"{name}: d ddq/ds {rel(ours, theirs):.2e}"
        assert rel(d.ddq_dtau, ddq_dtau[:n, :n]) < TOL_PIN, name
        R, J_theta = ee_rotations(system, chain, Q)
        dl = (dl_dq @ q_dot + dl_dv @ v_dot).reshape(-1, 2, 3)
        h = d.wrenches.reshape(-1, 2, 3)
        theirs_h = np.einsum("nij,nkj->nki", R, dl) - np.einsum("nkij,nj->nki", skew(h), J_theta @ q_dot[:n])
        ours_h = (d.dh_dq @ q_dot[:n] + d.dh_dv @ v_dot[:n]).reshape(-1, 2, 3)
        assert rel(ours_h, theirs_h) < TOL_PIN, f"{name}: dh/ds {rel(ours_h, theirs_h):.2e}"
        theirs_tau = np.einsum("nij,nkjc->nkic", R, dl_dtau[:, :n].reshape(-1, 2, 3, n)).reshape(-1, n)
        assert rel(d.dh_dtau, theirs_tau) < TOL_PIN, name


# ------------------------------------------------- Pinocchio 4.1: LOCAL_WORLD_ALIGNED d/dq with Baumgarte

def violated_chain_state(system, frame, kp, kd):
    """The combined model with CONTACT_6D grasps in ``frame`` and Baumgarte gains (kp, kd), at a
    consistent arm state with the object moved 1 cm and 10 mrad off its grasps."""
    chain = build_chain(system)
    model = chain.model
    chain.cmodels = pin.StdVec_RigidConstraintModel()
    for f, g in zip(chain.ee_frames, system.grasps):
        cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_6D, model, model.frames[f].parentJoint,
                                      model.frames[f].placement, chain.object_joint, g, frame)
        cm.setBaumgarteCorrectorParameters(pin.BaumgarteCorrectorParameters(kp, kd))
        chain.cmodels.append(cm)
    chain.cdatas = pin.StdVec_RigidConstraintData()
    for cm in chain.cmodels:
        chain.cdatas.append(cm.createData())
    pin.initConstraintDynamics(model, chain.data, chain.cmodels, chain.cdatas)
    rng = np.random.default_rng(3)
    q, v, _ = consistent_state(system, rng)
    qc, vc = pinocchio_state(system, chain, np.concatenate(q), np.concatenate(v))
    qc = pin.integrate(model, qc, np.concatenate([np.zeros(chain.n), [0.01, 0, 0, 0, 0.01, 0]]))
    tc = np.concatenate([np.concatenate([rng.uniform(-0.3, 0.3, a.nv) * a.effort_limit for a in system.arms]),
                         np.zeros(6)])
    return chain, qc, vc, tc


def pinocchio_dq_errors(system, frame, kp=10.0, kd=0.0, eps=1e-6):
    """Relative error of Pinocchio's ``ddq_dq`` and ``dlambda_dq`` against central differences of its
    own ``constraintDynamics`` (tangent steps by ``pin.integrate``)."""
    chain, qc, vc, tc = violated_chain_state(system, frame, kp, kd)
    model, data = chain.model, chain.data

    def solve(x):
        a = pin.constraintDynamics(model, data, x, vc, tc, chain.cmodels, chain.cdatas, chain.settings)
        return np.concatenate([a, data.lambda_c])

    cols = [solve(pin.integrate(model, qc, e)) - solve(pin.integrate(model, qc, -e)) for e in np.eye(model.nv) * eps]
    fd = np.array(cols).T / (2 * eps)
    solve(qc)
    ddq_dq, _, _, dl_dq, _, _ = pin.computeConstraintDynamicsDerivatives(model, data, chain.cmodels, chain.cdatas,
                                                                        chain.settings)
    return rel(ddq_dq, fd[:model.nv]), rel(dl_dq, fd[model.nv:])


def test_pinocchio_local_world_aligned_constraint_derivatives_are_off_when_the_closure_is_violated(systems):
    """Pinocchio 4.1's computeConstraintDynamicsDerivatives with LOCAL_WORLD_ALIGNED 6D contacts,
    Baumgarte Kp = 10 and a 1 cm / 10 mrad violation: d/dq off by 2.5e-4 (ddq) and 6.1e-3 (lambda)
    relative (measured), while LOCAL, and LOCAL_WORLD_ALIGNED without gains, agree with finite
    differences to ~5e-9 (docs/derivatives.md). If the LOCAL_WORLD_ALIGNED assertion fails,
    Pinocchio was fixed: update docs/derivatives.md."""
    system = systems["dual_panda_beam"]
    local = pinocchio_dq_errors(system, pin.ReferenceFrame.LOCAL)
    lwa_free = pinocchio_dq_errors(system, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED, kp=0.0)
    lwa = pinocchio_dq_errors(system, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    assert max(local + lwa_free) < 1e-7, f"LOCAL {local}, LOCAL_WORLD_ALIGNED without gains {lwa_free}"
    assert lwa[0] > 1e-4 and lwa[1] > 1e-3, f"LOCAL_WORLD_ALIGNED: ddq_dq {lwa[0]:.1e}, dlambda_dq {lwa[1]:.1e}"
