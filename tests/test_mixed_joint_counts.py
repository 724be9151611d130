"""Arms with different joint counts as a first-class case: a 7-DoF Panda and a 6-DoF UR5 on the
1 m beam (``robots/panda_ur5_beam.toml``) through every dynamics method, the simulator and the
closed loop.

The dynamics are checked against the equations they must satisfy, written out here from
scratch (not the solvers' own formulation): each arm's joint-space law (2.4) with the wrench on
its EE, ``Lambda_i ddq_i + Gamma_i = tau_i + J_i^T h_i``; the rigid grasp at acceleration level,
EE i moves with the object; and Newton-Euler for the object under gravity and the wrenches
``-h_i`` it receives at the EE origins (2.42).
"""

import numpy as np
import pinocchio as pin
import pytest

from coop_pin.cli import main
from coop_pin.control.task_run import LoopSettings, pose_errors, run_task
from coop_pin.control.tasks import make_task
from coop_pin.sim.simulator import simulate
from coop_pin.sim.trajectory import Trajectory

METHODS = ("gauss", "kkt", "pinocchio")
LAW_TOL = 1e-9            # N m, N, m/s^2: residual of the joint-space law, grasp and Newton-Euler
AGREE_TOL = 1e-9          # N, N m: methods against each other
CLOSURE_TOL = 1e-10       # m and rad: projection keeps the chain closed
HOLD_TOL = 1e-9           # m, rad: holding still is an equilibrium of the loop
LIFT, LIFT_ANGLE = 0.2, np.deg2rad(30.0)   # m, rad: the "lift" task (coop_pin.control.tasks.TASKS)
NV = (7, 6)


@pytest.fixture(scope="module")
def mixed(systems):
    s = systems["panda_ur5_beam"]
    assert tuple(a.nv for a in s.arms) == NV
    return s


def _random_state(s, rng):
    """A state on the constraint manifold: the object moved a little, chain closed by IK,
    velocities projected onto the grasps; torques random."""
    wMo = s.object_pose0 * pin.exp6(pin.Motion(rng.uniform(-0.05, 0.05, 6)))
    q = s.close_chain(q_guess=s.q0, object_pose=wMo)
    v = s.project_velocity(q, [rng.normal(scale=0.5, size=a.nv) for a in s.arms])
    tau = [rng.uniform(-10.0, 10.0, a.nv) for a in s.arms]
    return q, v, tau


def _law_residuals(s, q, v, tau, ddq, h):
    """Largest residual of the joint laws, the grasp accelerations and Newton-Euler of the object."""
    g = np.array([0.0, 0.0, -9.81])
    J = [a.jacobian(qi) for a, qi in zip(s.arms, q)]
    joint = max(np.abs(a.joint_inertia(qi) @ d + a.nonlinear_effects(qi, vi) - ti - Ji.T @ hi).max()
                for a, qi, vi, ti, d, Ji, hi in zip(s.arms, q, v, tau, ddq, J, h))
    acc = [Ji @ d + a.bias_acceleration(qi, vi) for a, qi, vi, d, Ji in zip(s.arms, q, v, ddq, J)]
    wMee = [a.ee_pose(qi) for a, qi in zip(s.arms, q)]
    w = (J[0] @ v[0])[3:]
    wd = acc[0][3:]
    wMo = wMee[0] * s.grasps[0].inverse()
    r = [M.translation - wMo.translation for M in wMee]            # COM -> EE i, world axes
    pdd = acc[0][:3] - np.cross(wd, r[0]) - np.cross(w, np.cross(w, r[0]))
    grasp = max(max(np.abs(ai[:3] - pdd - np.cross(wd, ri) - np.cross(w, np.cross(w, ri))).max(),
                    np.abs(ai[3:] - wd).max()) for ai, ri in zip(acc, r))
    m, I = s.object.mass, wMo.rotation @ s.object.inertia @ wMo.rotation.T
    force = m * pdd - m * g + sum(hi[:3] for hi in h)
    torque = I @ wd + np.cross(w, I @ w) + sum(hi[3:] + np.cross(ri, hi[:3]) for hi, ri in zip(h, r))
    return joint, grasp, max(np.abs(force).max(), np.abs(torque).max())


