"""The boundary of the compiled extension (``coop_pin.kernels._kernels``): what crosses it and what
it refuses.

Every binding entry point is driven with arrays of wrong shapes, non-finite values, empty
batches, a state the kernel cannot solve (a model with massless links, whose Lambda is not
positive definite: its Cholesky throws inside the kernel, on worker threads too) and an exactly
singular pose; the process must survive each with a typed Python error naming the argument
(``ValueError``, or eigenpy's ``TypeError`` for an array it cannot convert), or with a per-row
status that Python turns into the reference's error. Results are named records whose field
names are the Python records' (``_kernels.LEMMA3_TERMS`` those of ``ModelErrorTerms``).

Without a built extension these tests skip (test_compiled.py fails under CI instead).
"""

from dataclasses import fields

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import kernels
from coop_pin.control.position_impedance import FEEDFORWARDS
from coop_pin.dynamics import (
    compiled,
    constrained_dynamics,
    dynamics_derivatives_batch,
    gauss_batch,
    gauss_dynamics,
    stack_for,
)
from coop_pin.model.errors import SingularPoseError
from coop_pin.robust.model_errors import ModelErrorTerms
from coop_pin.sim.simulator import Simulator
from interleaved import in_two_threads

needs_core = pytest.mark.skipif(not all(map(kernels.compiled, kernels.KERNELS)),   # not built, or COOP_PIN_REFERENCE
                                reason=kernels.UNAVAILABLE_REASON or "switched to the reference")
core = kernels.EXTENSION
PANDA_SINGULAR = np.zeros(7)          # rad: the Panda's elbow stretched out, J of rank 5
PANDA_Q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])   # rad, away from singular poses


@pytest.fixture(scope="module")
def system(systems):
    return systems["dual_panda_beam"]


def kernel_args(system, model=None):
    """The arguments ``kernel_for`` makes a GaussKernel of, with ``model`` for the stacked model."""
    stack = stack_for(system)
    return [stack.model if model is None else model, list(stack.ee_frames), int(stack.object_frame), list(stack.nv),
            np.vstack([g.homogeneous for g in system.grasps]), float(system.object.mass),
            np.asarray(system.object.inertia, float), np.asarray(system.gravity, float),
            np.asarray(stack.singular_tol, float)]


def massless(model):
    """A copy of ``model`` whose bodies have no inertia: Lambda = 0, not positive definite."""
    out = pin.Model(model)
    for j in range(1, out.njoints):
        out.inertias[j] = pin.Inertia.Zero()
    return out


def state(system):
    Q = np.concatenate(system.q0)
    return Q, np.zeros_like(Q), np.zeros_like(Q)


def refuses(fn, args, *names):
    """``fn(*args)`` raises ValueError whose message names every one of ``names`` (argument, shapes)."""
    with pytest.raises(ValueError) as err:
        fn(*args)
    for name in names:
        assert name in str(err.value), f"{name!r} not named in: {err.value}"


# ---------------------------------------------------------------- names come from the extension

@needs_core
def test_lemma3_column_names_are_the_record_fields():
    assert core.LEMMA3_TERMS == tuple(f.name for f in fields(ModelErrorTerms))


@needs_core
def test_feedforward_modes_are_the_controller_modes():
    assert tuple(core.FeedForward.names) == FEEDFORWARDS
    assert [int(core.FeedForward.names[m]) for m in FEEDFORWARDS] == [0, 1, 2]


@needs_core
def test_gauss_results_are_named_records(system):
    kernel = core.GaussKernel(*kernel_args(system))
    out = kernel.solve(*state(system), 0.0, 0.0, False, None)
    assert isinstance(out, core.GaussSolution) and out.status == 0
    ref = gauss_dynamics(system, *state(system))
    assert np.allclose(out.h, ref.wrenches, rtol=1e-12, atol=1e-9)
    batch = kernel.solve_batch(*(x[None] for x in state(system)), 0.0, 0.0, False, np.empty((0, 6)), 1)
    assert isinstance(batch, core.BatchSolution) and np.array_equal(batch.h.reshape(2, 6), out.h)


# ---------------------------------------------------------------- wrong shapes name the argument

