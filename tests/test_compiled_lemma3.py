"""The compiled Lemma 3 kernel (``coop_pin.kernels._kernels.lemma3_terms``) against its Python reference.

The oracle is :meth:`UncertainSet.reference_terms`: the true and estimated models of
robust/uncertain_models.py (Pinocchio's crba and rnea per sample) and the terms of
:func:`coop_pin.robust.model_errors.error_terms` (numpy's LAPACK solve, SVD and eigvalsh), itself
checked in test_robust_terms.py. The kernel computes the true model and the estimate from one
kinematic pass (world-frame crba and rnea recursions over it, the payload as dynamic parameters
on its body, checked against Pinocchio's crba and rnea here) and its own linear algebra (Cholesky
solves; extreme eigenvalues by tridiagonalization and Laguerre's iteration,
``||E|| = sqrt(lambda_max(E^T E))``), so the two agree to round-off, and each term is judged
against its backward-error bound (:func:`error_bounds`), not one relative tolerance.

Without a built extension these tests skip, except under CI (``CI`` set), where README's install
command must have compiled it (tests/test_compiled.py checks that), and they then fail; with
``COOP_PIN_REFERENCE`` naming ``lemma3`` they skip.
"""

import os
import platform
from dataclasses import fields

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import kernels
from coop_pin.model.arm import Arm
from coop_pin.model.robots import ROBOTS
from coop_pin.robust import nominal_estimate
from coop_pin.robust.compiled_terms import compiled_terms
from coop_pin.robust.model_errors import GAMMA_TERMS, ModelErrorTerms
from coop_pin.robust.sweep import UncertainSet, local_max, sobol_points, sweep_bounds
from coop_pin.robust.uncertain_models import PARALLEL_MIN_BATCH, DiagonalEstimate, FrozenEstimate, payload_estimate

C_EPS = 64 * np.finfo(float).eps   # c eps of the bounds: both sides' errors, a few O(n) steps each (n <= 7)
CATCHES = 1e-7    # every bound is below this fraction of its term's scale, so an error of that size fails
SUPREMUM_REL = 1e-9   # sampled suprema of the Panda sweep: measured <= 7e-14 relative; a tolerance, tighter than
                      # the per-sample bounds allow (|max a - max b| <= max |a - b|, up to 5e-8 of a term's scale)
SAMPLES = 256     # Sobol points per arm and estimate
FIELDS = tuple(f.name for f in fields(ModelErrorTerms))

LEMMA3 = kernels.status()["lemma3"]
needs_core = pytest.mark.skipif(LEMMA3.switched_by == kernels.ENV_VAR
                                or (kernels.EXTENSION is None and not os.environ.get("CI")), reason=LEMMA3.reason)


@pytest.fixture(scope="module")
def arms():
    """Every registered arm of the joint counts the kernel takes (LEMMA3_MIN_NV .. LEMMA3_MAX_NV, 6 .. 7:
    the SO-100's 5 have no M^Lambda, PR2's 8 on its torso take the reference)."""
    return {name: Arm.from_robot(name) for name in sorted(ROBOTS) if 6 <= len(ROBOTS[name].arm_joints) <= 7}


def sweep_set(arm, payload=(0.0, 3.0)):
    """The benchmark sweep's uncertainty: links 10 %, seed 0, the payload 5 cm beyond the EE frame."""
    return UncertainSet(arm, payload, (0.0, 0.0, 0.05), 0.1, seed=0)


def estimates(arm, uset):
    """Every design the sweep offers (coop-pin bounds --estimate), the diagonal one with and without Gamma_hat."""
    return [nominal_estimate(arm), payload_estimate(arm, uset.payload_range, uset.payload_com),
            DiagonalEstimate(0.5, gamma_arm=arm), DiagonalEstimate(0.5)]


