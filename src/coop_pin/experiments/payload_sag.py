"""Where a rigidly held object comes to rest under an unknown payload: the static prediction of
:mod:`coop_pin.analysis.series_compliance` for a closed chain and its controllers' models.

``payload_sag(system, q, wMo, payload, ...)`` evaluates the EE compliances (impedance in series
with the joint PD, the ``"motion"`` feed-forward term included) and the offsets from the
models' gravity error at the arms' configuration ``q`` and returns the object's displacement
from its setpoint. docs/campaigns.md compares it with the lift campaign
(``studies/lift_stiffness.py``).
"""

from __future__ import annotations

import numpy as np

from coop_pin.analysis.series_compliance import ee_compliance, gravity_offset, object_displacement
from coop_pin.model.grasp import grasp_blocks
from coop_pin.model.impedance_params import ImpedanceParams


def payload_sag(system, q, wMo, payload: float, kp: float, params: ImpedanceParams | None = None, models=None,
                feedforward: str = "motion") -> np.ndarray:
    """Rest displacement ``[dp_o; dtheta_o]`` of the object under an unknown payload.

    Parameters
    ----------
    system : ClosedChain
        The true arms and grasps.
    q : list of ndarray, shape (nq_i,) each
        The arms' rest configuration.
    wMo : pinocchio.SE3
        The object's rest pose (its grasp vectors ``r_i`` enter G_i).
    payload : float
        Unknown mass at the COM, kg; its weight ``[0, 0, -payload g]`` with the system's gravity.
    kp : float
        Joint PD gain K_P of (2.7), 1/s^2.
    params : ImpedanceParams, optional
        Every EE's impedance (default: section 3.4.1's).
    models : list of Arm, optional
        The controllers' dynamic models (Lambda_hat, Gamma_hat of (2.5)); default: the true arms.
    feedforward : {"motion", "full", "none"}

    Returns
    -------
    ndarray, shape (6,)
        m and rad, world axes at the COM.
    """
    params = ImpedanceParams() if params is None else params
    models = system.arms if models is None else models
    C, d = [], []
    for arm, model, qi in zip(system.arms, models, q):
        J, Lambda_hat = arm.jacobian(qi), model.joint_inertia(qi)
        rest = np.zeros(arm.nv)
        C.append(ee_compliance(params, J, Lambda_hat, kp, feedforward))
        d.append(gravity_offset(J, Lambda_hat, model.nonlinear_effects(qi, rest) - arm.nonlinear_effects(qi, rest), kp))
    load = np.concatenate([payload * np.asarray(system.gravity, dtype=float), np.zeros(3)])
    return object_displacement(grasp_blocks(system.grasp_vectors(wMo)), np.array(C), load, np.array(d))