@needs_core
def test_gauss_kernel_constructor_checks_every_size(system):
    good = kernel_args(system)
    n_frames = good[0].nframes
    for index, bad, names in ((1, [], ("ee_frames",)), (1, good[1] + [1], ("nv",)),
                              (1, [good[1][0], n_frames], ("ee_frames[i]", str(n_frames))),
                              (2, -1, ("object_frame",)), (3, [7, 6], ("nv", "sums to 13", "14")),
                              (4, good[4][:4], ("grasps", "(4, 4)", "(8, 4)")), (6, np.eye(4), ("inertia",)),
                              (7, np.zeros(2), ("gravity", "(2,)", "(3,)")), (8, np.ones(3), ("singular_tol",))):
        args = list(good)
        args[index] = bad
        refuses(core.GaussKernel, args, "GaussKernel", *names)


@needs_core
def test_gauss_kernel_calls_check_every_size(system):
    kernel = core.GaussKernel(*kernel_args(system))
    settings = compiled.step_settings(False, False, 1e-10, 10, None)
    Q, V, T = state(system)
    for k, name in enumerate(("q", "v", "tau")):
        args = [Q, V, T]
        args[k] = args[k][:13]
        refuses(kernel.solve, (*args, 0.0, 0.0, False, None), "GaussKernel.solve", name, "(13,)", "(14,)")
        refuses(kernel.step, (*args, 1e-3, settings, None), "GaussKernel.step", name, "(13,)", "(14,)")
    refuses(kernel.solve, (Q, V, T, 0.0, 0.0, False, np.zeros(5)), "object_wrench", "(5,)", "(6,)")
    refuses(kernel.step, (Q, V, T, 0.0, settings, None), "dt")
    per_arm = [list(np.split(x, 2)) for x in (Q, V, T)]
    per_arm[0][1] = per_arm[0][1][:6]              # not exactly the arms' sizes: None, the caller checks
    assert kernel.solve_arms(*per_arm, 0.0, 0.0, False, None) is None
    assert kernel.step_arms(*per_arm, 1e-3, settings, None) is None
    assert kernel.derivatives_arms(*per_arm, 0.0, 0.0, False, None) is None
    per_arm[0][1] = np.full(7, np.nan)             # not finite: None too
    assert kernel.derivatives_arms(*per_arm, 0.0, 0.0, False, None) is None
    B = np.tile(Q, (3, 1))
    for k, name in enumerate(("Q", "V", "T")):
        args = [B, B, B]
        args[k] = B[:, :13] if k == 0 else B[:2]
        refuses(kernel.solve_batch, (*args, 0.0, 0.0, False, np.empty((0, 6)), 1), "solve_batch", name)
    refuses(kernel.solve_batch, (B, B, B, 0.0, 0.0, False, np.zeros((2, 6)), 1), "W", "(2, 6)", "(3, 6)")
    refuses(kernel.solve_batch, (B, B, B, 0.0, 0.0, False, np.empty((0, 6)), 0), "threads")


@needs_core
def test_a_wrong_dtype_or_rank_is_a_type_error(system):
    kernel = core.GaussKernel(*kernel_args(system))
    Q, V, T = state(system)
    for bad in (np.array(["a"] * 14), np.zeros((2, 14))):
        with pytest.raises(TypeError):
            kernel.solve(bad, V, T, 0.0, 0.0, False, None)


@needs_core
def test_lemma3_terms_checks_every_size(panda):
    model, q = panda.model, np.tile(PANDA_Q, (4, 1))
    for args, name in (((model, None, None, 1.0, None, q[:, :6], q[:, :6], np.zeros(0), 1), "Q"),
                       ((model, None, None, 1.0, None, q, q[:3], np.zeros(0), 1), "V"),
                       ((model, model, None, 1.0, None, q, q, np.zeros(3), 1), "t"),
                       ((model, None, None, 1.0, None, q, q, np.zeros(0), 0), "threads"),
                       ((pin.buildSampleModelHumanoidRandom(), None, None, 1.0, None, q, q, np.zeros(0), 1),
                        "true_lo")):
        refuses(core.lemma3_terms, args, "lemma3_terms", name)
    for name, pos in (("true_hi", 1), ("estimate", 2), ("gamma", 4)):
        args = [model, None, None, 1.0, None, q, q, np.zeros(4), 1]
        args[pos] = pin.buildSampleModelManipulator()           # 6 joints, not the Panda's 7
        refuses(core.lemma3_terms, args, name)