def error_bounds(uset, estimate, x):
    """Per sample, the bound on |kernel - reference| of every term, and the term's scale; from the
    reference's models (numpy, independent of the kernel).

    Both sides are backward stable, so each error is c eps times the size of what it is computed
    from, and their difference at most the sum (C_EPS covers both). With k = cond(Lambda),
    X = Lambda^-1 Lambda_hat, b = Lambda^-1 (Gamma_hat - Gamma) and s_G = ||Gamma|| + ||Gamma_hat||:

    - eigenvalues of a symmetric A move by at most ||dA|| (Weyl), dA ~ eps ||A||: inertia_norm
      eps ||Lambda||, estimate_norm eps ||Lambda_hat||, inertia_error eps (||Lambda|| + ||Lambda_hat||);
    - 1 / lambda_min: eps ||Lambda|| / lambda_min^2 = eps k ||Lambda^-1||; cond = lambda_max / lambda_min:
      eps k (1 + k);
    - a solve with Lambda: ||dX|| <= eps (k ||X|| + ||Lambda^-1|| ||Lambda_hat||) (the residual's
      eps ||Lambda_hat|| through Lambda^-1 and the backward error of Lambda through k); a singular
      value or eigenvalue of X, I - X, sym(X) or the congruent L^-1 Lambda_hat L^-T moves by at
      most that: alpha, alpha_radius, sym_deficit;
    - Gamma_hat - Gamma cancels: eps s_G (phi); through Lambda^-1: eps (k ||b|| + ||Lambda^-1|| s_G)
      (inv_phi), and times ||Lambda_hat^1/2|| with the weight's own eps ||b|| (inv_phi_weighted).

    The scale is the term itself, except for sym_deficit, an eigenvalue that changes sign inside
    the sweep's box (its scale: ||X||).
    """
    q, v, m = uset.states(x)
    L, G = uset.true_model(q, v, m)
    Lh, Gh = estimate.inertia(q), estimate.nonlinear(q, v)
    eig = np.linalg.eigvalsh(L)
    nL, nLi, k = eig[:, -1], 1.0 / eig[:, 0], eig[:, -1] / eig[:, 0]
    nLh = np.abs(np.linalg.eigvalsh(Lh)).max(axis=1)
    X = np.linalg.solve(L, Lh)
    nX = np.linalg.norm(X, 2, axis=(1, 2))
    nb = np.linalg.norm(np.linalg.solve(L, (Gh - G)[:, :, None])[:, :, 0], axis=1)
    sG = np.linalg.norm(G, axis=1) + np.linalg.norm(Gh, axis=1)
    solve = k * nX + nLi * nLh
    inv_phi = k * nb + nLi * sG
    bounds = {"inertia_norm": nL, "estimate_norm": nLh, "inertia_error": nL + nLh, "inv_inertia_norm": k * nLi,
              "cond": k * (1.0 + k), "alpha": solve, "alpha_radius": solve, "sym_deficit": solve, "phi": sG,
              "inv_phi": inv_phi, "inv_phi_weighted": np.sqrt(nLh) * (inv_phi + nb)}
    return {f: C_EPS * b for f, b in bounds.items()}, nX


def check_within_bounds(got, ref, bounds, sym_scale):
    """The worst ratio |got - ref| / bound per term (<= 1 passes); asserts that the reference is
    finite and that every bound is below CATCHES of its scale (so that the check can fail)."""
    worst = {}
    for f in FIELDS:
        a, b = getattr(got, f), getattr(ref, f)
        assert np.all(np.isfinite(b)), f"{f}: the reference is not finite"
        scale = sym_scale if f == "sym_deficit" else np.abs(b)
        assert np.all(bounds[f] <= CATCHES * scale), f"{f}: bound {np.max(bounds[f] / scale):.2g} of its scale"
        worst[f] = float(np.max(np.abs(a - b) / bounds[f]))
    return worst


def worst_errors(uset, estimate, x):
    bounds, sym_scale = error_bounds(uset, estimate, x)
    return check_within_bounds(compiled_terms_at(uset, estimate, x), uset.reference_terms(estimate, x), bounds,
                               sym_scale)


def compiled_terms_at(uset, estimate, x):
    q, v, m = uset.states(x)
    t = uset.payload_fraction(m)
    out = compiled_terms(uset.ends[0], None if t is None else uset.ends[1], t, estimate, q, v)
    assert out is not None, "the kernel did not run"
    return out


