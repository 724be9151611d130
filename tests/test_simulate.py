"""Closed-chain simulation: agreement of the three methods along trajectories, constraint
stabilization, h_o + G h = 0 along the way, energy conservation to integrator order, and the
atomic Trajectory file."""

import os
from pathlib import Path

import numpy as np
import pytest

from coop_pin.dynamics.system import load_scenario
from coop_pin.model.errors import DriftError, FileFormatError, InputError, SingularPoseError
from coop_pin.model.grasp import constraint_matrix, constraint_vector, grasp_matrix
from coop_pin.sim.simulator import Simulator, simulate
from coop_pin.sim.trajectory import Trajectory

ROBOTS = Path(__file__).resolve().parents[1] / "robots"
SCENARIOS = ("dual_panda_beam", "dual_baxter_box", "tri_hetero_plate")
TOL_TRAJ = 3e-9          # max |q_a - q_b| (rad) between methods, same integrator and step: measured 1.1e-10
                         # (0.5 s runs, pinocchio vs gauss; kkt vs gauss 8e-15), 2.2e-10 (the slow 5 s runs)
TOL_WRENCH = 1e-9        # max |h_a - h_b| / max |h| between methods along a run: measured 3.2e-11
TOL_RESIDUAL = 2e-12     # grasp residual with projection (m / rad; it stops at 1e-13): measured 1.9e-13
TOL_IVP = 5e-9           # |q_solve_ivp - q_rk4| after 0.1 s (RK4 at 2.5 ms): measured 2.7e-10 rad


@pytest.fixture(scope="module")
def systems():
    return {name: load_scenario(ROBOTS / f"{name}.toml") for name in SCENARIOS}


def zeros(system):
    return [np.zeros(a.nv) for a in system.arms]


def pd_wiggle(system, amplitude=2.0):
    """Per-arm computed torque ``Gamma_i(q, 0) + Lambda_i (25 (q0 - q) - 10 v + A sin(2 pi t + k))``
    (ignoring the object): its weight and the wiggle move the chain, the PD keeps it away from
    singular poses and the inertia scaling keeps it non-stiff."""
    def tau(t, q, v):
        return [a.nonlinear_effects(qi, np.zeros(a.nv)) + a.joint_inertia(qi) @ (
                25.0 * (q0 - qi) - 10.0 * vi + amplitude * np.sin(2 * np.pi * t + np.arange(a.nv)))
                for a, qi, vi, q0 in zip(system.arms, q, v, system.q0)]
    return tau


def max_dq(a, b):
    return float(np.abs(a.q - b.q).max())


@pytest.mark.parametrize("name", SCENARIOS)
def test_methods_agree_along_torque_driven_run(systems, name):
    system = systems[name]
    runs = {m: simulate(system, system.q0, zeros(system), pd_wiggle(system), 0.5, 0.005, method=m)
            for m in ("gauss", "kkt", "pinocchio")}
    for m in ("kkt", "pinocchio"):
        assert max_dq(runs[m], runs["gauss"]) <= TOL_TRAJ, f"{name}: q of gauss vs {m}"
        dh = np.abs(runs[m].wrenches - runs["gauss"].wrenches).max() / np.abs(runs["gauss"].wrenches).max()
        assert dh <= TOL_WRENCH, f"{name}: wrenches of gauss vs {m}, relative {dh:.2e}"
    assert runs["gauss"].residual.max() <= TOL_RESIDUAL
    moved = np.abs(runs["gauss"].q[-1] - runs["gauss"].q[0]).max()
    assert moved > 1e-3, f"{name}: the run must actually move the chain (moved {moved:.1e} rad)"


def test_h_o_plus_G_h_vanishes_at_every_step(systems):
    system = systems["tri_hetero_plate"]
    for m in ("gauss", "kkt", "pinocchio"):
        tr = simulate(system, system.q0, zeros(system), pd_wiggle(system), 0.2, 0.01, method=m)
        for k in range(len(tr.t)):
            q = [tr.q[k, i, :a.nv] for i, a in enumerate(system.arms)]
            G = grasp_matrix(system.grasp_vectors(system.object_pose(q)))
            err = np.abs(tr.object_wrench[k] + G @ tr.wrenches[k].ravel()).max()
            assert err <= 1e-9 * np.abs(tr.wrenches[k]).max(), f"{m}: h_o + G h = {err:.1e} at t = {tr.t[k]}"


def passive(t, q, v):
    """Unactuated joints with viscous friction 5 N m s/rad."""
    return [-5.0 * vi for vi in v]