@needs_core
def test_lemma3_refuses_joints_its_passes_do_not_take():
    """A joint other than a revolute or prismatic one (here a ZYX spherical one, nq = nv = 3, with a
    joint bias the passes do not carry): ValueError naming it, before any work."""
    model = pin.Model()
    parent = model.addJoint(0, pin.JointModelSphericalZYX(), pin.SE3.Identity(), "wrist")
    for k in range(4):
        parent = model.addJoint(parent, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.1])), f"j{k}")
    for j in range(1, model.njoints):
        model.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
    q = np.zeros((2, 7))
    refuses(core.lemma3_terms, (model, None, None, 1.0, None, q, q, np.zeros(0), 1), "JointModelSphericalZYX")


@needs_core
def test_lemma3_models_and_floor_check_their_arrays(panda):
    """lemma3_models takes lemma3_terms' checks (its own name in the message); lemma3_floor checks Q and V."""
    model, q = panda.model, np.tile(PANDA_Q, (4, 1))
    for args, name in (((model, None, None, 1.0, None, q[:, :6], q[:, :6], np.zeros(0)), "Q"),
                       ((model, None, None, 1.0, None, q, q[:3], np.zeros(0)), "V"),
                       ((model, model, None, 1.0, None, q, q, np.zeros(3)), "t")):
        refuses(core.lemma3_models, args, "lemma3_models", name)
    for args, name in (((model, q[:, :6], q[:, :6]), "Q"), ((model, q, q[:3]), "V"),
                       ((model, np.where(q > 0, np.nan, q), q), "Q")):
        refuses(core.lemma3_floor, args, "lemma3_floor", name)


@needs_core
def test_controller_kernels_check_every_size(panda):
    model, ee, nv = panda.model, int(panda.ee_id), panda.nv
    refuses(core.ArmKernel, (model, model.nframes), "ArmKernel", "ee_frame")
    arm = core.ArmKernel(model, ee)
    refuses(arm.terms, (np.zeros(6), np.zeros(nv)), "ArmKernel.terms", "q", "(6,)", "(7,)")
    refuses(arm.terms, (np.zeros(nv), np.zeros(8)), "ArmKernel.terms", "v", "(8,)", "(7,)")
    good = [model, ee, model, True, np.eye(6), np.eye(6), np.ones(7), core.FeedForward.motion, False, True]
    for index, bad, name in ((1, -1, "ee_frame"), (2, pin.buildSampleModelManipulator(), "model"),
                             (4, np.eye(5), "M_inv"), (5, np.eye(6)[:3], "D"), (6, np.ones(6), "scalars")):
        args = list(good)
        args[index] = bad
        refuses(core.PositionImpedanceKernel, args, "PositionImpedanceKernel", name)
    with pytest.raises(TypeError):                                 # a mode is a FeedForward, not an int
        core.PositionImpedanceKernel(*good[:7], 0, False, True)
    period = core.PositionImpedanceKernel(*good)
    args = dict(q=PANDA_Q, v=np.zeros(nv), h=np.zeros(6), wMdes=pin.SE3.Identity(), twist_d=np.zeros(6),
                acc_d=np.zeros(6), h_d=np.zeros(6), q_cmd=PANDA_Q, v_cmd=np.zeros(nv), rest=PANDA_Q)
    for name in ("q", "v", "h", "twist_d", "acc_d", "h_d", "q_cmd", "v_cmd", "rest"):
        bad = dict(args, **{name: args[name][:-1]})
        refuses(period.period, bad.values(), "PositionImpedanceKernel.period", name)
    assert isinstance(period.period(*args.values()), core.ImpedancePeriod)


@needs_core
def test_coordinator_kernel_checks_every_size():
    N = 2
    good = dict(mass=1.0, inertia=np.eye(3), gravity=np.array([0, 0, -9.81]), o_r=np.zeros((N, 3)),
                o_R=np.tile(np.eye(3), (N, 1)), offsets=np.zeros((N, 3)), pinv_o=np.zeros((6 * N, 6)),
                h_int_o=np.zeros((0, 6)))
    for name, bad in (("inertia", np.eye(2)), ("gravity", np.zeros(2)), ("o_r", np.zeros((N, 2))),
                      ("o_R", np.eye(3)), ("offsets", np.zeros((3, 3))), ("pinv_o", np.zeros((6, 6))),
                      ("h_int_o", np.zeros((3, 6)))):
        refuses(core.CoordinatorKernel, dict(good, **{name: bad}).values(), "CoordinatorKernel", name)
    kernel = core.CoordinatorKernel(*good.values())
    refuses(kernel.setpoints, (pin.SE3.Identity(), np.zeros(5), np.zeros(6)), "twist_o", "(5,)")
    refuses(kernel.setpoints, (pin.SE3.Identity(), np.zeros(6), np.zeros(7)), "acc_o", "(7,)")
    out = kernel.setpoints(pin.SE3.Identity(), np.zeros(6), np.zeros(6))
    assert isinstance(out, core.CoordinatorSetpoints) and out.wrenches.shape == (N, 6)