@needs_core
@pytest.mark.parametrize("payload", [(0.0, 3.0), (0.0, 0.0)], ids=["payload 0-3 kg", "no payload"])
def test_kernel_matches_the_reference_per_sample_on_every_arm_and_estimate(arms, payload):
    """256 Sobol samples of every registered arm (the sweep takes any), every estimate design: each
    term within its backward-error bound (error_bounds)."""
    for name, arm in arms.items():
        uset = sweep_set(arm, payload)
        x = sobol_points(uset.dim, 0, SAMPLES, seed=1)
        for est in estimates(arm, uset):
            worst = worst_errors(uset, est, x)
            assert max(worst.values()) <= 1.0, f"{name}, {est.name}: |kernel - reference| / bound {worst}"


def pinocchio_models(model, q, v):
    """Lambda (crba, upper triangle mirrored) and Gamma = rnea(q, v, 0) of ``model`` per row of q, v."""
    data, zero = model.createData(), np.zeros(model.nv)
    L, G = [], []
    for qk, vk in zip(q, v):
        M = pin.crba(model, data, qk).copy()
        L.append(np.triu(M) + np.triu(M, 1).T)
        G.append(pin.rnea(model, data, qk, vk, zero).copy())
    return np.array(L), np.array(G)


def assert_round_off(got, ref, what):
    """Row by row, ||got - ref|| <= C_EPS ||ref|| (2-norm of matrices, of vectors): round-off of a
    backward stable pass on both sides, and far below the CATCHES a real error would leave."""
    axis = (1, 2) if ref.ndim == 3 else 1
    err = np.linalg.norm(got - ref, 2 if ref.ndim == 3 else None, axis=axis)
    scale = np.linalg.norm(ref, 2 if ref.ndim == 3 else None, axis=axis)
    assert np.all(err <= C_EPS * scale), f"{what}: |kernel - Pinocchio| / bound {np.max(err / (C_EPS * scale)):.3g}"


@needs_core
def test_the_kernels_models_are_pinocchios_crba_and_rnea(arms):
    """The kernel's one kinematic pass and world-frame recursions give Pinocchio's crba and
    rnea(q, v, 0) to round-off: the true model at payload fraction t (the ends' passes interpolated,
    UncertainSet.true_model), the estimate's own model, Gamma_hat of a diagonal design's model,
    and an estimate of other gravity (which gets its own kinematic pass)."""
    core = kernels.EXTENSION
    for name, arm in arms.items():
        uset = sweep_set(arm)
        q, v, m = uset.states(sobol_points(uset.dim, 0, 32, seed=6))
        t, n = uset.payload_fraction(m), arm.nv
        lo, hi = uset.ends[0].model, uset.ends[1].model
        L_ref, G_ref = uset.true_model(q, v, m)
        Lh_ref, Gh_ref = pinocchio_models(arm.model, q, v)
        L, G, Lh, Gh = core.lemma3_models(lo, hi, arm.model, 0.0, arm.model, q, v, t)
        assert_round_off(L.reshape(-1, n, n), L_ref, f"{name}: Lambda")
        assert_round_off(G, G_ref, f"{name}: Gamma")
        assert_round_off(Lh.reshape(-1, n, n), Lh_ref, f"{name}: Lambda_hat")
        assert_round_off(Gh, Gh_ref, f"{name}: Gamma_hat")
        _, _, Lh, Gh = core.lemma3_models(lo, hi, None, 0.5, arm.model, q, v, t)
        assert np.array_equal(Lh.reshape(-1, n, n), np.broadcast_to(0.5 * np.eye(n), (len(q), n, n)))
        assert_round_off(Gh, Gh_ref, f"{name}: Gamma_hat of the diagonal design")
        moon = pin.Model(arm.model)
        moon.gravity.linear = np.array([0.0, 0.0, -1.62])
        _, Gm_ref = pinocchio_models(moon, q, v)
        _, _, _, Gm = core.lemma3_models(lo, hi, moon, 0.0, moon, q, v, t)
        assert_round_off(Gm, Gm_ref, f"{name}: Gamma_hat of a model of other gravity")


