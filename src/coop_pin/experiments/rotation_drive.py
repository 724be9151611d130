"""Drive a cooperative system along a prescribed object rotation, for identification runs.

The object pose ``wMo(t) = wMo0 * exp3(theta(t))`` is turned into joint targets by closing
the chain on a grid (Gauss-Newton continued from the previous grid point, so redundant arms
stay on one IK branch); each arm tracks them with inertia-weighted joint-space PD
(``Lambda_i(q) (kp e + kd e_dot)``, so every joint has the same bandwidth) plus gravity compensation and an equal share of the object's weight applied at its EE. The closed
chain itself is integrated by :func:`coop_pin.sim.simulator.simulate` (constrained dynamics), so
the recorded motion is what the real arm models do, not the reference.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import pinocchio as pin

from coop_pin.sim.simulator import simulate
from coop_pin.sim.trajectory import Trajectory

BAD_GAINS = "PD gains must be positive; got kp={kp!r}, kd={kd!r}"
IK_JUMP = ("inverse kinematics of arm {i} ({arm}) jumps by {jump:.3f} rad between t = {t0:.3f} s and "
           "{t1:.3f} s (more than {tol} rad): another IK branch; use a smaller rotation or grid")
MAX_JUMP = 0.2


def joint_targets(system, rotation: Callable, duration: float, grid: float):
    """Joint configurations closing the chain on ``wMo0 exp3(rotation(t))`` for ``t`` on a grid.

    Returns ``(t (K,), q (K, N, n))``. Raises ``ValueError`` (:data:`IK_JUMP`) when a
    redundant arm's IK switches branch between grid points.
    """
    t = np.arange(int(round(duration / grid)) + 1) * grid
    q, guess = [], system.q0
    for k, tk in enumerate(t):
        wMo = system.object_pose0 * pin.SE3(pin.exp3(np.asarray(rotation(tk), float)), np.zeros(3))
        new = [_newton_ik(arm, qi, wMo * g) for arm, qi, g in zip(system.arms, guess, system.grasps)]
        jumps = [np.abs(a - b).max() for a, b in zip(new, guess)]
        i = int(np.argmax(jumps))
        if k > 0 and jumps[i] > MAX_JUMP:
            raise ValueError(IK_JUMP.format(i=i, arm=system.arms[i].name, jump=jumps[i], t0=t[k - 1], t1=tk, tol=MAX_JUMP))
        guess = new
        q.append(np.array(new))
    return t, np.array(q)


def _newton_ik(arm, q, target: pin.SE3, iters: int = 20, tol: float = 1e-12) -> np.ndarray:
    """Damped Gauss-Newton from ``q`` onto the EE placement ``target`` (world): stays on the
    IK branch of ``q`` for small target changes (a global IK may jump between branches)."""
    q = np.array(q, dtype=float)
    for _ in range(iters):
        wMe = arm.ee_pose(q)
        err = np.concatenate([target.translation - wMe.translation, pin.log3(target.rotation @ wMe.rotation.T)])
        if np.abs(err).max() < tol:
            break
        J = arm.jacobian(q)
        q += J.T @ np.linalg.solve(J @ J.T + 1e-10 * np.eye(6), err)
    return q


def drive_rotation(system, rotation: Callable, duration: float, dt: float, kp=100.0, kd=20.0,
                   grid: float = 0.01) -> Trajectory:
    """Simulate the closed chain tracking the object rotation ``rotation(t) -> (3,)`` (rad, object axes).

    ``kp`` (1/s^2), ``kd`` (1/s): PD gains, multiplied by each arm's joint inertia.
    """
    if not (kp > 0 and kd > 0):
        raise ValueError(BAD_GAINS.format(kp=kp, kd=kd))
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