def test_three_methods_obey_the_laws_of_motion_and_agree(mixed):
    rng = np.random.default_rng(11)
    for trial in range(3):
        q, v, tau = _random_state(mixed, rng)
        results = {m: mixed.constrained_dynamics(q, v, tau, method=m) for m in METHODS}
        for m, cd in results.items():
            assert [len(d) for d in cd.ddq] == list(NV), f"{m}: ddq per arm"
            joint, grasp, newton = _law_residuals(mixed, q, v, tau, cd.ddq, cd.wrenches)
            assert joint < LAW_TOL, f"trial {trial}, {m}: joint-space law (2.4) off by {joint:.2e}"
            assert grasp < LAW_TOL, f"trial {trial}, {m}: EE accelerations leave the grasp by {grasp:.2e}"
            assert newton < LAW_TOL, f"trial {trial}, {m}: Newton-Euler of the object off by {newton:.2e}"
        for m in ("kkt", "pinocchio"):
            dh = np.abs(results[m].wrenches - results["gauss"].wrenches).max()
            assert dh < AGREE_TOL, f"trial {trial}: |h_{m} - h_gauss| = {dh:.2e}"


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
@pytest.mark.parametrize("method", METHODS)
def test_simulator_pads_each_arm_into_its_row(mixed, method, integrator):
    rng = np.random.default_rng(3)
    q0, v0, tau = _random_state(mixed, rng)
    traj = simulate(mixed, q0, v0, lambda t, q, v: tau, 0.01, 1e-3, method=method, integrator=integrator,
                    project=True)
    assert traj.q.shape == traj.v.shape == (11, 2, 7)
    assert np.all(traj.q[:, 1, 6:] == 0.0) and np.all(traj.v[:, 1, 6:] == 0.0), "UR5 rows must be zero-padded"
    assert np.array_equal(traj.q[0, 0], q0[0]) and np.array_equal(traj.q[0, 1, :6], q0[1])
    assert np.array_equal(traj.v[0, 1, :6], v0[1])
    moved = np.abs(traj.q[-1, 1, :6] - q0[1]).max()
    assert moved > 1e-6, "the UR5 joints must move under random torques"
    for k, row in enumerate(traj.q):
        res = mixed.closure_residual([row[0], row[1, :6]]).max()
        assert res < CLOSURE_TOL, f"{method}/{integrator}: closure residual {res:.2e} at sample {k}"


@pytest.mark.parametrize("controller", ["position_impedance", "task_tracking"])
def test_closed_loop_runs_and_records_padded_arrays(mixed, controller):
    """The loop used to crash building (N, n) arrays from ragged per-arm lists. Holding still is
    an equilibrium of the loop (exact model); a 0.2 m, 30 degree lift squeezed into 0.2 s is
    within 1 % of its commanded pose 50 ms later."""
    hold = run_task(mixed, make_task("hold", mixed.object_pose0), 0.05, LoopSettings(controller=controller))
    dp, da = pose_errors(hold)
    assert dp.max() < HOLD_TOL and da.max() < HOLD_TOL, f"{controller}: hold drifts {dp.max():.2e}, {da.max():.2e}"
    run = run_task(mixed, make_task("lift", mixed.object_pose0, T=0.2), 0.25, LoopSettings(controller=controller))
    traj = run.trajectory
    T = len(traj.t)
    assert traj.q.shape == traj.v.shape == run.tau.shape == (T, 2, 7)
    assert np.all(traj.q[:, 1, 6:] == 0.0) and np.all(run.tau[:, 1, 6:] == 0.0), "padding must stay zero"
    assert np.abs(run.tau[:, 1, :6]).max() > 1.0, "the UR5 torques must be recorded in its row"
    dp, da = pose_errors(run)
    assert dp[-1] < 0.01 * LIFT and da[-1] < 0.01 * LIFT_ANGLE, f"{controller}: final errors {dp[-1]:.2e}, {da[-1]:.2e}"


def test_simulate_command_writes_a_padded_trajectory(tmp_path, capsys):
    from pathlib import Path

    scenario = Path(__file__).resolve().parents[1] / "robots" / "panda_ur5_beam.toml"
    out = tmp_path / "mixed.npz"
    rc = main(["simulate", str(scenario), "--task", "lift", "--duration", "0.05", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    traj = Trajectory.load(out)
    assert traj.q.shape == (6, 2, 7) and np.all(traj.q[:, 1, 6] == 0.0)
