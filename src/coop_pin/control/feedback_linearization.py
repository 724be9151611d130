"""Joint-space feedback linearization (2.5) with the PD tracking law (2.7).

``tau = Lambda_hat(q) mu + Gamma_hat(q, v) + tau^d`` (2.5) turns the arm dynamics
``Lambda q_dd + Gamma = tau + J^T h`` (2.4), (2.9) into ``q_dd = mu + Lambda^-1 J^T h`` when the
model is exact; ``mu = q_dd^d + K_P (q^d - q) + K_D (v^d - v)`` (2.7). The estimates
``Lambda_hat``, ``Gamma_hat`` come from the controller's own :class:`~coop_pin.model.arm.Arm`, which
is either a copy of the true arm (:meth:`Arm.derived() <coop_pin.model.arm.Arm.derived>`) or a
perturbed one (:func:`coop_pin.model.perturbation.perturbed_arm`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from coop_pin.model.arm import Arm
from coop_pin.model.errors import InputError


@dataclass(frozen=True)
class JointGains:
    """Diagonal PD gains of (2.7), 1/s^2 and 1/s (they multiply joint errors in mu).

    Attributes
    ----------
    kp, kd : float
    """

    kp: float
    kd: float

    def __post_init__(self):
        for name in ("kp", "kd"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(name, value, "a finite number > 0")

    @classmethod
    def critically_damped(cls, kp: float) -> JointGains:
        """``kd = 2 sqrt(kp)``: each decoupled joint error of (2.8) is critically damped."""
        if not (np.isfinite(kp) and kp > 0):
            raise InputError("kp", kp, "a finite number > 0")
        return cls(float(kp), 2.0 * float(np.sqrt(kp)))


def joint_pd(q, v, q_des, v_des, a_des, gains: JointGains) -> np.ndarray:
    """New control input mu of (2.7), shape (nv,), rad/s^2."""
    return a_des + gains.kp * (q_des - q) + gains.kd * (v_des - v)


def feedback_linearization(model: Arm, q, v, mu, tau_d=None) -> np.ndarray:
    """Joint torques of (2.5), shape (nv,), N m, with the model ``model`` (true or estimated).

    Parameters
    ----------
    model : Arm
        The controller's model of the arm: Lambda_hat and Gamma_hat are evaluated on it.
    mu : ndarray, shape (nv,)
        Commanded joint acceleration.
    tau_d : ndarray, shape (nv,), optional
        Feed-forward torque, e.g. ``-J^T h^d`` for an expected EE wrench h^d (2.9).

    Notes
    -----
    ``Lambda_hat mu + Gamma_hat`` is evaluated in one pass as the inverse dynamics
    ``rnea(q, v, mu)`` of the model (with its gravity), which equals it exactly.
    """
    tau = pin.rnea(model.model, model.data, np.asarray(q, float), np.asarray(v, float), np.asarray(mu, float))
    return tau.copy() if tau_d is None else tau + tau_d
