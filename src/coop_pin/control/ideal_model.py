"""The task-space reference model of the impedance-controlled cooperative system: Assumption 1
(``x_i = x_i*``, ideal tracking) and Assumption 2 (rigid grasps), i.e. the ODE (2.46)-(2.47)
with the *virtual* inertias M_i of (2.13) and ``h_i^Sigma = h_i^x - h_i^d`` (2.21).

The object-level ODE itself is :class:`coop_pin.dynamics.object_level_model.ObjectLevelModel`
(structured Gauss solve), integrated by :func:`coop_pin.sim.object_level_stepping.simulate_object_level`
(RK4 on the object state); this module supplies the impedance controllers (2.21)-(2.22)
evaluated on the rigidly attached EE states ``wMee_i = wMo oMee_i``.
The controllers are evaluated continuously (no sampling), so comparing this model with the
sampled joint-space loop shows how good Assumption 1 is on real arms.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from coop_pin.control.impedance_laws import impedance_sigma
from coop_pin.dynamics.object_level_model import ObjectLevelModel, ObjectState
from coop_pin.model.spatial import quat_wxyz
from coop_pin.sim.object_level_stepping import ObjectLevelRun, simulate_object_level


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
        obj = system.object
        self.model = ObjectLevelModel(obj.mass, obj.inertia, np.array([g.translation for g in system.grasps]),
                                      np.array([p.M for p in self.params]), system.gravity)

    def h_sigma(self, t: float, state: ObjectState) -> np.ndarray:
        """``h_i^Sigma = h_i^x - h_i^d`` (2.21) of every EE at the rigidly attached state, (N, 6)."""
        wMo = pin.SE3(state.rotation, state.p)
        w = state.twist[3:]
        out = []
        for p, g, sp in zip(self.params, self.system.grasps, self.coordinator(t)):
            r = wMo.rotation @ g.translation
            twist = np.concatenate([state.twist[:3] + np.cross(w, r), w])
            out.append(impedance_sigma(p, wMo * g, twist, sp))
        return np.array(out)

    def simulate(self, duration: float, dt: float, wMo0: pin.SE3 | None = None) -> ObjectLevelRun:
        """RK4 from rest at ``wMo0`` (default: the system's initial object pose) for ``duration``
        s with step ``dt`` s; poses, twists and the wrenches h_i (2.47) at every step."""
        wMo0 = self.system.object_pose0 if wMo0 is None else wMo0
        state0 = ObjectState(wMo0.translation.copy(), quat_wxyz(wMo0.rotation), np.zeros(6))
        return simulate_object_level(self.model, state0, self.h_sigma, duration, dt)
