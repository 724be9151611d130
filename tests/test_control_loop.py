"""The discrete-time cooperative loop on the dual-Panda beam: the thesis' control results on real arms.

- Theorem 4: (3.16) + (3.32) track a 6-DoF object trajectory without internal wrenches;
- Theorem 8: a commanded squeeze A^T z (3.84), (3.87) is realized and leaves the motion alone;
- Assumption 1: position-based impedance on the joint-space plant against the task-space
  ODE with virtual inertias; the discrepancy shrinks as the joint gains grow;
- Example 8 in 3-D: a biased grasp length squeezes (L_hat < L) or pulls (L_hat > L) and the
  object lags (leads) the commanded rotation;
- loop mechanics: errors before any simulation, F/T sample-and-hold with bias and noise, each
  controller sees only its own arm.

Runs are short (1.5-2 s of a motion compressed to 1.5 s); plant: Pinocchio constraint
dynamics, semi-implicit Euler at the 1 kHz control rate with Baumgarte stabilization.
"""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin.control import ImpedanceParams, ObjectCoordinator
from coop_pin.control.ideal_model import IdealImpedanceModel
from coop_pin.control.loop import ForceTorqueSensor, check_loop_settings, run_closed_loop
from coop_pin.control.task_run import (
    LoopSettings,
    kernel_wrenches,
    object_pose_errors,
    pose_errors,
    run_task,
    summarize,
)
from coop_pin.control.tasks import make_task
from coop_pin.experiments.internal_wrenches import definition1_internal_wrenches
from coop_pin.model.errors import DriftError, InputError
from coop_pin.model.grasp import relative_constraint_matrix
from coop_pin.model.perturbation import perturbed_arm

FAST = dict(T=1.5)                       # the thesis' motions, compressed to 1.5 s
TRACK_POS_TOL = 1e-4                     # m: Theorem 4 on real arms at K_P = 1e3
TRACK_ROT_TOL = 2e-4                     # rad
INTERNAL_TOL = 0.02                      # N, N m: Ker(G) part of the wrenches under Theorem 4
SQUEEZE = 10.0                           # N (Theorem 8)
SQUEEZE_REL_TOL = 0.01                   # 1 %


@pytest.fixture(scope="module")
def beam(systems):
    return systems["dual_panda_beam"]


@pytest.fixture(scope="module")
def lift_runs(beam):
    """The fast lift without and with a 10 N squeeze along the beam (object axes)."""
    task = make_task("lift", beam.object_pose0, **FAST)
    plain = run_task(beam, task, 2.0, coordinator=ObjectCoordinator.from_system(beam, task))
    z = np.zeros(6)
    z[1] = SQUEEZE                                        # along the beam: EE 1 -> EE 2 is +y_o
    squeeze = run_task(beam, task, 2.0, coordinator=ObjectCoordinator.from_system(beam, task, z=z),
                       reachability=False)
    return task, plain, squeeze


def test_theorem4_is_exact_in_the_task_space_model(beam):
    """With Assumption 1 holding exactly (the ODE (2.46)-(2.47) with virtual inertias), (3.16) and
    (3.32) give x_o = x_o^d and h_i = h_i^d to integration accuracy (RK4, 10 ms: 1e-7)."""
    task = make_task("lift", beam.object_pose0, **FAST)
    coord = ObjectCoordinator.from_system(beam, task)
    coord.start([arm.ee_pose(q) for arm, q in zip(beam.arms, beam.q0)])
    ideal = IdealImpedanceModel(beam, coord, ImpedanceParams()).simulate(1.5, 1e-2)
    for t, pose, h in zip(ideal.t, ideal.object_pose, ideal.wrenches):
        des = task(t).pose
        assert np.linalg.norm(pose[:3] - des.translation) < 1e-7, f"object position off at t = {t}"
        assert np.linalg.norm(pin.log3(_R(pose) @ des.rotation.T)) < 1e-7, f"object orientation off at t = {t}"
        assert np.allclose(h, [sp.wrench for sp in coord(t)], atol=1e-6), f"h != h^d at t = {t}"


