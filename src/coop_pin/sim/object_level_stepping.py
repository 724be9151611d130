"""Time integration of the object-level ODE (2.46)-(2.47) of
:class:`~coop_pin.dynamics.object_level_model.ObjectLevelModel`: classical RK4
(:func:`coop_pin.sim.integrators.rk4_step`) on the state ``[p_o; quat_o; x_dot_o]`` with the
unit quaternion (scalar first) renormalized after every step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from coop_pin.dynamics.object_level_model import ObjectLevelModel, ObjectState
from coop_pin.sim.integrators import rk4_step, time_grid


@dataclass(frozen=True)
class ObjectLevelRun:
    """An object-level trajectory, T samples.

    Attributes
    ----------
    t : ndarray, shape (T,)                 s
    object_pose : ndarray, shape (T, 7)     wMo, xyz + quaternion (x, y, z, w), Pinocchio order
    object_twist : ndarray, shape (T, 6)    ``[p_dot_o; w_o]`` at the COM, world axes
    wrenches : ndarray, shape (T, N, 6)     h_i on the end effectors (2.47), world axes at the EE origin
    """

    t: np.ndarray
    object_pose: np.ndarray
    object_twist: np.ndarray
    wrenches: np.ndarray


def object_level_step(model: ObjectLevelModel, state: ObjectState, h_sigma_fn: Callable, t: float, dt: float,
                      k1: np.ndarray | None = None) -> ObjectState:
    """One RK4 step of the object-level ODE; the quaternion is renormalized after it.

    Parameters
    ----------
    model : ObjectLevelModel
    state : ObjectState
        At time ``t``.
    h_sigma_fn : callable ``h_sigma_fn(t, state) -> ndarray, shape (N, 6)``
        EE wrenches ``h_i^Sigma`` (2.20), evaluated at every stage (not held).
    t, dt : float
        Start time and step, s.
    k1 : ndarray, shape (13,), optional
        The rate at ``(t, state)`` if the caller has it (saves one Gauss solve).
    """
    def f(tk, x):
        s = ObjectState.from_vector(x)
        return model.derivative(s, h_sigma_fn(tk, s))

    x = rk4_step(f, t, state.vector(), dt, k1)
    new = ObjectState.from_vector(x)
    return ObjectState(new.p, new.quat / np.linalg.norm(new.quat), new.twist)


def simulate_object_level(model: ObjectLevelModel, state0: ObjectState, h_sigma_fn: Callable, duration: float,
                          dt: float) -> ObjectLevelRun:
    """Integrate the object-level ODE from ``state0`` with :func:`object_level_step`.

    The wrenches recorded at each sample come from the Gauss solve the step's first RK4 stage
    uses (one solve per sample is shared). Parameters as :func:`object_level_step`; ``duration``
    in s, ``round(duration / dt) + 1`` samples.

    Raises
    ------
    InputError
        ``name="dt"`` / ``"duration"`` unless ``0 < dt <= duration`` (finite).
    """
    times = time_grid(duration, dt)
    state, rows = state0, []
    for k, t in enumerate(times):
        res = model.solve(state, h_sigma_fn(t, state))
        rows.append((pin.SE3ToXYZQUAT(pin.SE3(state.rotation, state.p)), state.twist.copy(), res.wrenches))
        if k < len(times) - 1:
            state = object_level_step(model, state, h_sigma_fn, t, dt, state.rate(res.object_acceleration))
    pose, twist, h = (np.array(c) for c in zip(*rows))
    return ObjectLevelRun(times, pose, twist, h)
