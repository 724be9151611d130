"""The compiled Lemma 3 kernel (``coop_pin.kernels._kernels.lemma3_terms``) against its Python reference.

The oracle is :meth:`UncertainSet.reference_terms`: the true and estimated models of
robust/uncertain_models.py (Pinocchio's crba and rnea per sample) and the terms of
:func:`coop_pin.robust.model_errors.error_terms` (numpy's LAPACK solve, SVD and eigvalsh), itself
checked in test_robust_terms.py. The kernel computes the same models with the same Pinocchio
calls, but its linear algebra is Eigen's (Cholesky solves; norms from the symmetric eigensolver,
``||E|| = sqrt(lambda_max(E^T E))``), so agreement is to round-off, not bit for bit.

Without a built extension these tests skip, except under CI (``CI`` set), where README's install
command must have compiled it (tests/test_compiled.py checks that), and they then fail; with
``COOP_PIN_REFERENCE`` naming ``lemma3`` they skip.
"""

import os
from dataclasses import fields

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import kernels
from coop_pin.model.arm import Arm
from coop_pin.model.robots import ROBOTS
from coop_pin.robust import nominal_estimate
from coop_pin.robust.compiled_terms import compiled_terms
from coop_pin.robust.model_errors import ModelErrorTerms
from coop_pin.robust.sweep import UncertainSet, local_max, sobol_points, sweep_bounds
from coop_pin.robust.uncertain_models import PARALLEL_MIN_BATCH, DiagonalEstimate, FrozenEstimate, payload_estimate

TOL = 1e-12       # per sample: |kernel - reference| / |reference| (sym_deficit: / ||sym(Lambda^-1 Lambda_hat)||)
SAMPLES = 256     # Sobol points per arm and estimate
FIELDS = tuple(f.name for f in fields(ModelErrorTerms))

LEMMA3 = kernels.status()["lemma3"]
needs_core = pytest.mark.skipif(LEMMA3.switched_by == kernels.ENV_VAR
                                or (kernels.EXTENSION is None and not os.environ.get("CI")), reason=LEMMA3.reason)


@pytest.fixture(scope="module")
def arms():
    return {name: Arm.from_robot(name) for name in sorted(ROBOTS)}


def sweep_set(arm, payload=(0.0, 3.0)):
    """The benchmark sweep's uncertainty: links 10 %, seed 0, the payload 5 cm beyond the EE frame."""
    return UncertainSet(arm, payload, (0.0, 0.0, 0.05), 0.1, seed=0)


def estimates(arm, uset):
    """Every design the sweep offers (coop-pin bounds --estimate), the diagonal one with and without Gamma_hat."""
    return [nominal_estimate(arm), payload_estimate(arm, uset.payload_range, uset.payload_com),
            DiagonalEstimate(0.5, gamma_arm=arm), DiagonalEstimate(0.5)]


def sym_scale(uset, estimate, x):
    """||sym(Lambda^-1 Lambda_hat)|| per sample from the reference's models: the scale of sym_deficit's
    round-off (an eigenvalue that changes sign inside the sweep's box, so its own size can be ~0)."""
    q, v, m = uset.states(x)
    L, _ = uset.true_model(q, v, m)
    LinvLh = np.linalg.solve(L, estimate.inertia(q))
    return np.abs(np.linalg.eigvalsh(0.5 * (LinvLh + np.swapaxes(LinvLh, 1, 2)))).max(axis=1)


def worst_errors(uset, estimate, x):
    got, ref = compiled_terms_at(uset, estimate, x), uset.reference_terms(estimate, x)
    worst = {}
    for f in FIELDS:
        a, b = getattr(got, f), getattr(ref, f)
        scale = sym_scale(uset, estimate, x) if f == "sym_deficit" else np.abs(b)
        assert np.all(np.isfinite(b)), f"{f}: the reference is not finite"
        worst[f] = float(np.max(np.abs(a - b) / scale))
    return worst


def compiled_terms_at(uset, estimate, x):
    q, v, m = uset.states(x)
    t = uset.payload_fraction(m)
    out = compiled_terms(uset.ends[0], None if t is None else uset.ends[1], t, estimate, q, v)
    assert out is not None, "the kernel did not run"
    return out


@needs_core
@pytest.mark.parametrize("payload", [(0.0, 3.0), (0.0, 0.0)], ids=["payload 0-3 kg", "no payload"])
def test_kernel_matches_the_reference_per_sample_on_every_arm_and_estimate(arms, payload):
    """256 Sobol samples of every registered arm (the sweep takes any), every estimate design."""
    for name, arm in arms.items():
        uset = sweep_set(arm, payload)
        x = sobol_points(uset.dim, 0, SAMPLES, seed=1)
        for est in estimates(arm, uset):
            worst = worst_errors(uset, est, x)
            assert max(worst.values()) <= TOL, f"{name}, {est.name}: kernel vs reference {worst}"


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
    assert 0.0 < np.max(np.abs(on.alpha - ref.alpha) / ref.alpha) <= TOL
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
def test_the_kernel_refuses_models_and_arrays_that_disagree(arms):
    """A model of another joint count, or V of another shape than Q: ValueError before any work;
    a Lambda that is not positive definite (massless links): that sample's status, NaN terms."""
    uset = sweep_set(arms["panda"])
    q, v, m = uset.states(sobol_points(uset.dim, 0, 4, seed=4))
    t, core = uset.payload_fraction(m), kernels.EXTENSION
    for est, V in ((arms["ur5"].model, v), (None, v[:3])):
        with pytest.raises(ValueError):
            core.lemma3_terms(uset.ends[0].model, uset.ends[1].model, est, 1.0, None, q, V, t, 1)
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
        assert getattr(on, name).sampled == pytest.approx(getattr(off, name).sampled, rel=TOL), name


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
