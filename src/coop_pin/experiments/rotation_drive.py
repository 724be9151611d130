"""Drive a cooperative system along a prescribed object rotation, for identification runs.

The object pose ``wMo(t) = wMo0 * exp3(theta(t))`` is turned into joint targets by closing
the chain on a grid (the one IK, :meth:`Arm.inverse_kinematics`, continued from the previous
grid point without restarts, so redundant arms stay on one IK branch); each arm tracks them
with inertia-weighted joint-space PD (``Lambda_i(q) (kp e + kd e_dot)``, so every joint has the
same bandwidth) plus gravity compensation and an equal share of the object's weight applied
at its EE. The closed chain itself is integrated by :func:`coop_pin.sim.simulator.simulate`
(constrained dynamics), so the recorded motion is what the real arm models do, not the
reference.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from coop_pin.model.errors import InputError, UnreachableGraspError
from coop_pin.sim.simulator import simulate
from coop_pin.sim.trajectory import Trajectory, pad_arms

MAX_JUMP = 0.2      # rad: a larger joint change between grid points is a switch of IK branch
IK_TOL = 1e-12      # closure residual of the targets, m and rad mixed
IK_STEPS = 20       # IK steps per grid point


def joint_targets(system, rotation: Callable, duration: float, grid: float):
    """Joint configurations closing the chain on ``wMo0 exp3(rotation(t))`` for ``t`` on a grid.

    Every arm's IK starts from its solution at the previous grid point (``system.q0`` at
    t = 0), without restarts and without clipping to the joint limits (like the simulation,
    the drive does not enforce them: on ``tri_hetero_plate`` the 0.15 rad rotations take
    Baxter's wrist joint w2 up to 0.2 rad past its limit), to a closure residual of
    :data:`IK_TOL`.

    Returns
    -------
    t : ndarray, shape (K,)        grid instants, s
    q : ndarray, shape (K, N, n)   joint targets, rad

    Raises
    ------
    InputError
        ``name == "grid"`` when a redundant arm's IK switches branch (a joint moves more than
        :data:`MAX_JUMP` between grid points).
    UnreachableGraspError
        When an arm's IK does not reach :data:`IK_TOL` in :data:`IK_STEPS` steps.
    """
    t = np.arange(int(round(duration / grid)) + 1) * grid
    q, guess = [], system.q0
    for k, tk in enumerate(t):
        wMo = system.object_pose0 * pin.SE3(pin.exp3(np.asarray(rotation(tk), float)), np.zeros(3))
        new = [_continued_ik(i, arm, wMo * g, qi)
               for i, (arm, qi, g) in enumerate(zip(system.arms, guess, system.grasps))]
        jumps = [np.abs(a - b).max() for a, b in zip(new, guess)]
        i = int(np.argmax(jumps))
        if k > 0 and jumps[i] > MAX_JUMP:
            raise InputError("grid", grid, f"a grid (or a rotation) fine enough that every IK stays on its branch: "
                             f"arm {i} ({system.arms[i].name}) jumps {jumps[i]:.3f} rad > {MAX_JUMP} rad "
                             f"between t = {t[k - 1]:.3f} s and {tk:.3f} s")
        guess = new
        q.append(pad_arms(new))
    return t, np.array(q)


def _continued_ik(i: int, arm, wMdes: pin.SE3, q: np.ndarray) -> np.ndarray:
    """Arm i's configuration on ``wMdes`` by the one IK from ``q``, no restarts (same branch)."""
    res = arm.inverse_kinematics(wMdes, q, IK_TOL, IK_STEPS, restarts=0, within_limits=False)
    if not res.success:
        raise UnreachableGraspError(i, arm.name, res.residual, IK_TOL)
    return res.q


def drive_rotation(system, rotation: Callable, duration: float, dt: float, kp=100.0, kd=20.0,
                   grid: float = 0.01) -> Trajectory:
    """Simulate the closed chain tracking the object rotation ``rotation(t) -> (3,)`` (rad, object axes).

    ``kp`` (1/s^2), ``kd`` (1/s): PD gains, multiplied by each arm's joint inertia.
    """
    for name, gain in (("kp", kp), ("kd", kd)):
        if not gain > 0:
            raise InputError(name, gain, "a PD gain > 0 (kp in 1/s^2, kd in 1/s)")
    tg, qg = joint_targets(system, rotation, duration, grid)
    vg = np.gradient(qg, tg, axis=0)
    f_share = -system.object.mass * system.gravity / system.N        # upward force per EE, world

    def tau_fn(t, q, v):
        k = min(int(t / grid), len(tg) - 2)
        s = (t - tg[k]) / grid
        tau = []
        for i, arm in enumerate(system.arms):
            q_d = (1 - s) * qg[k, i] + s * qg[k + 1, i]
            v_d = (1 - s) * vg[k, i] + s * vg[k + 1, i]
            J = arm.jacobian(q[i])
            pd = arm.joint_inertia(q[i]) @ (kp * (q_d - q[i]) + kd * (v_d - v[i]))
            tau.append(arm.nonlinear_effects(q[i], np.zeros(arm.nv)) + J[:3].T @ f_share + pd)
        return tau

    return simulate(system, qg[0], [np.zeros(a.nv) for a in system.arms], tau_fn, duration, dt)