def test_passive_fall_of_baxter_pair_agrees_and_stays_closed(systems):
    """Passive fall, 0.6 s, three methods, projection on, dt = 2 ms.

    Off the constraint manifold (RK4's inner stages) the formulations legitimately differ by
    O(closure error) (Pinocchio's LOCAL 6D contact keeps other velocity terms), so the
    trajectories differ by O(dt^2). Without friction the free fall stretches the arms into a
    singular pose within seconds (see the Panda test below)."""
    system = systems["dual_baxter_box"]
    runs = {m: simulate(system, system.q0, zeros(system), passive, 0.6, 0.002, method=m)
            for m in ("gauss", "kkt", "pinocchio")}
    for m in ("kkt", "pinocchio"):
        assert max_dq(runs[m], runs["gauss"]) <= TOL_TRAJ, f"passive fall: q of gauss vs {m}"
    assert runs["gauss"].residual.max() <= TOL_RESIDUAL
    assert np.abs(runs["gauss"].object_pose[-1, :3] - runs["gauss"].object_pose[0, :3]).max() > 0.01, \
        "the object must fall"


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_five_second_runs_agree(systems, name):
    """The issue's 5 s runs (torque-driven; passive for the Baxter pair), dt = 2 ms."""
    system = systems[name]
    tau = pd_wiggle(system) if name != "dual_baxter_box" else passive
    runs = {m: simulate(system, system.q0, zeros(system), tau, 5.0, 0.002, method=m)
            for m in ("gauss", "kkt", "pinocchio")}
    for m in ("kkt", "pinocchio"):
        assert max_dq(runs[m], runs["gauss"]) <= TOL_TRAJ, f"{name}: 5 s q of gauss vs {m}"
    assert max(r.residual.max() for r in runs.values()) <= TOL_RESIDUAL


def test_panda_passive_fall_reaches_a_singular_pose(systems):
    """Falling freely (zero torque), the Pandas stretch out: Gauss (which needs M^Lambda) stops
    with a clear SingularPoseError (after about 2.9 s at dt = 5 ms); the joint-space DAE and
    Pinocchio (no task-space inverse) still solve there with check_regular=False. (Their
    trajectories through the singular region are too sensitive to compare: they separate.)"""
    system = systems["dual_panda_beam"]
    damp = lambda t, q, v: zeros(system)
    sim = Simulator(system, method="gauss")
    q, v, t, dt = system.q0, zeros(system), 0.0, 0.005
    with pytest.raises(SingularPoseError, match="singular pose"):
        while t < 5.0:
            q, v, _cd = sim.step(q, v, damp(t, q, v), dt)
            t += dt
    for m in ("kkt", "pinocchio"):   # no task-space inverse: still solvable, constraints hold
        cd = system.constrained_dynamics(q, v, damp(t, q, v), method=m, check_regular=False)
        twist_o = system.object_twist(q, v)
        r = system.grasp_vectors(system.object_pose(q))
        x_dd = np.concatenate([cd.object_acceleration, cd.ee_accelerations.ravel()])
        err = np.abs(constraint_matrix(r) @ x_dd - constraint_vector(r, twist_o[3:])).max()
        assert err <= 1e-6 * np.abs(x_dd).max(), f"{m} at the singular pose: A' x_dd' - b' = {err:.1e}"


def test_residual_with_and_without_stabilization(systems):
    system = systems["dual_panda_beam"]
    tau = pd_wiggle(system, amplitude=10.0)
    free = simulate(system, system.q0, zeros(system), tau, 1.0, 0.01, method="gauss", project=False)
    baum = simulate(system, system.q0, zeros(system), tau, 1.0, 0.01, method="gauss", project=False,
                    baumgarte=(20.0, 100.0))
    proj = simulate(system, system.q0, zeros(system), tau, 1.0, 0.01, method="gauss", project=True)
    assert proj.residual.max() <= TOL_RESIDUAL
    assert free.residual.max() > 100 * proj.residual.max(), "without stabilization the chain must drift"
    assert baum.residual[-1] < free.residual[-1], "Baumgarte must reduce the final drift"


def test_drift_monitor_raises(systems):
    system = systems["dual_panda_beam"]
    with pytest.raises(DriftError) as err:
        simulate(system, system.q0, zeros(system), pd_wiggle(system, 10.0), 1.0, 0.02, method="gauss",
                 project=False, max_residual=1e-12)
    assert err.value.residual > err.value.tol == 1e-12 and 0.0 < err.value.t <= 1.0


