"""The compiled planner knot (planner_knot.hpp, kernel ``planner_knot``) against the Python terms
of coop_pin.optimal.costs, the reference (itself checked against finite differences and
Crocoddyl's NumDiff in test_optimal.py).

The kernel reads the compiled Gauss solve and derivatives (agreeing with their references to
round-off) and computes every term's residual, Jacobians and Crocoddyl's activations itself, so
agreement is to round-off, except Regularity's d sigma_min / dq: analytic in the kernel, central
differences (step costs.SIGMA_STEP) in the reference. Skips where the extension is missing or
COOP_PIN_REFERENCE switches the kernel off.
"""

import os
from contextlib import nullcontext

import numpy as np
import pinocchio as pin
import pytest

if not os.environ.get("CI"):
    pytest.importorskip("crocoddyl", reason="the planner is an optional extra: pip install 'coop_pin[optimal]'")

import coop_pin  # noqa: E402
from coop_pin import kernels, load_scenario  # noqa: E402
from coop_pin.control.tasks import make_task  # noqa: E402
from coop_pin.dynamics import compiled, stack_for  # noqa: E402
from coop_pin.optimal import ClosedChainActionModel, build_problem  # noqa: E402
from coop_pin.optimal import costs as C  # noqa: E402
from coop_pin.optimal.knot import Knot  # noqa: E402
from coop_pin.optimal.problem import BAUMGARTE, solve  # noqa: E402

TOL = 1e-10          # max |compiled - reference| / max |reference| per array
SIGMA_TOL = 1e-6     # the same where Regularity's derivative enters (the reference's central differences)
FIELDS = ("xout", "Fx", "Fu", "Lx", "Lu", "Lxx", "Lxu", "Luu")

needs_kernel = pytest.mark.skipif(not kernels.compiled("planner_knot"), reason=kernels.status()["planner_knot"].reason)


def random_knot(system, rng):
    """A state near the scenario's closed chain, moving, and torques near the internal-free static ones."""
    nv = sum(a.nv for a in system.arms)
    x = np.r_[np.concatenate(system.q0) + 0.02 * rng.standard_normal(nv), 0.3 * rng.standard_normal(nv)]
    model = ClosedChainActionModel(system, [C.Torque(1.0, np.ones(nv))])
    with coop_pin.reference("planner_knot"):
        u = model.quasiStatic(model.createData(), x) + rng.standard_normal(nv)
    return x, u


def every_term(system, x, rng, boxes_active: bool, terminal: bool = False):
    """Every term of costs.py with random weights and targets; the boxes (joint limits, grasp
    wrenches) around ``x`` active on some components or on none; Regularity's barrier inactive
    (its margin below every sigma_min: its derivative is the reference's central differences)."""
    nv, N = len(x) // 2, system.N
    target = system.object_pose0 * pin.SE3(pin.exp3(rng.normal(0, 0.2, 3)), rng.normal(0, 0.05, 3))
    center, half = (x + rng.uniform(-0.2, 0.2, 2 * nv), 0.1) if boxes_active else (x, 10.0)
    limit = [2.0, 2.0, 2.0, 0.2, 0.2, 0.2] if boxes_active else [1e6] * 6
    terms = [C.ObjectPose(target, 1.5, rng.uniform(0.5, 2, 6)), C.ObjectTwist(rng.normal(0, 0.1, 6), 0.7),
             C.ClosureDrift(3.0, N), C.StateBox(2.0, center - half, center + half),
             C.StateRegularization(0.5, rng.uniform(0.1, 1.0, 2 * nv), x + rng.normal(0, 0.1, 2 * nv)),
             C.Regularity(1.0, 1e-3, N)]
    if not terminal:
        terms += [C.Torque(1e-3, rng.uniform(0.5, 2, nv)), C.InternalWrench(0.3, rng.uniform(0.5, 2, 6), N),
                  C.GraspWrenchBox(0.2, limit, N)]
    return terms


def boxes_active(system, terms, x, u) -> bool:
    """True if both boxes (joint limits, grasp wrenches) have components outside and inside, False
    if no component is outside; anything else fails (the reference's residuals)."""
    k = Knot(system, x, u, BAUMGARTE)
    outside = []
    for term in terms:
        if term.name in ("joint_limits", "grasp_wrench"):
            r, b = term.residual(k), term.activation.bounds
            out = (r <= b.lb) | (r >= b.ub)
            assert not out.all(), f"{term.name}: every component outside"
            outside.append(out.any())
    assert len(set(outside)) == 1, f"one box active, the other not: {outside}"
    return outside[0]


def knot_arrays(model, x, u, reference: bool):
    """cost, xout, Fx, ... of ``model`` at (x, u) after calc and calcDiff, and whether the knot ran compiled."""
    data = model.createData()
    with coop_pin.reference("planner_knot") if reference else nullcontext():
        model.calc(data, x, u)
        cost = data.cost
        model.calcDiff(data, x, u)
    ran_compiled = data.knot is None and data.error is None      # the reference keeps its Knot
    return cost, {f: np.array(getattr(data, f)) for f in FIELDS}, ran_compiled


def assert_agree(model, x, u, what, tol=TOL):
    cost, got, ran_compiled = knot_arrays(model, x, u, reference=False)
    ref_cost, ref, _ = knot_arrays(model, x, u, reference=True)
    assert ran_compiled, f"{what}: the kernel left the knot to the reference"
    assert abs(cost - ref_cost) <= tol * abs(ref_cost), f"{what}: cost {cost} against {ref_cost}"
    for field in FIELDS:
        err, scale = np.abs(got[field] - ref[field]).max(), np.abs(ref[field]).max()
        assert err <= tol * scale or err == 0.0, f"{what}: {field} off by {err:.1e} of {scale:.1e}"