def test_theorem4_tracks_without_internal_wrenches(beam, lift_runs):
    _, run, _ = lift_runs
    dp, da = pose_errors(run)
    s = summarize(beam, run)
    moving = run.trajectory.t <= 1.5
    assert dp.max() < TRACK_POS_TOL and da.max() < TRACK_ROT_TOL, f"tracking errors {s}"
    assert dp[-1] < 0.5 * dp[moving].max(), "position error must decay once the motion stops"   # 0.37 x, 0.5 s after
    assert s.internal_force_peak < INTERNAL_TOL and s.internal_torque_peak < INTERNAL_TOL, f"internal wrench {s}"
    dh = np.abs(run.trajectory.wrenches - run.desired_wrenches).max()
    assert dh < 0.05, f"h_i must equal the allocated h_i^d (3.16) within 0.05 N, got {dh:.3g}"
    coord = ObjectCoordinator.from_system(beam, lift_runs[0])
    coord.start([arm.ee_pose(q) for arm, q in zip(beam.arms, beam.q0)])
    h310 = np.abs(definition1_internal_wrenches(beam, run, coord, ImpedanceParams())).max()
    assert h310 < INTERNAL_TOL, f"internal wrench of Definition 1 (3.10) up to {h310:.3g}"


def test_theorem8_squeeze_is_realized_and_motion_unchanged(beam, lift_runs):
    """The Ker(G) part of the EE wrenches equals A^T z (3.84) within 1 % of |z| at every sample."""
    _, plain, squeeze = lift_runs
    z = np.array([0.0, SQUEEZE, 0.0, 0.0, 0.0, 0.0])
    h_int = kernel_wrenches(beam, squeeze)
    worst = 0.0
    for q, h in zip(squeeze.trajectory.q, h_int):
        wMo = beam.object_pose(list(q))
        z_world = np.concatenate([wMo.rotation @ z[:3], wMo.rotation @ z[3:]])
        target = (relative_constraint_matrix(beam.grasp_vectors(wMo)).T @ z_world).reshape(-1, 6)
        worst = max(worst, float(np.abs(h - target).max()))
    assert worst < SQUEEZE_REL_TOL * SQUEEZE, f"|h_int - A^T z| up to {worst:.4f} N (1 % of {SQUEEZE} N allowed)"
    dpose = np.abs(squeeze.trajectory.object_pose - plain.trajectory.object_pose).max()
    assert dpose < 1e-6, f"the squeeze changed the object motion by {dpose:.2e}"


@pytest.mark.parametrize("scale, sign", [(0.9, +1), (1.1, -1)])
def test_example8_biased_grasp_length(beam, scale, sign):
    """L_hat = scale L: squeeze (+) for L_hat < L with a lagging (negative) rotation, pull (-)
    and a leading rotation for L_hat > L."""
    task = make_task("rotate", beam.object_pose0, **FAST)
    grasps = [pin.SE3(g.rotation, scale * g.translation) for g in beam.grasps]
    coord = ObjectCoordinator.from_system(beam, task, grasps=grasps)
    run = run_task(beam, task, 1.5, coordinator=coord, reachability=False, record_every=10)
    P, D = run.trajectory.object_pose, run.object_pose_desired
    ez = np.array([pin.log3(_R(a) @ _R(b).T)[2] for a, b in zip(P, D)])       # about the rotation axis z
    e = np.array([beam.arms[1].ee_pose(q[1]).translation - beam.arms[0].ee_pose(q[0]).translation
                  for q in run.trajectory.q])
    e /= np.linalg.norm(e, axis=1, keepdims=True)
    for name, h in (("Ker(G) part", kernel_wrenches(beam, run)),
                    ("Definition 1 (3.10)", definition1_internal_wrenches(beam, run, coord, ImpedanceParams()))):
        squeeze = np.einsum("ti,ti->t", h[:, 1, :3], e)
        assert sign * squeeze[-1] > 0.5, f"{name}: force along the beam {squeeze[-1]:.3f} N has the wrong sign"
    assert -sign * ez[-1] > 5e-3, f"orientation error {ez[-1]:.4f} rad has the wrong sign"


def _R(xyzquat):
    return pin.Quaternion(np.asarray(xyzquat[3:])).toRotationMatrix()


