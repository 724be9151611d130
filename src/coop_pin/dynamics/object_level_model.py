"""The thesis' object-level model: object plus N end effectors in the generic form (2.20).

Each end effector i has a constant (virtual) inertia ``M_i = diag(m_i I_3, I_i)`` (2.13) and
an arbitrary wrench ``h_i^Sigma`` (2.20) from its controller, e.g. impedance (2.21)-(2.22).
The grasps are rigid (Assumption 2), so the EE states follow from the object state and the
interaction wrenches come from the structured Gauss solve of (2.46)-(2.47)
(:func:`coop_pin.dynamics.gauss.solve_object_level`). The ODE state is the object's
``(p_o, q_o, p_dot_o, w_o)`` with the unit quaternion scalar-first as in the thesis.

This module holds the ODE's right-hand side only; it is integrated in time by
:mod:`coop_pin.sim.object_level_stepping` (the layer that owns the integrators).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from coop_pin.dynamics.closed_chain_terms import object_bias_wrench
from coop_pin.dynamics.gauss import solve_object_level
from coop_pin.dynamics.records import ObjectLevelResult
from coop_pin.model.errors import InputError
from coop_pin.model.grasp import grasp_blocks
from coop_pin.model.spatial import quat_rate
from coop_pin.model.system import spatial_inertia


@dataclass
class ObjectState:
    """Object state of the object-level ODE, world axes.

    Attributes
    ----------
    p : ndarray, shape (3,)        COM position, m
    quat : ndarray, shape (4,)     unit quaternion (eta, eps), scalar first (thesis order)
    twist : ndarray, shape (6,)    ``[p_dot_o; w_o]``, m/s and rad/s
    """

    p: np.ndarray
    quat: np.ndarray
    twist: np.ndarray

    def vector(self) -> np.ndarray:
        """``[p; quat; twist]``, shape (13,): the state the integrators step."""
        return np.concatenate([self.p, self.quat, self.twist])

    @classmethod
    def from_vector(cls, x: np.ndarray) -> ObjectState:
        """The state of a ``(13,)`` vector :meth:`vector` wrote (the quaternion as it is)."""
        return cls(x[:3], x[3:7], x[7:])

    def rate(self, object_acceleration: np.ndarray) -> np.ndarray:
        """Time derivative of :meth:`vector`, shape (13,): ``[p_dot_o; quat_dot; x_dd_o]`` with
        ``quat_dot`` from (2.12) (:func:`~coop_pin.model.spatial.quat_rate`)."""
        return np.concatenate([self.twist[:3], quat_rate(self.quat, self.twist[3:]), object_acceleration])

    @property
    def rotation(self) -> np.ndarray:
        """``wRo``, shape (3, 3)."""
        eta, x, y, z = (self.quat / np.linalg.norm(self.quat)).tolist()
        return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - eta * z), 2 * (x * z + eta * y)],
                         [2 * (x * y + eta * z), 1 - 2 * (x * x + z * z), 2 * (y * z - eta * x)],
                         [2 * (x * z - eta * y), 2 * (y * z + eta * x), 1 - 2 * (x * x + y * y)]])


class ObjectLevelModel:
    """Rigid object with N rigidly attached end effectors of constant inertia (2.13), (2.46).

    Parameters
    ----------
    mass : float                    m_o, kg
    inertia : ndarray, shape (3, 3) I_o about the COM, object axes, kg m^2
    grasp_points : ndarray, shape (N, 3)   ``^o r_i``, object axes, m (2.29)
    M : ndarray, shape (N, 6, 6)    EE inertias M_i, world axes, SPD (constant)
    gravity : array_like, shape (3,)
    """

    def __init__(self, mass, inertia, grasp_points, M, gravity=(0.0, 0.0, -9.81)):
        self.mass = float(mass)
        self.inertia = np.asarray(inertia, dtype=float)
        self.grasp_points = np.atleast_2d(np.asarray(grasp_points, dtype=float))
        self.M = np.asarray(M, dtype=float)
        if self.M.shape != (len(self.grasp_points), 6, 6):
            raise InputError("M", self.M, f"shape (N, 6, 6) = ({len(self.grasp_points)}, 6, 6): one inertia "
                             "per grasp point")
        self.gravity = np.asarray(gravity, dtype=float)

    @property
    def N(self) -> int:
        return len(self.grasp_points)

    def solve(self, state: ObjectState, h_sigma) -> ObjectLevelResult:
        """Accelerations and interaction wrenches for EE wrenches ``h_sigma`` (N, 6), (2.47)."""
        R = state.rotation
        r = self.grasp_points @ R.T                        # r_i = wRo ^o r_i (2.30)
        w = state.twist[3:]
        M_o = spatial_inertia(self.mass, self.inertia, R)
        h_o_sigma = object_bias_wrench(self.mass, M_o[3:, 3:], w, self.gravity)
        Sw = pin.skew(w)
        b = np.zeros((self.N, 6))
        b[:, :3] = r @ (Sw @ Sw).T                         # S(w) S(w) r_i, (2.41)
        return solve_object_level(M_o, h_o_sigma, self.M, np.asarray(h_sigma, float), grasp_blocks(r), b)

    def derivative(self, state: ObjectState, h_sigma) -> np.ndarray:
        """Rate of ``state.vector()``, shape (13,), for EE wrenches ``h_sigma`` (N, 6)."""
        return state.rate(self.solve(state, h_sigma).object_acceleration)