@needs_kernel
@pytest.mark.parametrize("scenario", ["dual_panda_beam", "tri_hetero_plate"])
def test_the_compiled_knot_matches_the_python_terms(scenario):
    """Running knots with every term, the boxes active and not; terminal knots (no dynamics)."""
    system = load_scenario(scenario)
    rng = np.random.default_rng(7)
    for trial in range(2):
        x, u = random_knot(system, rng)
        for active in (False, True):
            terms = every_term(system, x, rng, active)
            assert boxes_active(system, terms, x, u) == active
            model = ClosedChainActionModel(system, terms, BAUMGARTE)
            assert_agree(model, x, u, f"{scenario} state {trial} boxes active {active}")
        terminal = ClosedChainActionModel(system, every_term(system, x, rng, True, terminal=True), BAUMGARTE,
                                          terminal=True)
        assert_agree(terminal, x, None, f"{scenario} terminal state {trial}")


@needs_kernel
@pytest.mark.parametrize("scenario", ["dual_panda_beam", "tri_hetero_plate"])
def test_the_analytic_sigma_min_derivative_matches_the_central_differences(scenario):
    """Regularity's barrier active (margin above every sigma_min): Lx and Lxx carry d sigma / dq."""
    system = load_scenario(scenario)
    x, u = random_knot(system, np.random.default_rng(3))
    model = ClosedChainActionModel(system, [C.Regularity(2.0, 10.0, system.N)], BAUMGARTE)
    assert_agree(model, x, u, f"{scenario} regularity", SIGMA_TOL)
    _, got, _ = knot_arrays(model, x, u, reference=False)
    assert np.abs(got["Lx"]).max() > 1e-3, "the barrier is not active: nothing was compared"


@needs_kernel
def test_a_short_solve_takes_the_same_iterates():
    """A 0.3 s lift (30 knots) solved on the compiled knots and on the Python terms: the knots agree
    to ~1e-16, and box-FDDP's first, long steps amplify that to ~1e-9 (measured 4e-10 after 8
    iterations, stop criterion still ~1e3)."""
    system = load_scenario("dual_panda_beam")
    task = make_task("lift", system.object_pose0, T=0.3)
    solver, report = solve(build_problem(system, task, 0.01), max_iter=8, progress=False)
    with coop_pin.reference("planner_knot"):
        ref_solver, ref_report = solve(build_problem(system, task, 0.01), max_iter=8, progress=False)
    assert report.iterations == ref_report.iterations and report.cost == pytest.approx(ref_report.cost, rel=1e-8)
    for a, b in ((solver.xs, ref_solver.xs), (solver.us, ref_solver.us)):
        a, b = np.array(a), np.array(b)
        assert np.abs(a - b).max() <= 1e-8 * np.abs(b).max()


@needs_kernel
def test_the_knot_checks_its_terms_and_arrays_once():
    system = load_scenario("dual_panda_beam")
    kernel = compiled.kernel_for(system, stack_for(system))
    nv, empty = 14, np.zeros(0)
    with pytest.raises(ValueError, match="names"):
        kernel.knot_costs(["nope"], np.ones(1), [np.ones(nv)], [empty], [empty], [empty], False, 0.0, 0.0, False)
    with pytest.raises(ValueError, match="components"):
        kernel.knot_costs(["torque"], np.ones(1), [np.ones(nv - 1)], [empty], [empty], [empty], False, 0.0, 0.0, False)
    with pytest.raises(ValueError, match="names"):     # a term of u at a terminal knot
        kernel.knot_costs(["torque"], np.ones(1), [np.ones(nv)], [empty], [empty], [empty], True, 0.0, 0.0, False)
    data = ClosedChainActionModel(system, [C.Torque(1.0, np.ones(nv))]).createData()
    arrays = [data.xout, data.Fx, data.Fu, data.Lx, data.Lu, data.Lxx, data.Lxu, data.Luu]
    kernel.knot_buffers(*arrays)
    with pytest.raises(ValueError, match="Fx"):
        kernel.knot_buffers(arrays[0], np.zeros((nv, 2 * nv)), *arrays[2:])      # C-ordered: not Crocoddyl's


@needs_kernel
def test_the_knot_refuses_wrong_sizes_and_turns_a_throwing_solve_into_nan():
    """x, u of other sizes: ValueError naming them; a solve that throws inside the kernel (a
    massless model: Lambda not positive definite) returns NaN, nothing crosses into Crocoddyl."""
    from test_kernel_boundary import kernel_args, massless

    system = load_scenario("dual_panda_beam")
    nv = 14
    model = ClosedChainActionModel(system, [C.Torque(1.0, np.ones(nv))])
    data = model.createData()
    kernel, buffers = data.compiled_knot(model)
    x, u = np.r_[np.concatenate(system.q0), np.zeros(nv)], np.zeros(nv)
    with pytest.raises(ValueError, match="x"):
        kernel.knot(model.knot_costs, buffers, x[:-1], u, False)
    with pytest.raises(ValueError, match="u"):
        kernel.knot(model.knot_costs, buffers, x, u[:-1], True)
    bad = compiled._core.GaussKernel(*kernel_args(system, massless(stack_for(system).model)))
    assert np.isnan(bad.knot(model.knot_costs, bad.knot_buffers(data.xout, data.Fx, data.Fu, data.Lx, data.Lu,
                                                                 data.Lxx, data.Lxu, data.Luu), x, u, True))