def test_assumption1_discrepancy_shrinks_with_joint_gains(beam):
    """Position-based impedance on the joint-space plant vs the task-space ODE (2.46)-(2.47) with
    virtual inertias, on the biased-grasp rotation (wrenches differ from h^d there)."""
    task = make_task("rotate", beam.object_pose0, **FAST)
    grasps = [pin.SE3(g.rotation, 0.9 * g.translation) for g in beam.grasps]

    def coordinator():
        return ObjectCoordinator.from_system(beam, task, grasps=grasps)

    ref = coordinator()
    ref.start([arm.ee_pose(q) for arm, q in zip(beam.arms, beam.q0)])
    ideal = IdealImpedanceModel(beam, ref, ImpedanceParams()).simulate(1.5, 5e-3)
    rot, force = [], []
    for kp in (1e2, 1e3, 1e4):
        run = run_task(beam, task, 1.5, LoopSettings(kp=kp), coordinator=coordinator(), reachability=False,
                       record_every=5)
        rot.append(max(np.linalg.norm(pin.log3(_R(a) @ _R(b).T)) for a, b in zip(run.trajectory.object_pose,
                                                                                  ideal.object_pose)))
        force.append(np.abs(run.trajectory.wrenches - ideal.wrenches)[:, :, :3].max())
    assert rot[0] > rot[1] > rot[2] and rot[2] < 0.5 * rot[0], f"orientation discrepancy per K_P {rot}"
    assert force[0] > force[1] > force[2] and force[2] < 0.5 * force[0], f"force discrepancy per K_P {force}"


def test_hold_is_an_equilibrium_and_ft_sensor_is_sample_and_hold(beam):
    task = make_task("hold", beam.object_pose0)
    bias = np.array([[0.3, 0, 0, 0, 0, 0], [0, 0, -0.2, 0, 0, 0.05]])
    run = run_task(beam, task, 0.05, sensor=ForceTorqueSensor(bias=bias), reachability=False)
    traj = run.trajectory
    assert np.allclose(run.measured_wrenches[1:], traj.wrenches[:-1] + bias, atol=1e-12), \
        "F/T reading at t_k must be the last step's constraint wrench plus bias"
    noisy = run_task(beam, task, 0.2, sensor=ForceTorqueSensor(noise_std=np.full(6, 0.5), seed=3),
                     reachability=False)
    d = noisy.measured_wrenches[1:] - noisy.trajectory.wrenches[:-1]
    assert 0.45 < d.std() < 0.55 and abs(d.mean()) < 0.05, f"noise std {d.std():.3f} (0.5 asked)"
    ideal = run_task(beam, task, 0.2, reachability=False)
    dp, _ = pose_errors(ideal)
    assert dp.max() < 1e-9, "holding still is an equilibrium of the closed loop"


def test_controllers_see_only_their_own_arm(beam):
    seen = []

    class Spy:
        def __init__(self, i):
            self.i = i

        def reset(self, q0, v0):
            pass

        def __call__(self, meas, sp):
            seen.append((self.i, meas.q.copy()))
            arm = beam.arms[self.i]
            return arm.nonlinear_effects(meas.q, meas.v) - arm.jacobian(meas.q).T @ sp.wrench

    task = make_task("hold", beam.object_pose0)
    coord = ObjectCoordinator.from_system(beam, task)
    run = run_closed_loop(beam, coord, [Spy(0), Spy(1)], 0.003)
    for i, q in seen:
        assert any(np.array_equal(q, row[i]) for row in run.trajectory.q), f"controller {i} got another arm's q"


def test_bad_loop_settings_fail_before_simulation(beam):
    task = make_task("hold", beam.object_pose0)
    coord = ObjectCoordinator.from_system(beam, task)
    bad = {                                                   # (name, value) each call must name
        ("rate", 0.0): lambda: run_closed_loop(beam, coord, [None, None], 1.0, rate=0.0, simulator=object()),
        ("duration", 1e-4): lambda: check_loop_settings(1000.0, 1e-4),
        ("substeps", 0): lambda: check_loop_settings(1000.0, 1.0, substeps=0),
        ("controllers", 1): lambda: run_closed_loop(beam, coord, [None], 1.0, simulator=object()),
        ("record_every", 0): lambda: run_closed_loop(beam, coord, [None, None], 1.0, simulator=object(),
                                                     record_every=0),
        ("bias", None): lambda: ForceTorqueSensor(bias=np.zeros(5)).checked(2),
        ("noise_std", None): lambda: ForceTorqueSensor(noise_std=-np.ones(6)).checked(2),
    }
    for (name, value), call in bad.items():
        with pytest.raises(InputError) as e:
            call()
        assert e.value.name == name, f"{name}: got {e.value.name}"
        if value is not None:
            assert e.value.value == value, f"{name}: value {e.value.value!r}"
    with pytest.raises(ValueError, match="not reachable"):
        run_task(beam, make_task("lift", beam.object_pose0, delta=(0.0, 0.0, 1.5)), 1.0)