# ---------------------------------------------------------------- values it cannot solve with

@needs_core
def test_non_finite_inputs_of_the_solvers_are_refused(system, panda):
    kernel = core.GaussKernel(*kernel_args(system))
    Q, V, T = state(system)
    bad = Q.copy()
    bad[3] = np.nan
    refuses(kernel.solve, (Q, bad, T, 0.0, 0.0, False, None), "v", "non-finite")
    refuses(kernel.solve, (Q, V, T, 0.0, 0.0, False, np.full(6, np.inf)), "object_wrench", "non-finite")
    refuses(kernel.solve_batch, (bad[None], V[None], T[None], 0.0, 0.0, False, np.empty((0, 6)), 1), "Q")
    q = np.tile(PANDA_Q, (2, 1))
    q[1, 0] = np.nan
    refuses(core.lemma3_terms, (panda.model, None, None, 1.0, None, q, 0 * q, np.zeros(0), 1), "Q")


@needs_core
def test_controller_kernels_propagate_nan_as_their_reference_does(panda):
    """The controllers' Python code returns NaN for a NaN measurement (no check there): so do their kernels."""
    q = PANDA_Q.copy()
    q[2] = np.nan
    out = core.ArmKernel(panda.model, int(panda.ee_id)).terms(q, np.zeros(panda.nv))
    assert np.isnan(out.Lambda).any() and np.isnan(panda.joint_inertia(q)).any()


@needs_core
def test_empty_batches_give_empty_results(system, panda):
    kernel = core.GaussKernel(*kernel_args(system))
    E = np.zeros((0, 14))
    out = kernel.solve_batch(E, E, E, 0.0, 0.0, False, np.empty((0, 6)), 2)
    assert out.ddq.shape == (0, 14) and out.h.shape == (0, 12) and out.status.shape == (0,)
    got = gauss_batch(system, E, E, E, threads=2)
    assert got.wrenches.shape == (0, 2, 6)
    terms = core.lemma3_terms(panda.model, None, None, 1.0, None, np.zeros((0, 7)), np.zeros((0, 7)), np.zeros(0), 2)
    assert terms.terms.shape == (len(core.LEMMA3_TERMS), 0) and terms.status.shape == (0,)


@needs_core
def test_a_batch_of_one_state_keeps_its_axis(system, panda):
    """B = 1: every batched result is (1, ...), as the reference's (eigenpy would make a one-row
    matrix a 1-D array)."""
    q = np.concatenate(system.q0)[None]
    z = np.zeros_like(q)
    with kernels.reference("gauss_batch", "derivatives_batch"):
        refs = gauss_batch(system, q, z, z), dynamics_derivatives_batch(system, q, z, z)
    for got, ref in zip((gauss_batch(system, q, z, z), dynamics_derivatives_batch(system, q, z, z)), refs):
        assert [np.shape(getattr(got, f.name)) for f in fields(got)] == [np.shape(getattr(ref, f.name))
                                                                          for f in fields(ref)]
    one = core.lemma3_terms(panda.model, None, None, 1.0, None, PANDA_Q[None], 0 * PANDA_Q[None], np.zeros(0), 1)
    assert one.terms.shape == (len(core.LEMMA3_TERMS), 1)
    assert all(a.shape[0] == 1 and a.ndim == 2 for a in core.lemma3_models(panda.model, None, panda.model, 0.0,
                                                                          panda.model, PANDA_Q[None],
                                                                          0 * PANDA_Q[None], np.zeros(0)))