def gravity_free(tmp_path):
    text = (ROBOTS / "dual_panda_beam.toml").read_text()
    path = tmp_path / "zero_g.toml"
    path.write_text("gravity = [0.0, 0.0, 0.0]\n" + text)
    return load_scenario(path)


def test_kinetic_energy_is_conserved_to_rk4_order(tmp_path):
    """No gravity, no torque, no stabilization: KE error after 0.2 s shrinks ~2^4 when dt halves."""
    system = gravity_free(tmp_path)
    rng = np.random.default_rng(3)
    v0 = system.project_velocity(system.q0, [rng.normal(scale=0.4, size=7) for _ in range(2)])

    def energy(q, v):
        wMo = system.object_pose(q)
        t = system.object_twist(q, v)
        return 0.5 * (t @ system.object.spatial_inertia(wMo.rotation) @ t
                      + sum(vi @ a.joint_inertia(qi) @ vi for a, qi, vi in zip(system.arms, q, v)))

    E0, errors = energy(system.q0, v0), []
    for dt in (0.02, 0.01, 0.005):
        sim = Simulator(system, method="gauss", project=False)
        q, v = system.q0, v0
        for _ in range(int(round(0.2 / dt))):
            q, v, _cd = sim.step(q, v, zeros(system), dt)
        errors.append(abs(energy(q, v) - E0))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(10 < r < 24 for r in ratios), f"RK4 energy error ratios {ratios} (errors {errors}, E0 {E0:.3f} J)"


def test_euler_is_first_order_and_solve_ivp_matches_rk4(systems):
    system = systems["dual_baxter_box"]
    tau = lambda t, q, v: zeros(system)
    ref = simulate(system, system.q0, zeros(system), tau, 0.1, 0.0025, method="gauss")
    errs = [np.abs(simulate(system, system.q0, zeros(system), tau, 0.1, dt, method="gauss",
                            integrator="euler").q[-1] - ref.q[-1]).max()
            for dt in (0.01, 0.005)]
    assert 1.5 < errs[0] / errs[1] < 2.6, f"semi-implicit Euler error ratio {errs[0] / errs[1]}"
    ivp = simulate(system, system.q0, zeros(system), tau, 0.1, 0.05, method="gauss", integrator="solve_ivp")
    assert np.abs(ivp.q[-1] - ref.q[-1]).max() <= TOL_IVP


def test_trajectory_round_trip_is_atomic_and_validated(systems, tmp_path):
    system = systems["dual_panda_beam"]
    tr = simulate(system, system.q0, zeros(system), pd_wiggle(system), 0.05, 0.01, method="gauss")
    assert tr.q.shape == (6, 2, 7) and tr.object_pose.shape == (6, 7) and tr.wrenches.shape == (6, 2, 6)
    path = tr.save(tmp_path / "run.npz")
    assert sorted(os.listdir(tmp_path)) == ["run.npz"], "no temporary file may remain"
    back = Trajectory.load(path)
    for k in Trajectory.ARRAYS:
        np.testing.assert_array_equal(getattr(back, k), getattr(tr, k))
    assert back.meta == tr.meta and back.meta["method"] == "gauss"

    class Boom(dict):
        pass
    broken = Trajectory(**{k: getattr(tr, k) for k in Trajectory.ARRAYS}, meta=Boom(x=object()))
    with pytest.raises(TypeError):
        broken.save(path)                   # meta not JSON-serializable: fails mid-write
    assert sorted(os.listdir(tmp_path)) == ["run.npz"]
    np.testing.assert_array_equal(Trajectory.load(path).q, tr.q)   # old file intact


def test_bad_trajectory_files_are_named(systems, tmp_path):
    """Missing arrays, inconsistent shapes, a non-JSON meta, a file that is no .npz archive."""
    system = systems["dual_panda_beam"]
    tr = simulate(system, system.q0, zeros(system), pd_wiggle(system), 0.02, 0.01, method="gauss")
    np.savez(tmp_path / "other.npz", t=np.zeros(3))
    bad = {k: getattr(tr, k) for k in Trajectory.ARRAYS}
    bad["residual"] = bad["residual"][:-1]
    Trajectory(**bad, meta={}).save(tmp_path / "short.npz")
    np.savez(tmp_path / "meta.npz", meta=np.array("{not json"), **{k: getattr(tr, k) for k in Trajectory.ARRAYS})
    (tmp_path / "text.npz").write_text("t,q\n0,0\n")
    np.save(tmp_path / "array.npy", np.zeros(3))
    cases = {"other.npz": "missing arrays", "short.npz": "residual (2,) != (3,)", "meta.npz": "meta",
             "text.npz": "not an .npz", "array.npy": "not an .npz"}
    for name, what in cases.items():
        with pytest.raises(FileFormatError) as err:
            Trajectory.load(tmp_path / name)
        assert err.value.path == str(tmp_path / name) and what in err.value.args[0], (name, err.value)
    with pytest.raises(FileNotFoundError):
        Trajectory.load(tmp_path / "absent.npz")


