"""The signals that cross a controller's boundary: what one arm measures and what the
object-level coordinator sends it. A controller sees nothing else (no global state).

Frames (docs/conventions.md): poses are world placements of the EE frame (``wMee``), twists
``[v; w]`` and accelerations ``[p_dd; w_dot]`` of the EE origin in world axes, wrenches
``[f; t]`` acting on the end effector (what a wrist F/T sensor reads), world axes at the EE
origin.

Both records are immutable named tuples (typed fields, read by name): the loop makes two of
each every control period, and a NamedTuple is built in about half the instructions of a
frozen dataclass.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin


class ArmSetpoint(NamedTuple):
    """Setpoint x_i^d(t) and desired wrench h_i^d(t) of one end effector.

    Attributes
    ----------
    pose : pinocchio.SE3
        Desired EE placement ``wMee^d``.
    twist : ndarray, shape (6,)
        Desired EE twist, world axes, m/s and rad/s.
    acceleration : ndarray, shape (6,)
        Desired classical EE acceleration, world axes.
    wrench : ndarray, shape (6,)
        Desired wrench h_i^d on the EE (2.11), N and N m; it includes the internal wrench
        command h_i^{int,d} of (3.87) when one is given.
    """

    pose: pin.SE3
    twist: np.ndarray
    acceleration: np.ndarray
    wrench: np.ndarray


class ArmMeasurement(NamedTuple):
    """What arm i measures at a control instant.

    Attributes
    ----------
    t : float
        Time, s.
    q, v : ndarray, shape (nv,)
        Joint positions (rad) and velocities (rad/s).
    wrench : ndarray, shape (6,)
        Wrist F/T reading h_i: wrench on the EE, world axes at the EE origin, N and N m.
    """

    t: float
    q: np.ndarray
    v: np.ndarray
    wrench: np.ndarray