@needs_core
def test_a_solve_that_throws_is_a_status_on_every_thread(system):
    """Massless links: Lambda = 0, whose Cholesky throws inside the kernel. The single solve and
    step report KERNEL_FAILED, every row of a threaded batch too (an exception leaving a worker
    thread would call std::terminate), and Python raises LinAlgError."""
    kernel = core.GaussKernel(*kernel_args(system, massless(stack_for(system).model)))
    Q, V, T = state(system)
    out = kernel.solve(Q, V, T, 0.0, 0.0, False, None)
    assert out.status == core.GaussStatus.KERNEL_FAILED and out.ddq is None
    assert "positive definite" in kernel.last_error
    with pytest.raises(np.linalg.LinAlgError):
        compiled._result(system, stack_for(system), kernel, out, False, None)
    step = kernel.step(Q, V, T, 1e-3, compiled.step_settings(True, True, 1e-10, 10, None), None)
    assert step.status == core.GaussStatus.KERNEL_FAILED and step.q is None
    B = np.tile(Q, (8, 1))
    batch = kernel.solve_batch(B, 0 * B, 0 * B, 0.0, 0.0, False, np.empty((0, 6)), 4)
    assert np.all(batch.status == core.GaussStatus.KERNEL_FAILED)


@needs_core
def test_a_lemma3_sample_without_positive_definite_lambda_is_a_status(panda):
    """Per-sample status on worker threads (``compiled_terms`` then hands over to the reference)."""
    q = np.tile(PANDA_Q, (6, 1))
    out = core.lemma3_terms(massless(panda.model), None, None, 1.0, None, q, 0 * q, np.zeros(0), 3)
    assert np.all(out.status == core.Lemma3Status.NOT_SPD) and np.isnan(out.terms).all()


@needs_core
def test_an_exactly_singular_pose_raises_without_check_regular(system):
    """At the Panda's q = 0, C_1 = J_1 Lambda_1^-1 J_1^T is singular: the reference raises
    LinAlgError under ``check_regular=False``, and so does the kernel path (single, batch,
    Simulator step), instead of returning a solution of a round-off inverse."""
    q = [PANDA_SINGULAR, system.q0[1]]
    z = [np.zeros(7), np.zeros(7)]
    Q, Z = np.concatenate(q), np.zeros(14)
    with pytest.raises(np.linalg.LinAlgError):
        gauss_dynamics(system, Q, Z, Z, check_regular=False)
    with pytest.raises(np.linalg.LinAlgError):
        constrained_dynamics(system, q, z, z, method="gauss", check_regular=False)
    with pytest.raises(np.linalg.LinAlgError):
        gauss_batch(system, Q[None], Z[None], Z[None], threads=2, check_regular=False)
    with pytest.raises(np.linalg.LinAlgError):
        Simulator(system, method="gauss", project=False, check_regular=False).step(q, z, z, 1e-3)
    with pytest.raises(SingularPoseError):
        constrained_dynamics(system, q, z, z, method="gauss")


# ---------------------------------------------------------------- two threads

@needs_core
def test_two_threads_with_good_and_bad_calls_get_the_sequential_results(system):
    """One thread solves good states (single and batched on two workers), the other throws bad
    sizes, NaN and unsolvable batches at its own kernels; neither disturbs the other."""
    rng = np.random.default_rng(3)
    Q, _, _ = state(system)
    states = [np.tile(Q, (40, 1)) + 0.02 * rng.normal(size=(40, 14)) for _ in range(2)]
    bad_kernel = core.GaussKernel(*kernel_args(system, massless(stack_for(system).model)))

    def good(X):
        return [gauss_batch(system, X, 0 * X, 0 * X, threads=2).wrenches] + [
            constrained_dynamics(system, np.split(x, 2), [np.zeros(7)] * 2, [np.zeros(7)] * 2).wrenches for x in X]

    def bad(X):
        kernel, errors = compiled.kernel_for(system, stack_for(system)), 0
        for x in X:
            for fn, args in ((kernel.solve, (x[:13], x, x, 0.0, 0.0, False, None)),
                             (bad_kernel.solve_batch, (X, 0 * X, np.full_like(X, np.nan), 0.0, 0.0, False,
                                                       np.empty((0, 6)), 2))):
                with pytest.raises(ValueError):
                    fn(*args)
                errors += 1
            assert bad_kernel.solve_batch(X, 0 * X, 0 * X, 0.0, 0.0, False, np.empty((0, 6)), 2).status.all()
        return errors

    expected = good(states[0])
    got = in_two_threads(lambda job: job[0](job[1]), [(good, states[0]), (bad, states[1])])
    assert got[1] == 2 * len(states[1])
    assert all(np.array_equal(a, b) for a, b in zip(got[0], expected)), "the good thread's results changed"