def test_bad_step_is_rejected(systems):
    system = systems["dual_panda_beam"]
    with pytest.raises(InputError) as err:
        Simulator(system).step(system.q0, zeros(system), zeros(system), -1.0)
    assert (err.value.name, err.value.value) == ("dt", -1.0)
    with pytest.raises(InputError) as err:
        simulate(system, system.q0, zeros(system), lambda t, q, v: zeros(system), 0.001, 0.002)
    assert (err.value.name, err.value.value) == ("duration", 0.001), "duration shorter than one step"
    for name, value in (("integrator", "leapfrog"), ("method", "newton")):
        with pytest.raises(InputError) as err:
            Simulator(system, **{name: value})
        assert (err.value.name, err.value.value) == (name, value)


def test_object_wrench_in_simulation(systems):
    """A constant object wrench and the same wrench as a function of time give the same run;
    the three methods agree with it; an object wrench carrying the weight holds the chain still
    under gravity torques (statics), and the Simulator clock advances by dt per step."""
    system = systems["dual_panda_beam"]
    w = np.array([6.0, -4.0, 3.0, 0.5, 0.2, -0.3])
    runs = {m: simulate(system, system.q0, zeros(system), pd_wiggle(system), 0.1, 0.005, method=m, object_wrench=w)
            for m in ("gauss", "kkt", "pinocchio")}
    as_fn = simulate(system, system.q0, zeros(system), pd_wiggle(system), 0.1, 0.005, object_wrench=lambda t: w)
    np.testing.assert_array_equal(as_fn.q, runs["gauss"].q)
    assert runs["gauss"].meta["object_wrench"] == list(w) and as_fn.meta["object_wrench"] == "callable"
    for m in ("kkt", "pinocchio"):
        assert max_dq(runs[m], runs["gauss"]) <= TOL_TRAJ, f"object wrench: q of gauss vs {m}"
    unpushed = simulate(system, system.q0, zeros(system), pd_wiggle(system), 0.1, 0.005)
    assert max_dq(unpushed, runs["gauss"]) > 1e-4, "the wrench must move the chain"

    hold = np.concatenate([-system.object.mass * np.asarray(system.gravity, float), np.zeros(3)])
    gravity = lambda t, q, v: [a.nonlinear_effects(qi, np.zeros(a.nv)) for a, qi in zip(system.arms, q)]
    held = simulate(system, system.q0, zeros(system), gravity, 0.2, 0.01, object_wrench=hold)
    assert np.abs(held.q - held.q[0]).max() <= 1e-9, "carried weight: the chain must stay at rest"
    assert np.abs(held.wrenches).max() <= 1e-7, "carried weight: the arms carry nothing"
    sim = Simulator(system, object_wrench=lambda t: w * (t < 0.01))
    q, v = system.q0, zeros(system)
    for k in range(3):
        assert sim.t == pytest.approx(0.005 * k)
        q, v, _cd = sim.step(q, v, gravity(0, q, v), 0.005)
    with pytest.raises(InputError) as err:
        Simulator(system, object_wrench=np.zeros(3))
    assert err.value.name == "object_wrench" and "callable" in err.value.expected


def test_saved_trajectory_has_normal_permissions(systems, tmp_path):
    system = systems["dual_panda_beam"]
    tr = simulate(system, system.q0, zeros(system), pd_wiggle(system), 0.02, 0.01)
    umask = os.umask(0o022)
    try:
        path = tr.save(tmp_path / "run.npz")
    finally:
        os.umask(umask)
    assert os.stat(path).st_mode & 0o777 == 0o644, oct(os.stat(path).st_mode)


def test_check_regular_is_passed_to_every_stage(systems):
    """Simulator(check_regular=False) lets kkt step through a singular pose (Panda q = 0) where
    the default raises."""
    system = systems["dual_panda_beam"]
    q = [np.zeros(7), system.q0[1]]
    with pytest.raises(SingularPoseError):
        Simulator(system, method="kkt", project=False).step(q, zeros(system), zeros(system), 0.001)
    q1, _v1, _cd = Simulator(system, method="kkt", project=False, check_regular=False).step(
        q, zeros(system), zeros(system), 0.001)
    assert np.isfinite(np.concatenate(q1)).all()