def branched_tree() -> pin.Model:
    """Six one-axis joints that are no chain (0-1-2-3, 1-4-5 with 4 prismatic, 0-6), random
    placements, bodies and armature: the kernel's passes follow Pinocchio's parents and supports."""
    rng = np.random.default_rng(7)
    model = pin.Model()
    joints = [(0, pin.JointModelRZ()), (1, pin.JointModelRY()), (2, pin.JointModelRX()), (1, pin.JointModelPZ()),
              (4, pin.JointModelRZ()), (0, pin.JointModelRY())]
    for k, (parent, joint) in enumerate(joints, 1):
        placement = pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-1.0, 1.0, 3)), rng.uniform(-0.3, 0.3, 3))
        j = model.addJoint(parent, joint, placement, f"joint{k}")
        A = rng.uniform(-0.1, 0.1, (3, 3))
        body = pin.Inertia(rng.uniform(0.5, 3.0), rng.uniform(-0.1, 0.1, 3), A @ A.T + 0.01 * np.eye(3))
        model.appendBodyToJoint(j, body, pin.SE3.Identity())
    model.armature = rng.uniform(0.0, 0.1, model.nv)
    return model


@needs_core
def test_the_kernels_passes_follow_a_tree_that_is_no_chain():
    """Lambda and Gamma of a branched tree (a true model and an estimate of other bodies and
    armature) are Pinocchio's crba and rnea(q, v, 0) to round-off, with a sample count that
    leaves the last block of 8 partial."""
    true = branched_tree()
    estimate = pin.Model(true)
    estimate.inertias[3] = pin.Inertia(2.0, np.array([0.05, 0.0, 0.02]), np.diag([0.02, 0.03, 0.01]))
    estimate.armature = 2.0 * true.armature
    rng = np.random.default_rng(8)
    q, v = rng.uniform(-2.0, 2.0, (13, true.nv)), rng.uniform(-2.0, 2.0, (13, true.nv))
    L, G, Lh, Gh = kernels.EXTENSION.lemma3_models(true, None, estimate, 0.0, estimate, q, v, np.zeros(0))
    for got, ref, what in zip((L, G, Lh, Gh), (*pinocchio_models(true, q, v), *pinocchio_models(estimate, q, v)),
                              ("Lambda", "Gamma", "Lambda_hat", "Gamma_hat")):
        assert_round_off(got.reshape(ref.shape), ref, what)


@needs_core
def test_an_error_above_round_off_fails_the_bounds(arms):
    """The check can fail: the kernel's terms moved by 1e-6 of their scale leave every term's bound."""
    uset = sweep_set(arms["panda"])
    x = sobol_points(uset.dim, 0, 64, seed=5)
    est = nominal_estimate(arms["panda"])
    bounds, sym_scale = error_bounds(uset, est, x)
    got, ref = compiled_terms_at(uset, est, x), uset.reference_terms(est, x)
    for f in FIELDS:
        scale = sym_scale if f == "sym_deficit" else np.abs(getattr(ref, f))
        moved = ModelErrorTerms(**{g: getattr(got, g) + (1e-6 * scale if g == f else 0.0) for g in FIELDS})
        assert check_within_bounds(moved, ref, bounds, sym_scale)[f] > 1.0, f


@needs_core
def test_the_sweep_runs_the_kernel_and_the_reference_without_it(arms):
    """Dispatch of UncertainSet.terms: the kernel when built (round-off away from the reference),
    the reference exactly without it and for an estimate the kernel does not know."""
    arm = arms["panda"]
    uset = sweep_set(arm)
    x = sobol_points(uset.dim, 0, 64, seed=2)
    est = nominal_estimate(arm)
    ref, on = uset.reference_terms(est, x), uset.terms(est, x)
    assert all(np.array_equal(getattr(on, f), getattr(compiled_terms_at(uset, est, x), f)) for f in FIELDS)
    bounds, _ = error_bounds(uset, est, x)
    assert 0.0 < np.max(np.abs(on.alpha - ref.alpha) / bounds["alpha"]) <= 1.0
    frozen = FrozenEstimate(arm, 0.5 * (arm.lower + arm.upper))
    assert all(np.array_equal(getattr(uset.terms(frozen, x), f), getattr(uset.reference_terms(frozen, x), f))
               for f in FIELDS), "an estimate the kernel does not know runs on the reference"
    with kernels.reference("lemma3"):
        off = uset.terms(est, x)
    assert all(np.array_equal(getattr(off, f), getattr(ref, f)) for f in FIELDS), "without the kernel: the reference"


