"""Object-level coordination and object tasks, against independent formulations.

- inverse object dynamics (2.25) against Pinocchio's spatial-inertia Newton-Euler;
- load distribution (3.16): G h_bar^d = h_o^d for Moore-Penrose and a weighted inverse;
- internal wrench command (3.84): in Ker(G) (3.12), squeeze sign of Example 7;
- kinematic coordination (3.32): setpoint twists are the finite-difference derivatives of the
  setpoint poses, accelerations those of the twists, and rigid grasps keep EE distances;
- tasks: quintic law derivatives by finite differences, end pose, clear errors.
"""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin.control import ObjectCoordinator, desired_object_wrench, distribute_object_wrench, internal_wrench_command
from coop_pin.control.tasks import ObjectSetpoint, check_reachable, make_task, quintic
from coop_pin.model.errors import InputError, UnreachableTaskError
from coop_pin.model.grasp import grasp_matrix
from coop_pin.model.system import RigidObject

ALG_TOL = 1e-9
FD_H = 1e-5
FD_TOL = 1e-6
EVAL_TOL = 1e-14        # two evaluations of one closed form, m, rad and their rates


def test_desired_object_wrench_matches_pinocchio_newton_euler():
    rng = np.random.default_rng(0)
    obj = RigidObject(1.75, np.diag([0.146, 0.01, 0.12]))
    R = pin.exp3(rng.normal(size=3))
    v, w, a, dw = (rng.normal(size=3) for _ in range(4))
    g = np.array([0.0, 0.0, -9.81])
    sp = ObjectSetpoint(0.0, pin.SE3(R, rng.normal(size=3)), np.concatenate([v, w]), np.concatenate([a, dw]))
    # body-frame spatial quantities at the COM; spatial acceleration = classical - w x v
    Y = pin.Inertia(obj.mass, np.zeros(3), obj.inertia)
    vb = pin.Motion(R.T @ v, R.T @ w)
    ab = pin.Motion(R.T @ (a - np.cross(w, v) - g), R.T @ dw)                 # gravity as fictitious accel
    fb = Y * ab + vb.cross(Y * vb)
    expected = np.concatenate([R @ fb.linear, R @ fb.angular])
    assert np.allclose(desired_object_wrench(obj, sp, g), expected, atol=ALG_TOL), "(2.25) != Newton-Euler"


def test_static_object_wrench_is_weight_support():
    obj = RigidObject(2.0, np.eye(3) * 0.1)
    sp = ObjectSetpoint(0.0, pin.SE3.Identity(), np.zeros(6), np.zeros(6))
    h = desired_object_wrench(obj, sp, [0, 0, -9.81])
    assert np.allclose(h, [0, 0, 2.0 * 9.81, 0, 0, 0]), "h_g = [-m g; 0] (2.26) holds the object up"


@pytest.mark.parametrize("N", [2, 3])
def test_load_distribution_realizes_object_wrench(N):
    rng = np.random.default_rng(N)
    r = rng.normal(size=(N, 3)) * 0.4
    G, h_o = grasp_matrix(r), rng.normal(size=6)
    h_mp = distribute_object_wrench(G, h_o)
    assert np.allclose(G @ h_mp.ravel(), h_o, atol=ALG_TOL), "G G^+ h_o^d != h_o^d (3.34)"
    assert np.allclose(h_mp.ravel(), G.T @ np.linalg.solve(G @ G.T, h_o), atol=ALG_TOL), "default is not (3.28)"
    W = np.diag(rng.uniform(0.5, 2.0, 6 * N))                                  # a weighted right inverse
    h_w = distribute_object_wrench(G, h_o, inverse=lambda G: W @ G.T @ np.linalg.inv(G @ W @ G.T))
    assert np.allclose(G @ h_w.ravel(), h_o, atol=ALG_TOL) and not np.allclose(h_w, h_mp)


def test_internal_wrench_command_is_internal_and_squeezes():
    r = np.array([[0.0, -0.4, 0.0], [0.0, 0.4, 0.0]])
    e = (r[1] - r[0]) / np.linalg.norm(r[1] - r[0])
    h = internal_wrench_command(r, np.concatenate([10.0 * e, np.zeros(3)]))
    assert np.allclose(grasp_matrix(r) @ h.ravel(), 0, atol=ALG_TOL), "A^T z must lie in Ker(G) (3.12)"
    assert h[1, :3] @ e == pytest.approx(10.0) and h[0, :3] @ e == pytest.approx(-10.0), "z > 0 squeezes"
    assert np.allclose(h[:, 3:], 0, atol=ALG_TOL), "a pure squeeze along the beam needs no torques"
    with pytest.raises(InputError) as err:
        internal_wrench_command(r, np.zeros(5))
    assert err.value.name == "z" and err.value.value.shape == (5,), "z needs 6 (N - 1) = 6 entries"