def test_task_tracking_and_estimated_model_also_track(beam):
    task = make_task("lift", beam.object_pose0, **FAST)
    tracking = run_task(beam, task, 1.0, LoopSettings(controller="task_tracking"), reachability=False,
                        record_every=10)
    models = [perturbed_arm(arm, mass_scale=1.1) for arm in beam.arms]   # mass and inertia 10 % high
    estimated = run_task(beam, task, 1.0, models=models, reachability=False, record_every=10)
    exact = run_task(beam, task, 1.0, reachability=False, record_every=10)
    for name, run, tol in (("task tracking (2.23)", tracking, 1e-3), ("10 % model error", estimated, 3e-3)):
        dp, da = pose_errors(run)
        assert dp.max() < tol and da.max() < tol, f"{name}: errors {dp.max():.2e} m, {da.max():.2e} rad"
    assert pose_errors(estimated)[0].max() > pose_errors(exact)[0].max(), "model errors must cost accuracy"


def test_full_acceleration_feedforward_diverges_with_delayed_ft(beam):
    """(2.7) with xidd^d = xidd* verbatim feeds the one-period-old F/T reading straight back
    through feedback linearization; at the thesis' m = 10 kg against M^Lambda_yy = 10.4 kg the
    internal wrench grows every sample. The default ("motion") stays at rest."""
    task = make_task("hold", beam.object_pose0)
    runs = {}
    for ff in ("full", "motion"):
        try:
            run = run_task(beam, task, 0.06, LoopSettings(feedforward=ff), reachability=False)
            runs[ff] = float(np.abs(kernel_wrenches(beam, run)).max())
        except (ValueError, np.linalg.LinAlgError, FloatingPointError):
            runs[ff] = np.inf
    assert runs["full"] > 1.0 and runs["motion"] < 1e-6, f"Ker(G) wrench after 60 ms: {runs}"


@pytest.mark.slow
def test_theorem4_full_thesis_timing(beam):
    """The 5 s run of the CLI example (lift in 3 s); the fast variant above covers the property."""
    run = run_task(beam, make_task("lift", beam.object_pose0), 5.0, record_every=10)
    s = summarize(beam, run)
    assert s.position_error_peak < TRACK_POS_TOL and s.orientation_error_peak < TRACK_ROT_TOL, f"{s}"
    assert s.position_error_final < 0.1 * s.position_error_peak, f"error must decay after the motion: {s}"
    assert s.internal_force_peak < INTERNAL_TOL and s.internal_torque_peak < INTERNAL_TOL, f"{s}"


def test_three_heterogeneous_arms_track(systems):
    """Panda, xArm7 and a Baxter arm around a plate (N = 3, A has 12 rows): Theorem 4 holds too,
    and a squeeze between arms 1 and 2 lands in Ker(G)."""
    plate = systems["tri_hetero_plate"]
    task = make_task("rotate", plate.object_pose0, T=0.5, angle=np.deg2rad(5.0))
    z = np.zeros(12)
    z[:3] = 5.0 * (plate.grasps[1].translation - plate.grasps[0].translation)
    z[:3] /= np.linalg.norm(plate.grasps[1].translation - plate.grasps[0].translation)
    run = run_task(plate, task, 0.6, coordinator=ObjectCoordinator.from_system(plate, task, z=z), record_every=10)
    dp, da = pose_errors(run)
    assert dp.max() < TRACK_POS_TOL and da.max() < TRACK_ROT_TOL, f"errors {dp.max():.2e} m, {da.max():.2e} rad"
    wMo = plate.object_pose([qi[:arm.nq] for arm, qi in zip(plate.arms, run.trajectory.q[-1])])
    z_world = (z.reshape(-1, 3) @ wMo.rotation.T).ravel()
    target = (relative_constraint_matrix(plate.grasp_vectors(wMo)).T @ z_world).reshape(-1, 6)
    err = np.abs(kernel_wrenches(plate, run)[-1] - target).max()
    assert err < 0.05, f"Ker(G) wrench differs from A^T z (5 N squeeze) by {err:.3f} N"