@needs_core
def test_threads_give_the_same_terms_bit_for_bit(arms):
    """Every thread has its own Data and model copy: two threads write what one writes."""
    uset = sweep_set(arms["xarm7"])
    x = sobol_points(uset.dim, 0, PARALLEL_MIN_BATCH, seed=3)
    q, v, m = uset.states(x)
    est = payload_estimate(arms["xarm7"], uset.payload_range, uset.payload_com)
    t = uset.payload_fraction(m)
    one = compiled_terms(uset.ends[0], uset.ends[1], t, est, q, v, num_threads=1)
    two = compiled_terms(uset.ends[0], uset.ends[1], t, est, q, v, num_threads=2)
    assert all(np.array_equal(getattr(one, f), getattr(two, f)) for f in FIELDS)


@needs_core
def test_a_samples_terms_do_not_depend_on_its_block_or_instruction_set(arms):
    """The kernel computes 8 samples at a time side by side, one per SIMD lane, in two copies (the
    build's default instruction set and, where the CPU has it, AVX2 without FMA: the same operations
    in the same order). A sample's terms are the same bits whichever block and lane it lands in
    (rows 3.. of a call alone equal those rows of the whole call: every lane shifted, a partial last
    block; a sample alone, the other lanes unfilled; 37 samples on 3 threads, ranges of no multiple of 8)
    and in both copies (``portable=True`` runs the default one), with and without eigenvalues."""
    core = kernels.EXTENSION
    for name, arm in arms.items():
        uset = sweep_set(arm)
        q, v, m = uset.states(sobol_points(uset.dim, 0, 37, seed=4))
        t = uset.payload_fraction(m)
        est = nominal_estimate(arm)
        models = (uset.ends[0].model, uset.ends[1].model, est.arm.model, 0.0, est.arm.model)
        for eig in (True, False):
            whole = kernel_terms(core, models, q, v, t, eig)
            for rows, kw, what in ((slice(3, None), {}, "lanes"), (slice(0, 1), {}, "alone"),
                                   (slice(None), {"threads": 3}, "3 threads"),
                                   (slice(None), {"portable": True}, "portable copy")):
                got = kernel_terms(core, models, q[rows], v[rows], t[rows], eig, **kw)
                assert np.array_equal(got, whole[:, rows], equal_nan=True), f"{name}: {what}"
    assert not core.lemma3_avx2() or (platform.machine() == "x86_64" and " avx2" in cpu_flags()), "AVX2 without AVX2"


def kernel_terms(core, models, q, v, t, eigenvalues, portable=False, threads=1):
    """lemma3_terms' terms (11, B) of `models` (true_lo, true_hi, estimate, c, gamma)."""
    return core.lemma3_terms(*models, np.ascontiguousarray(q), np.ascontiguousarray(v), np.ascontiguousarray(t),
                             threads, eigenvalues, portable).terms


def cpu_flags() -> str:
    """The CPU's flags line of /proc/cpuinfo ('' where there is none)."""
    try:
        return next((line for line in open("/proc/cpuinfo") if line.startswith("flags")), "")
    except OSError:
        return ""


@needs_core
def test_the_gamma_terms_alone_are_the_full_calls_bit_for_bit(arms):
    """eigenvalues=False, what the refinement of a term of GAMMA_TERMS asks (UncertainSet.terms with
    that quantity): those terms are the full call's bit for bit, every other term NaN."""
    arm = arms["panda"]
    uset = sweep_set(arm)
    q, v, m = uset.states(sobol_points(uset.dim, 0, 64, seed=8))
    t = uset.payload_fraction(m)
    for est in estimates(arm, uset):
        full = compiled_terms(uset.ends[0], uset.ends[1], t, est, q, v)
        alone = compiled_terms(uset.ends[0], uset.ends[1], t, est, q, v, eigenvalues=False)
        for f in FIELDS:
            if f in GAMMA_TERMS:
                assert np.array_equal(getattr(alone, f), getattr(full, f)), f"{est.name}: {f}"
            else:
                assert np.isnan(getattr(alone, f)).all(), f"{est.name}: {f} computed without eigenvalues"
    est = nominal_estimate(arm)
    x = sobol_points(uset.dim, 0, 64, seed=8)
    assert np.array_equal(uset.terms(est, x, "phi").phi, uset.terms(est, x).phi)
    assert np.isnan(uset.terms(est, x, "phi").alpha).all() and not np.isnan(uset.terms(est, x, "alpha").alpha).any()


