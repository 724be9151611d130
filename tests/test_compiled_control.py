"""The compiled controller and coordinator kernels against their Python reference.

``_kernels.ArmKernel.terms`` (task-space tracking's per-period terms) against :class:`Arm`'s
``ee_state``, ``joint_inertia``, ``nonlinear_effects``, which test_arm.py checks against finite
differences; it makes the same Pinocchio calls, so agreement is to round-off. Then the
controllers: position-based impedance in one kernel call per period
(``_kernels.PositionImpedanceKernel``) against its Python code, task tracking on either terms, give
the same torques and commanded state period after period; the coordinator
(``_kernels.CoordinatorKernel``) the same setpoints; and the whole closed loop the same run.

Without a built extension, or with ``COOP_PIN_REFERENCE`` naming their kernels, these tests skip
(test_compiled.py fails under CI instead).
"""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin import kernels
from coop_pin.control import ArmMeasurement, ArmSetpoint, ObjectCoordinator
from coop_pin.control.coordination import squeeze_command
from coop_pin.control.feedback_linearization import JointGains
from coop_pin.control.position_impedance import PositionBasedImpedance
from coop_pin.control.task_run import LoopSettings, run_task
from coop_pin.control.task_space_tracking import TaskSpaceTracking
from coop_pin.control.tasks import make_task
from coop_pin.dynamics import compiled
from coop_pin.model.impedance_params import ImpedanceParams
from coop_pin.model.perturbation import perturbed_arm
from interleaved import in_two_threads

TOL = 1e-12        # max |x_compiled - x_python| / max |x_python|, per quantity
STATES = 200       # random states per arm of every shipped scenario
PERIODS = 200      # control periods of each controller comparison

CONTROL_KERNELS = ("arm_terms", "position_impedance", "coordinator")
needs_core = pytest.mark.skipif(not all(map(kernels.compiled, CONTROL_KERNELS)),   # not built, or COOP_PIN_REFERENCE
                                reason="; ".join(f"{k}: {kernels.status()[k].reason}" for k in CONTROL_KERNELS))
KERNEL_OF = {"tracking": "arm_terms", "position": "position_impedance"}


def rel(a, b):
    return np.abs(np.asarray(a) - np.asarray(b)).max() / max(np.abs(b).max(), 1e-300)


def random_state(arm, rng):
    """q uniform within the joint limits, v, a normal (scale 1 rad/s, 5 rad/s^2), h (scale 20 N, N m)."""
    q = rng.uniform(arm.lower, arm.upper)
    return q, rng.normal(size=arm.nv), rng.normal(scale=5.0, size=arm.nv), rng.normal(scale=20.0, size=6)


def shipped_arms(systems):
    return [(f"{name}[{i}]", arm) for name, system in sorted(systems.items()) for i, arm in enumerate(system.arms)]


def worst_errors(arm, kernel, rng) -> dict:
    """Largest relative error of each output of ``kernel.terms`` over ``STATES`` random states."""
    worst = {}
    for _ in range(STATES):
        q, v, _, _ = random_state(arm, rng)
        out = kernel.terms(q, v)
        pose, J, bias, Lam, Gam = out.wMee, out.J, out.Jdot_v, out.Lambda, out.Gamma
        ref_pose, ref_J, ref_bias = arm.ee_state(q, v, np.zeros(arm.nv))
        got = {"pose": (pose.homogeneous, ref_pose.homogeneous), "J": (J, ref_J), "bias": (bias, ref_bias),
               "Lambda": (Lam, arm.joint_inertia(q)), "Gamma": (Gam, arm.nonlinear_effects(q, v))}
        for key, (x, ref) in got.items():
            worst[key] = max(worst.get(key, 0.0), rel(x, ref))
    return worst


@needs_core
def test_arm_kernel_matches_the_arm_methods_on_every_shipped_arm(systems):
    """``STATES`` random states of every arm of every shipped scenario (7- and 6-DoF, rotated bases)."""
    for seed, (name, arm) in enumerate(shipped_arms(systems)):
        worst = worst_errors(arm, compiled.arm_kernel(arm), np.random.default_rng(seed))
        assert max(worst.values()) <= TOL, f"{name}: compiled arm terms off the reference, {worst}"


@needs_core
def test_arm_kernel_owns_a_copy_of_the_model(panda):
    """Editing the arm's model afterwards changes nothing in a kernel already made (a copy)."""
    arm = panda.derived()
    kernel = compiled.arm_kernel(arm)
    q, v, _, _ = random_state(arm, np.random.default_rng(1))
    before = kernel.terms(q, v).Lambda
    arm.model.inertias[3] = pin.Inertia(2.0 * arm.model.inertias[3].mass, arm.model.inertias[3].lever,
                                        arm.model.inertias[3].inertia)
    assert np.array_equal(kernel.terms(q, v).Lambda, before)
    assert rel(compiled.arm_kernel(arm).terms(q, v).Lambda, before) > 1e-6, "a new kernel sees the edited model"