def test_default_plant_skips_only_the_singular_pose_test(beam):
    """Without the per-step regularity test the Pinocchio plant gives bit-identical runs; the
    Gauss plant, which needs M^Lambda (2.10), keeps it."""
    task = make_task("lift", beam.object_pose0, **FAST)
    default = run_task(beam, task, 0.3, reachability=False)
    checked = run_task(beam, task, 0.3, LoopSettings(check_regular=True), reachability=False)
    assert default.trajectory.meta["check_regular"] is False and checked.trajectory.meta["check_regular"] is True
    for name in ("q", "v", "wrenches"):
        assert np.array_equal(getattr(default.trajectory, name), getattr(checked.trajectory, name)), name
    assert np.array_equal(default.tau, checked.tau), "the test must not change the torques"
    assert LoopSettings(method="gauss").simulator(beam).check_regular, "Gauss needs regular arms"


def test_object_pose_errors_are_the_distance_and_the_rotation_angle():
    wMd = pin.SE3(pin.exp3(np.array([0.2, -0.4, 0.1])), np.array([0.5, 0.1, 0.3]))     # a fixed desired pose
    axis, offset = np.array([2.0, -1.0, 2.0]) / 3.0, np.array([0.003, -0.004, 0.0])     # unit axis; 5 mm
    poses = [pin.SE3(pin.exp3(0.15 * k * axis) @ wMd.rotation, wMd.translation + 0.5 * k * offset) for k in range(3)]
    dp, da = object_pose_errors(np.array([pin.SE3ToXYZQUAT(M) for M in poses]), pin.SE3ToXYZQUAT(wMd))
    np.testing.assert_allclose(dp, [0.0, 0.0025, 0.005], rtol=0, atol=1e-15)
    np.testing.assert_allclose(da, [0.0, 0.15, 0.3], rtol=0, atol=1e-12)


class _Held:
    """A plant that keeps the state and reports zero wrenches: the divergence check in isolation."""

    method, integrator, baumgarte, project, check_regular = "held", "none", None, False, False

    def __init__(self, N):
        self.record = type("Dynamics", (), {"wrenches": np.zeros((N, 6)), "object_wrench": np.zeros(6)})()

    def step(self, q, v, tau, dt):
        return q, v, self.record

    def dynamics(self, q, v, tau):
        return self.record


class _Torque:
    """A controller that commands ``value`` on every joint from ``t_bad`` on, zero before."""

    def __init__(self, nv, value, t_bad):
        self.nv, self.value, self.t_bad = nv, value, t_bad

    def reset(self, q0, v0):
        pass

    def __call__(self, meas, sp):
        return np.full(self.nv, self.value if meas.t >= self.t_bad else 0.0)


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_a_non_finite_torque_stops_the_loop_naming_the_arm_and_time(beam, value):
    task = make_task("hold", beam.object_pose0)
    ctrls = [_Torque(a.nv, 0.0, 1.0) for a in beam.arms]
    ctrls[1] = _Torque(beam.arms[1].nv, value, 0.0025)
    with pytest.raises(DriftError) as err:
        run_closed_loop(beam, ObjectCoordinator.from_system(beam, task), ctrls, 0.01, simulator=_Held(beam.N))
    assert (err.value.arm, err.value.t) == (1, pytest.approx(0.003))


def test_finite_torques_whose_sum_overflows_are_not_divergence(beam):
    """The sum screen (``_check_diverged``) overflows to inf on these (numpy warns); the entries are finite."""
    task = make_task("hold", beam.object_pose0)
    ctrls = [_Torque(a.nv, 1e308, 0.0) for a in beam.arms]
    with pytest.warns(RuntimeWarning, match="overflow"):
        run = run_closed_loop(beam, ObjectCoordinator.from_system(beam, task), ctrls, 0.005, simulator=_Held(beam.N))
    assert np.all(run.tau == 1e308)
