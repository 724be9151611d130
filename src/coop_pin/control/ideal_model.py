"""The task-space reference model of the impedance-controlled cooperative system: Assumption 1
(``x_i = x_i*``, ideal tracking) and Assumption 2 (rigid grasps), i.e. the ODE (2.46)-(2.47)
with the *virtual* inertias M_i of (2.13) and ``h_i^Sigma = h_i^x - h_i^d`` (2.21).

Its state is the object's pose and twist; EE i follows rigidly, ``wMee_i = wMo oMee_i``. Each
instant is solved by Gauss' principle in the structured form of
:func:`coop_pin.dynamics.solve_object_level`; time is integrated by classical RK4 on
``(p, R, p_dot, w)`` with R re-orthonormalized after every step. The controllers are evaluated
continuously (no sampling), so comparing this model with the sampled joint-space loop shows
how good Assumption 1 is on real arms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..dynamics import solve_object_level
from ..dynamics.terms import grasp_blocks
from .impedance import impedance_sigma


@dataclass
class IdealResult:
    """Reference-model trajectory, T samples.

    Attributes
    ----------
    t : ndarray, shape (T,)                 s
    object_pose : ndarray, shape (T, 7)     wMo, xyz + quaternion (x, y, z, w)
    object_twist : ndarray, shape (T, 6)    world axes at the COM
    wrenches : ndarray, shape (T, N, 6)     h_i on the end effectors (2.47)
    """

    t: np.ndarray
    object_pose: np.ndarray
    object_twist: np.ndarray
    wrenches: np.ndarray


class IdealImpedanceModel:
    """Impedance-controlled end effectors (2.11) rigidly holding the object, (2.46)-(2.47).

    Parameters
    ----------
    system : CooperativeSystem
        True object and grasps.
    coordinator : ObjectCoordinator
        Setpoints x_i^d, h_i^d (already started).
    params : ImpedanceParams or list of them
        Per-arm virtual inertia, damping, stiffness.
    """

    def __init__(self, system, coordinator, params):
        self.system, self.coordinator = system, coordinator
        self.params = list(params) if isinstance(params, (list, tuple)) else [params] * system.N
        self.M = np.array([p.M for p in self.params])

    def solve(self, t: float, wMo: pin.SE3, twist: np.ndarray):
        """Object acceleration and EE wrenches at one instant (:class:`ObjectLevelResult`)."""
        sys = self.system
        r = sys.grasp_vectors(wMo)
        w = twist[3:]
        ee_twists = [np.concatenate([twist[:3] + np.cross(w, ri), w]) for ri in r]
        h_sigma = np.array([impedance_sigma(p, wMo * g, tw, sp) for p, g, tw, sp
                            in zip(self.params, sys.grasps, ee_twists, self.coordinator(t))])
        I_w = wMo.rotation @ sys.object.inertia @ wMo.rotation.T
        h_o_sigma = np.concatenate([sys.object.mass * sys.gravity, -np.cross(w, I_w @ w)])      # (2.28)
        b = np.zeros((sys.N, 6))
        b[:, :3] = np.cross(w, np.cross(w, r))                                                   # (2.41)
        return solve_object_level(sys.object.spatial_inertia(wMo.rotation), h_o_sigma, self.M, h_sigma,
                                  grasp_blocks(r), b)

    def simulate(self, duration: float, dt: float, wMo0: pin.SE3 | None = None) -> IdealResult:
        """RK4 from rest at ``wMo0`` (default: the system's initial object pose)."""
        steps = int(round(duration / dt))
        x = _pack(self.system.object_pose0 if wMo0 is None else wMo0, np.zeros(6))
        rows = []
        for k in range(steps + 1):
            t = k * dt
            wMo, tw = _unpack(x)
            rows.append((t, pin.SE3ToXYZQUAT(wMo), tw, self.solve(t, wMo, tw).wrenches))
            if k < steps:
                x = _pack(*_unpack(self._rk4(t, x, dt)))
        t, pose, twist, h = (np.array(c) for c in zip(*rows))
        return IdealResult(t, pose, twist, h)

    def _f(self, t, x) -> np.ndarray:
        wMo, tw = _unpack(x, orthonormalize=False)
        a = self.solve(t, wMo, tw).object_acceleration
        return np.concatenate([tw[:3], (pin.skew(tw[3:]) @ wMo.rotation).ravel(), a])

    def _rk4(self, t, x, dt) -> np.ndarray:
        k1 = self._f(t, x)
        k2 = self._f(t + dt / 2, x + dt / 2 * k1)
        k3 = self._f(t + dt / 2, x + dt / 2 * k2)
        k4 = self._f(t + dt, x + dt * k3)
        return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _pack(wMo: pin.SE3, twist) -> np.ndarray:
    return np.concatenate([wMo.translation, wMo.rotation.ravel(), twist])


def _unpack(x, orthonormalize=True):
    R = x[3:12].reshape(3, 3)
    if orthonormalize:
        U, _, Vt = np.linalg.svd(R)
        R = U @ Vt
    return pin.SE3(R, x[:3].copy()), x[12:18].copy()