@pytest.fixture(scope="module")
def coordinator(systems):
    system = systems["dual_panda_beam"]
    task = make_task("lift", system.object_pose0)
    c = ObjectCoordinator.from_system(system, task)
    c.start([arm.ee_pose(q) for arm, q in zip(system.arms, system.q0)])
    return c


@pytest.mark.parametrize("t", [0.4, 1.5, 2.7])
def test_kinematic_coordination_is_consistent_in_time(coordinator, t):
    before, now, after = coordinator(t - FD_H), coordinator(t), coordinator(t + FD_H)
    for i, (b, n, a) in enumerate(zip(before, now, after)):
        v_fd = (a.pose.translation - b.pose.translation) / (2 * FD_H)
        w_fd = pin.log3(a.pose.rotation @ b.pose.rotation.T) / (2 * FD_H)
        assert np.allclose(n.twist, np.concatenate([v_fd, w_fd]), atol=FD_TOL), f"arm {i}: twist != d/dt pose"
        assert np.allclose(n.acceleration, (a.twist - b.twist) / (2 * FD_H), atol=1e-5), f"arm {i}: accel"
    d = [np.linalg.norm(s[1].pose.translation - s[0].pose.translation) for s in (before, now, after)]
    assert np.allclose(d, 0.8, atol=1e-9), "exact grasps: the EE setpoints move as one rigid body"


@pytest.mark.parametrize("N", [2, 3])
def test_coordinator_wrenches_equal_world_axes_formulas(N):
    """The coordinator evaluates G^+ and A^T z once in object axes and rotates them; compare with
    building G(r), A(r) at the world-axes grasp vectors r = R_o^d ^o r_i at every instant."""
    rng = np.random.default_rng(10 + N)
    obj = RigidObject(1.3, np.diag([0.1, 0.02, 0.08]))
    grasps = [pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3) * 0.4) for _ in range(N)]
    z = rng.normal(size=6 * (N - 1)) * 5.0
    task = make_task("lift", pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3)), axis=rng.normal(size=3))
    c = ObjectCoordinator(task, obj, grasps, [0.0, 0.0, -9.81], z=z)
    c.start([task(0.0).pose * g for g in grasps])
    for t in (0.0, 0.7, 1.9, 3.5):
        sp = task(t)
        R = sp.pose.rotation
        r = np.array([g.translation for g in grasps]) @ R.T
        h_o = desired_object_wrench(obj, sp, [0.0, 0.0, -9.81])
        expected = (-G_pinv(grasp_matrix(r)) @ h_o).reshape(-1, 6)
        expected += internal_wrench_command(r, (z.reshape(-1, 2, 3) @ R.T).ravel())
        got = np.array([s.wrench for s in c(t)])
        assert np.allclose(got, expected, atol=ALG_TOL), f"t = {t}: object-axes G^+, A^T z != world-axes ones"


def G_pinv(G):
    return G.T @ np.linalg.inv(G @ G.T)


def test_coordinator_starts_on_measured_poses(systems, coordinator):
    system = systems["dual_panda_beam"]
    for arm, q, sp in zip(system.arms, system.q0, coordinator(0.0)):
        err = pin.log6(arm.ee_pose(q).actInv(sp.pose)).vector
        assert np.allclose(err, 0, atol=1e-9), "x_i^d(0) must equal the arm's initial pose"
    h = np.array([sp.wrench for sp in coordinator(0.0)])
    G = system.grasp_matrix(system.q0)
    weight = system.object.mass * 9.81
    assert np.allclose(G @ (-h).ravel(), [0, 0, weight, 0, 0, 0], atol=1e-9), "arms must carry the weight"


def test_quintic_derivatives_by_finite_differences():
    T = 3.0
    for t in np.linspace(0.1, 2.9, 7):
        s, ds, dds = quintic(t, T)
        assert ds == pytest.approx((quintic(t + FD_H, T)[0] - quintic(t - FD_H, T)[0]) / (2 * FD_H), abs=1e-7)
        assert dds == pytest.approx((quintic(t + FD_H, T)[1] - quintic(t - FD_H, T)[1]) / (2 * FD_H), abs=1e-6)
    assert quintic(0.0, T) == (0.0, 0.0, 0.0) and quintic(T, T) == (1.0, 0.0, 0.0)