@needs_core
def test_the_kernel_refuses_models_and_arrays_that_disagree(arms):
    """A model of another joint count, V of another shape than Q, or a high end that is not the low
    end with a payload: ValueError before any work;
    a Lambda that is not positive definite (massless links): that sample's status, NaN terms."""
    uset = sweep_set(arms["panda"])
    q, v, m = uset.states(sobol_points(uset.dim, 0, 4, seed=4))
    t, core = uset.payload_fraction(m), kernels.EXTENSION
    for est, V in ((arms["ur5"].model, v), (None, v[:3])):
        with pytest.raises(ValueError):
            core.lemma3_terms(uset.ends[0].model, uset.ends[1].model, est, 1.0, None, q, V, t, 1)
    other_links = UncertainSet(arms["panda"], (0.0, 3.0), (0.0, 0.0, 0.05), 0.1, seed=1).ends[1].model
    with pytest.raises(ValueError, match="true_hi"):   # not true_lo with a payload: links of another draw
        core.lemma3_terms(uset.ends[0].model, other_links, None, 1.0, None, q, v, t, 1)
    massless = pin.Model(uset.ends[0].model)
    for j in range(1, massless.njoints):
        massless.inertias[j] = pin.Inertia.Zero()
    out = core.lemma3_terms(massless, None, None, 1.0, None, q, v, t, 1)
    assert np.all(out.status == core.Lemma3Status.NOT_SPD) and np.isnan(out.terms).all()


@needs_core
def test_sweep_summary_is_the_reference_one(arms):
    """sweep_bounds with the kernel and with the reference: the same failure counts and sampled
    suprema to round-off (the refined ones, below: round-off in the difference gradients can
    send the two paths' many starts to other local maxima of equal height)."""
    arm = arms["panda"]
    uset = sweep_set(arm)
    on = sweep_bounds(uset, nominal_estimate(arm), 4096, chunk=2048, n_starts=1, hops=0)
    with kernels.reference("lemma3"):
        off = sweep_bounds(uset, nominal_estimate(arm), 4096, chunk=2048, n_starts=1, hops=0)
    assert (on.failures.count, on.sym_fail_fraction) == (off.failures.count, off.sym_fail_fraction)
    for name in ("alpha", "phi", "B_M", "inertia_max", "inv_phi", "alpha_radius", "cond", "inertia_error",
                 "sym_deficit", "estimate_norm", "inv_phi_weighted"):
        assert getattr(on, name).sampled == pytest.approx(getattr(off, name).sampled, rel=SUPREMUM_REL), name


@needs_core
def test_converged_refinement_reaches_the_reference_supremum(arms):
    """From the same worst sample, L-BFGS-B run to its certified stop finds the same local supremum of
    alpha and Phi with the kernel as with the reference (to the 1e-8 that its difference gradients allow)."""
    arm = arms["panda"]
    uset, est = sweep_set(arm), nominal_estimate(arm)
    x = sobol_points(uset.dim, 0, 4096, seed=0)
    ref = uset.reference_terms(est, x)
    for name in ("alpha", "phi"):
        k = int(np.argmax(getattr(ref, name)))
        start, value = x[k], float(getattr(ref, name)[k])
        on = local_max(uset, est, name, start, value)
        with kernels.reference("lemma3"):
            off = local_max(uset, est, name, start, value)
        assert on.converged and off.converged, name
        assert on.value > value and on.value == pytest.approx(off.value, rel=1e-8), name