@needs_core
def test_arm_kernels_in_two_threads_share_nothing(panda):
    """Two kernels (two controllers) evaluated concurrently give what each gives alone."""
    rng = np.random.default_rng(2)
    inputs = [[random_state(panda, rng) for _ in range(50)] for _ in range(2)]
    two = [compiled.arm_kernel(panda), compiled.arm_kernel(panda)]

    def evaluate(k):
        return [(out.Lambda, out.Gamma) for out in (two[k].terms(*x[:2]) for x in inputs[k])]

    alone = [evaluate(0), evaluate(1)]
    both = in_two_threads(evaluate, [0, 1])
    for k in range(2):
        for (L1, G1), (L2, G2) in zip(both[k], alone[k]):
            assert np.array_equal(L1, L2) and np.array_equal(G1, G2), "the kernels interfered"


def controller_pair(kind, arm, q0, model=None, **kwargs):
    """The same controller twice, reset at ``q0``: compiled, and reset under
    ``coop_pin.reference(kernel)`` (so it runs the Python reference)."""
    if kind == "tracking":
        pair = [TaskSpaceTracking(arm.derived(), **kwargs) for _ in range(2)]
    else:
        pair = [PositionBasedImpedance(arm.derived(), ImpedanceParams(), JointGains.critically_damped(1e3), 1e-3,
                                       model=model, **kwargs) for _ in range(2)]
    pair[0].reset(q0, np.zeros(arm.nv))
    with kernels.reference(KERNEL_OF[kind]):
        pair[1].reset(q0, np.zeros(arm.nv))
    return pair


def controller_error(kind, arm, q0, options, rng) -> float:
    """Largest relative difference of the compiled and the reference controller over ``PERIODS``
    periods with random measurements and setpoints near the pose at ``q0``: torques and (position-
    based impedance) the commanded joint state."""
    options = dict(options)
    if options.get("model") == "perturbed":
        options["model"] = perturbed_arm(arm, mass_scale=1.2, payload_mass=0.5)
    pair = controller_pair(kind, arm, q0, **options)
    assert pair[0]._kernel is not None and pair[1]._kernel is None, "not one compiled, one reference"
    wMee0, worst = arm.ee_pose(q0), 0.0
    for k in range(PERIODS):
        meas = ArmMeasurement(k * 1e-3, q0 + rng.normal(scale=0.02, size=arm.nv), rng.normal(scale=0.3, size=arm.nv),
                              rng.normal(scale=10.0, size=6))
        sp = ArmSetpoint(wMee0 * pin.exp6(rng.normal(scale=0.01, size=6)), rng.normal(scale=0.1, size=6),
                         rng.normal(scale=0.5, size=6), rng.normal(scale=10.0, size=6))
        tau = [c(meas, sp) for c in pair]
        worst = max(worst, rel(tau[0], tau[1]))
        if kind == "position":
            worst = max(worst, rel(pair[0].q_cmd, pair[1].q_cmd), rel(pair[0].v_cmd, pair[1].v_cmd),
                        rel(pair[0].a_cmd, pair[1].a_cmd))
    return worst


@needs_core
@pytest.mark.parametrize("kind", ["position", "tracking"])
def test_compiled_controllers_match_the_reference_on_every_shipped_arm(systems, kind):
    """``PERIODS`` periods on every arm of every shipped scenario, from its scenario pose."""
    for seed, (name, system) in enumerate(sorted(systems.items())):
        for i, arm in enumerate(system.arms):
            err = controller_error(kind, arm, system.q0[i], {}, np.random.default_rng(seed))
            assert err <= TOL, f"{kind} on {name}[{i}]: compiled off the reference by {err:.2e}"


@needs_core
@pytest.mark.parametrize("options", [
    {"wrench_feedforward": False}, {"jacobian_inverse": "dynamic"}, {"feedforward": "full"}, {"feedforward": "none"},
    {"model": "perturbed"}, {"model": "perturbed", "wrench_feedforward": False},
    {"model": "perturbed", "jacobian_inverse": "dynamic"},
])
def test_compiled_position_impedance_options_match_the_reference(panda, options):
    """Every option of PositionBasedImpedance that the kernel implements, on the Panda."""
    q0 = np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.8])
    err = controller_error("position", panda, q0, options, np.random.default_rng(3))
    assert err <= TOL, f"{options}: compiled off the reference by {err:.2e}"


def test_a_custom_nullspace_runs_the_reference(panda):
    """The kernel implements NullspacePosture only: any other null-space law runs the Python code."""
    class Still:
        def __call__(self, q, v, rest):
            return np.zeros_like(q)

    c = PositionBasedImpedance(panda.derived(), ImpedanceParams(), JointGains.critically_damped(1e3), 1e-3,
                               nullspace=Still())
    c.reset(np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.8]))
    assert c._kernel is None


LOOP_TOL = 1e-11   # relative, after 3000 periods: the terms' round-off (<= 5e-16) through a stable loop