def test_lift_task_end_pose():
    wMo0 = pin.SE3(pin.rpy.rpyToMatrix(0.1, 0.2, 0.3), np.array([0.5, 0.0, 0.45]))
    task = make_task("lift", wMo0)
    end = task(10.0).pose
    assert np.allclose(end.translation - wMo0.translation, [0, 0, 0.2])
    angle = np.linalg.norm(pin.log3(end.rotation @ wMo0.rotation.T))
    assert angle == pytest.approx(np.deg2rad(30.0)), "lift rotates 30 degrees"
    assert np.allclose(task(10.0).twist, 0) and np.allclose(task(0.0).acceleration, 0)


@pytest.mark.parametrize("name", ["lift", "rotate"])
def test_task_against_exp3_and_the_quintic_law(name):
    """The task's one-product evaluation (Rodrigues' formula) against ``exp3(axis s angle) R_o(0)``,
    ``p_o(0) + s delta`` and ``(s', s'') [delta; angle axis]`` with Pinocchio's exp3."""
    wMo0 = pin.SE3(pin.rpy.rpyToMatrix(0.1, 0.2, 0.3), np.array([0.5, 0.0, 0.45]))
    task = make_task(name, wMo0)
    u = np.concatenate([task.delta, task.angle * task.axis])
    for t in np.linspace(-0.5, task.T + 0.5, 23):
        s, ds, dds = quintic(t, task.T)
        sp = task(t)
        R = pin.exp3(task.axis * (s * task.angle)) @ wMo0.rotation
        assert np.allclose(sp.pose.rotation, R, rtol=0, atol=EVAL_TOL), f"rotation at t = {t}"
        assert np.allclose(sp.pose.translation, wMo0.translation + s * task.delta, rtol=0, atol=EVAL_TOL), t
        assert np.allclose(sp.twist, ds * u, rtol=0, atol=EVAL_TOL), f"twist at t = {t}"
        assert np.allclose(sp.acceleration, dds * u, rtol=0, atol=EVAL_TOL), f"acceleration at t = {t}"


def test_task_at_rest_is_continuous_and_handed_out_as_copies():
    """Before 0 and after T the setpoint is evaluated once: it must join the moving law and a
    caller that changes what it got must not change the next call's setpoint."""
    task = make_task("lift", pin.SE3(pin.rpy.rpyToMatrix(0.1, 0.2, 0.3), np.array([0.5, 0.0, 0.45])))
    for t_rest, t_near in ((0.0, 1e-9), (task.T, task.T - 1e-9)):
        rest, near = task(t_rest), task(t_near)
        assert np.allclose(pin.log6(rest.pose.actInv(near.pose)).vector, 0, atol=1e-8), "rest pose joins the motion"
        assert np.allclose(near.twist, rest.twist, atol=1e-7), "rest twist joins the motion"
        assert np.allclose(near.acceleration, rest.acceleration, atol=1e-6), "rest acceleration joins the motion"
    first = task(5.0)
    first.pose.translation = np.zeros(3)
    first.twist[:] = 1.0
    first.acceleration[:] = 1.0
    again = task(6.0)
    assert np.allclose(again.pose.translation, task.wMo0.translation + [0, 0, 0.2]), "the cached pose was changed"
    assert not again.twist.any() and not again.acceleration.any(), "the cached twist or acceleration was changed"
    assert again.t == 6.0


def test_task_errors_name_the_argument():
    for name, kwargs, field, value in (("fly", {}, "name", "fly"), ("lift", dict(T=0.0), "T", 0.0),
                                       ("lift", dict(T=float("inf")), "T", float("inf")),
                                       ("lift", dict(axis=(0.0, 0.0, 0.0)), "axis", (0.0, 0.0, 0.0)),
                                       ("lift", dict(axis=(1.0, 0.0)), "axis", (1.0, 0.0))):
        with pytest.raises(InputError) as e:
            make_task(name, pin.SE3.Identity(), **kwargs)
        assert e.value.name == field and np.array_equal(e.value.value, value), (name, kwargs)


def test_unreachable_task_is_reported_before_simulation(systems):
    system = systems["dual_panda_beam"]
    task = make_task("lift", system.object_pose0, delta=(0.0, 0.0, 1.5))
    with pytest.raises(UnreachableTaskError) as e:
        check_reachable(system, task, samples=6)
    assert e.value.task == "lift" and 0.0 < e.value.t <= task.T
    assert np.allclose(e.value.position, task(e.value.t).pose.translation), "where the object was asked to be"
    arm = system.arms[e.value.index]
    assert e.value.arm == arm.name
    if e.value.sigma_min is None:            # inverse kinematics failed
        assert e.value.residual > e.value.tol
    else:                                    # reached, but too close to a singularity
        assert e.value.sigma_min < e.value.tol