@needs_core
@pytest.mark.parametrize("controller", ["position_impedance", "task_tracking"])
def test_closed_loop_on_compiled_controllers_is_the_reference_run(systems, controller):
    """The ``lift`` motion (3 s at 1 kHz) on the dual-Panda beam: joints, wrenches and torques of
    the run on compiled terms equal the reference run's to round-off."""
    beam = systems["dual_panda_beam"]
    task = make_task("lift", beam.object_pose0)
    def run():
        return run_task(beam, task, 3.0, LoopSettings(controller=controller), record_every=10, reachability=False)

    runs = [run()]
    with kernels.reference(*CONTROL_KERNELS):
        runs.append(run())
    for name, got, ref in (("q", runs[0].trajectory.q, runs[1].trajectory.q),
                           ("wrenches", runs[0].trajectory.wrenches, runs[1].trajectory.wrenches),
                           ("tau", runs[0].tau, runs[1].tau)):
        assert rel(got, ref) <= LOOP_TOL, f"{controller}: {name} off the reference run by {rel(got, ref):.2e}"


def coordinator_pair(system, task, **kwargs):
    """The same coordinator twice, started at the scenario pose: compiled, and started under
    ``coop_pin.reference("coordinator")`` (so it runs the Python reference)."""
    pair = [ObjectCoordinator.from_system(system, task, **kwargs) for _ in range(2)]
    poses = [a.ee_pose(q) for a, q in zip(system.arms, system.q0)]
    pair[0].start(poses)
    with kernels.reference("coordinator"):
        pair[1].start(poses)
    return pair


def setpoint_error(pair, times) -> float:
    worst = 0.0
    for t in times:
        for got, ref in zip(*(c(t) for c in pair)):
            worst = max(worst, rel(got.pose.homogeneous, ref.pose.homogeneous), rel(got.twist, ref.twist),
                        rel(got.acceleration, ref.acceleration), rel(got.wrench, ref.wrench))
    return worst


@needs_core
@pytest.mark.parametrize("task_name", ["lift", "rotate", "hold"])
def test_compiled_coordinator_matches_the_reference_on_every_shipped_scenario(systems, task_name):
    """Setpoints at 200 instants through and after the motion, anchored and from the estimates."""
    times = np.linspace(0.0, 3.5, 200)
    for name, system in sorted(systems.items()):
        task = make_task(task_name, system.object_pose0)
        for kwargs in ({}, {"anchor": False}):
            pair = coordinator_pair(system, task, **kwargs)
            assert pair[0]._kernel is not None and pair[1]._kernel is None
            err = setpoint_error(pair, times)
            assert err <= TOL, f"{name} {task_name} {kwargs}: compiled setpoints off the reference by {err:.2e}"


@needs_core
def test_compiled_coordinator_with_squeeze_new_grasps_and_blend(systems):
    """A squeeze command (3.84), estimates replaced while running, and a start blend (Python in
    the blend, compiled after it): the reference's setpoints throughout."""
    beam = systems["dual_panda_beam"]
    task = make_task("lift", beam.object_pose0)
    z = squeeze_command(beam.grasps, 20.0)
    assert setpoint_error(coordinator_pair(beam, task, z=z), np.linspace(0.0, 3.5, 100)) <= TOL
    pair = coordinator_pair(beam, task, anchor=False, blend=0.5, z=z)
    assert setpoint_error(pair, np.linspace(0.0, 1.0, 50)) <= TOL
    biased = [g * pin.exp6(np.array([0.01, -0.02, 0.0, 0.0, 0.05, 0.0])) for g in beam.grasps]
    pair[0].set_grasps(biased)
    with kernels.reference("coordinator"):
        pair[1].set_grasps(biased)
    assert pair[0]._kernel is not None and pair[1]._kernel is None
    assert setpoint_error(pair, np.linspace(1.0, 3.5, 100)) <= TOL


def test_a_custom_load_distribution_runs_the_reference(systems):
    beam = systems["dual_panda_beam"]
    c = ObjectCoordinator.from_system(beam, make_task("hold", beam.object_pose0), inverse=np.linalg.pinv)
    c.start([a.ee_pose(q) for a, q in zip(beam.arms, beam.q0)])
    assert c._kernel is None


@needs_core
@pytest.mark.parametrize("bad", ["q", "wrench"])
def test_wrong_sizes_raise_on_either_path(panda, bad):
    """The kernel checks its vectors' sizes before it reads them, as the reference fails on them."""
    q0 = np.array([0.0, -0.4, 0.0, -2.0, 0.0, 1.6, 0.8])
    sp = ArmSetpoint(panda.ee_pose(q0), np.zeros(6), np.zeros(6), np.zeros(6))
    meas = ArmMeasurement(0.0, q0[:6] if bad == "q" else q0, np.zeros(7), np.zeros(5 if bad == "wrench" else 6))
    for c in controller_pair("position", panda, q0):
        with pytest.raises(ValueError):
            c(meas, sp)
